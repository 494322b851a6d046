"""`gcs run CONFIG --autopilot px4-hil`: real PX4 autopilots flying on the project's physics.

1. check the scenario as `gcs run` does (an [arm] is refused: its joints are commanded through
   this project's autopilot); ask the SITL for each vehicle's PX4 parameters
   (`sitl px4-params`: the airframe's geometry, rotor and thrust model, rate gains, the
   scenario's [params] PX4 has) and the airframe model the companion needs;
2. start `sitl run CONFIG --autopilot px4-hil` (physics, payload, cables, mocap, sensors), then
   one PX4 v1.16 SITL per vehicle with PX4_SIM_MODEL=none_iris (PX4's simulator interface:
   instance base+i connects to the SITL on TCP 4560+base+i; its parameters as PX4_PARAM_*,
   PX4's own start-up sets them; ULog off) and wait until each is ready for takeoff;
3. run the companion on PX4's onboard links (UDP 14540+i) and the SITL's mocap, with the
   overlay DIR/scenario.px4.toml ([companion.vehicle] from the vehicle model, the vehicles'
   clocks shared: PX4 keeps the simulated time it is sent);
4. stop everything; the SITL's truth log and manifest, flight.tlog (PX4's GCS links 18570+i and
   the SITL's payload link) and the same summary and plots as `gcs run`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from gcs.manifests import COMPANION_FILE, SITL_FILE, RunManifests
from gcs.ports import free_port_block
from gcs.processes import ConfigError, PROGRESS_PERIOD_S, spawn, stop, wait_until_running
from gcs.progress import FleetStatus, StatusLine
from gcs.px4 import GCS_PORT_BASE, Px4Instance
from gcs.px4_run import ONBOARD_REMOTE_BASE, checked_px4_run, write_overlay
from gcs.tlog import TlogRecorder

SIM_PORT_BASE = 4560  # PX4 instance i's simulator_mavlink connects to TCP 4560 + i
HIL_MODEL = "none_iris"  # PX4's airframe for an external simulator (10016)


def px4_parameters(config: Path | None) -> list[dict]:
    """`sitl px4-params CONFIG`: per vehicle, PX4's parameters and the airframe's mass and thrust
    (None: the SITL's default scenario)."""
    out = subprocess.run([sys.executable, "-m", "sitl", "px4-params", *([str(config)] if config else []),
                          "--format", "json"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise ConfigError(out.stderr.strip())
    return json.loads(out.stdout)


def px4_env(vehicle: dict) -> dict[str, str]:
    """What PX4 is started with: its parameters as PX4_PARAM_* (its start-up sets them), the
    external-simulator airframe, ULog off."""
    env = {f"PX4_PARAM_{name}": str(value) for name, value in vehicle["params"].items()}
    env.update(PX4_SIM_MODEL=HIL_MODEL, PX4_PARAM_SDLOG_MODE="-1")  # ULog off: 40-100 MB per minute otherwise
    return env


def run_px4_hil(config: Path, out_dir: Path, timeout_s: float = 600.0, status: StatusLine | None = None,
                speed: float = 1.0, instance_base: int = 0, estimate: str = "mocap"):
    """One flight of the companion with real PX4 autopilots on this project's physics (returns a
    gcs.runner.RunResult)."""
    from gcs.runner import RunResult, evaluate

    status = status or StatusLine()
    px4_dir, doc, n = checked_px4_run(config, status, instance_base)
    if doc.get("arm"):
        raise ConfigError(f"{config}: arm: its joints are commanded through this project's autopilot, which PX4 "
                          "in the loop replaces")
    vehicles = px4_parameters(config)
    models = {(v["mass_kg"], v["max_thrust_n"]) for v in vehicles}
    if len(models) != 1:
        raise ConfigError(f"{config}: the companion flies one airframe model; the vehicles differ: {sorted(models)}")
    mass_kg, max_thrust_n = models.pop()
    out_dir.mkdir(parents=True, exist_ok=True)
    instances = list(range(instance_base, instance_base + n))
    # the SITL's GCS links (payload: base + n), recorder, mocap bind, mocap remote
    gcs_bind, gcs_port, mocap_bind, mocap_remote = (free_port_block(size) for size in (n + 1, 1, 1, 1))
    payload = doc.get("payload")
    # PX4 instance i is system id i + 1; the payload's id follows them (as the SITL numbers it)
    payload_sys_id = (payload.get("sys_id") or instance_base + n + 1) if payload else None
    overlay = write_overlay(config, out_dir, mass_kg, max_thrust_n, estimate, clocks="shared",
                            what="--autopilot px4-hil: the scenario flown by real PX4 on the project's physics",
                            payload_sys_id=payload_sys_id)
    sitl_cmd = [sys.executable, "-m", "sitl", "run", str(config), "--autopilot", "px4-hil",
                "--px4-sim-port-base", str(SIM_PORT_BASE + instance_base), "--speedup", f"{speed:g}",
                "--truth-log", str(out_dir / "truth.csv"), "--manifest", str(out_dir / SITL_FILE),
                "--gcs-bind-base", str(gcs_bind), "--gcs-remote-port", str(gcs_port),
                "--mocap-bind-port", str(mocap_bind), "--mocap-remote-port", str(mocap_remote)]
    companion_cmd = [sys.executable, "-m", "flightstack", "run", str(overlay), "--log", str(out_dir / "companion.csv"),
                     "--manifest", str(out_dir / COMPANION_FILE), "--timeout", str(timeout_s),
                     *[a for i in instances for a in ("--connect", f"udpin://127.0.0.1:{ONBOARD_REMOTE_BASE + i}")],
                     *(["--mocap", f"udpin://127.0.0.1:{mocap_remote}"] if estimate == "mocap" else [])]
    fleet = FleetStatus()
    start_unix_us = int(time.time() * 1e6)
    sitl_log = open(out_dir / "sitl.log", "w")
    companion_log = open(out_dir / "companion.log", "w")
    px4s: list[Px4Instance] = []
    sitl = companion = recorder = None
    companion_code, wall, sim_wall0 = None, 0.0, None
    try:
        # bound before PX4 starts: PX4 opens UDP ports of its own and could take the free one picked
        recorder = TlogRecorder(gcs_port, observer=fleet, start_unix_us=start_unix_us,
                                peers=tuple(("127.0.0.1", GCS_PORT_BASE + i) for i in instances)).start()
        sitl = spawn(sitl_cmd, stdout=sitl_log, stderr=subprocess.STDOUT)
        wait_until_running(sitl, out_dir / "sitl.log", status, "")
        sim_wall0 = time.monotonic()
        for i, v in zip(instances, vehicles):
            px4s.append(Px4Instance(px4_dir, i, 1.0, env=px4_env(v), log_dir=out_dir))
        status.say(f"gcs run: {config.name}: {n} PX4 v1.16 ({HIL_MODEL}, instances {', '.join(map(str, instances))}) "
                   f"on the SITL's physics at x{speed:g}, waiting until ready")
        for p in px4s:
            p.wait_ready()
        status.say(f"gcs run: PX4 ready (airframe {mass_kg:g} kg, {max_thrust_n:g} N), starting the companion")
        wall0 = time.monotonic()
        companion = spawn(companion_cmd, stdout=companion_log, stderr=subprocess.STDOUT)
        while (companion_code := companion.poll()) is None:
            wall = time.monotonic() - wall0
            if wall > timeout_s or sitl.poll() is not None or any(p.proc.poll() is not None for p in px4s):
                companion_code = stop(companion)
                break
            status.show(f"{fleet.view().summary()} | {wall:.0f} s")
            time.sleep(PROGRESS_PERIOD_S)
        wall = time.monotonic() - wall0
    finally:
        sim_wall = time.monotonic() - sim_wall0 if sim_wall0 is not None else 0.0
        if companion is not None:
            stop(companion)
        # PX4 first, while the physics still gives it time: in lockstep, a PX4 whose simulator has
        # gone cannot finish its shutdown (measured: a zombie spinning its threads)
        px4_codes = [p.stop() for p in px4s]
        sitl_code = stop(sitl) if sitl is not None else None
        frames = recorder.stop(out_dir / "flight.tlog") if recorder is not None else 0
        sitl_log.close()
        companion_log.close()
    if not (out_dir / COMPANION_FILE).exists() or not (out_dir / SITL_FILE).exists():
        raise RuntimeError(f"the companion exited ({companion_code}) before flying:\n"
                           f"{(out_dir / 'companion.log').read_text()[-3000:]}\n{(out_dir / 'sitl.log').read_text()[-2000:]}")
    run = RunManifests.load(out_dir)
    sim_s = run.sim_time_s
    summary = {
        "scenario": doc.get("name", config.stem), "autopilot": "px4-hil", "estimate": estimate,
        "pace": f"x{speed:g}", "start_time_unix_s": start_unix_us * 1e-6,
        "start_time_utc": datetime.fromtimestamp(start_unix_us * 1e-6, timezone.utc).isoformat(),
        "sim_time_s": sim_s, "wall_time_s": round(wall, 3),  # from the companion's start to its end
        # simulated over wall time while the physics ran (PX4's boot included in both)
        "real_time_factor": round(sim_s / sim_wall, 3) if sim_wall > 0 else None,
        "companion_exit_code": companion_code, "sitl_exit_code": sitl_code, "px4_exit_codes": px4_codes,
        "px4_lockstep": [v.get("px4_lockstep") for v in run.sitl.get("vehicles", [])],
        "tlog_frames": frames,
    }
    summary.update(evaluate(out_dir, run)[0])
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    status.close()
    return RunResult(summary, out_dir, sitl_code or 0, companion_code)
