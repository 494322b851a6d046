"""`gcs run CONFIG --autopilot px4`: the companion, unchanged, flying real PX4 SIH instances.

1. check the scenario as `gcs run` does; refuse what PX4 SIH cannot simulate (payload, cables,
   arm, disturbances: those need the project's physics);
2. start one PX4 v1.16 SIH instance per vehicle (`gcs.px4`: instance base+i, PX4's
   multi-instance ports, a fresh work folder each, removed afterwards), each placed at its
   `start_ned_m` about the world's reference (PX4_HOME_LAT/LON), at PX4_SIM_SPEED_FACTOR =
   `speed`; wait until each is ready for takeoff;
3. over each instance's SIH display link (`gcs.px4_bridge`): read the airframe model the
   companion needs (SIH_MASS; SIH_T_MAX per rotor, 4 rotors), set the scenario's [params]
   that PX4 has, then stream PX4's ground truth as motion capture and truth;
4. write the overlay the companion flies (DIR/scenario.px4.toml: the scenario, plus
   [companion.vehicle] from those parameters, per-vehicle clocks and the estimate source) and
   run `flightstack run` on PX4's onboard links (UDP 14540+i);
5. stop everything, write truth.csv, a manifest in the SITL's place (sitl.run.json,
   "process": "px4"), flight.tlog (PX4's GCS links, 18570+i) and the same summary and plots.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs.manifests import COMPANION_FILE, SITL_FILE
from gcs.ports import free_port_block
from gcs.processes import ConfigError, PROGRESS_PERIOD_S, check_scenario, spawn, stop
from gcs.progress import FleetStatus, StatusLine
from gcs.px4 import GCS_PORT_BASE, Px4Instance, find_px4
from gcs.px4_bridge import TRUTH_FIELDS, Px4Bridge, WorldReference
from gcs.tlog import TlogRecorder

ONBOARD_REMOTE_BASE = 14540  # PX4 SITL's onboard link sends to 14540+i
MAX_INSTANCES = 10  # px4-rc.mavlink: above 9 the onboard ports of instances overlap
SIH_ROTORS = 4  # sihsim_quadx
#: PX4 SIH's IMU as the companion receives it (HIGHRES_IMU at 250 Hz, measured at rest on PX4
#: v1.16: accelerometer 0.068-0.072 m/s^2, gyro 0.0070-0.0073 rad/s standard deviation)
SIH_ACCEL_NOISE_DENSITY = 6.3e-3  # m/s^2/sqrt(Hz)
SIH_GYRO_NOISE_DENSITY = 6.3e-4  # rad/s/sqrt(Hz)
UNSUPPORTED = ("payload", "cables", "arm", "disturbances")


def checked_px4_run(config: Path, status: StatusLine, instance_base: int) -> tuple[Path, dict, int]:
    """What a flight on real PX4 starts from: PX4's folder, the scenario as `gcs run` checks it,
    its vehicle count (PX4's multi-instance ports must hold them from instance_base on)."""
    px4_dir = find_px4()
    if px4_dir is None:
        raise RuntimeError("real PX4 not found: set $PX4_DIR or put PX4 in ../shared/px4/ (run-sih.sh)")
    doc = check_scenario(config, status)
    n = len(doc["vehicles"])
    if not 0 <= instance_base <= MAX_INSTANCES - n:
        raise ConfigError(f"--px4-instance {instance_base} with {n} vehicles: PX4's multi-instance ports allow "
                          f"instances 0 .. {MAX_INSTANCES - 1}")
    return px4_dir, doc, n


def _refuse_unsupported(doc: dict, config: Path) -> None:
    there = [key for key in UNSUPPORTED if doc.get(key)]
    if there:
        raise ConfigError(f"{config}: {', '.join(there)}: PX4 SIH simulates a bare quadrotor; this scenario needs "
                          "the project's physics (fly it without --autopilot px4)")


def write_overlay(config: Path, out_dir: Path, mass_kg: float, max_thrust_n: float, estimate: str,
                  clocks: str = "per_vehicle", imu_noise: tuple[float, float] | None = None,
                  what: str = "--autopilot px4: the scenario flown on real PX4 SIH",
                  payload_sys_id: int | None = None) -> Path:
    """The scenario as the companion flies it on PX4 (TOML: only numbers and plain strings):
    the airframe model it cannot read from PX4's parameters, how its vehicles' clocks relate,
    its pose source, the IMU noise it is sent when not the scenario's, and the payload's
    system id when PX4's vehicles' ids moved it."""
    path = out_dir / "scenario.px4.toml"
    noise = ("" if imu_noise is None else
             f"accel_noise_density = {imu_noise[0]!r}\ngyro_noise_density = {imu_noise[1]!r}\n")
    path.write_text(
        f"# written by gcs run {what}\n"
        f"extends = {json.dumps(str(config.resolve()))}\n\n"
        f"[companion]\nvehicle_clocks = \"{clocks}\"\n\n"
        f"[companion.vehicle]\nmass_kg = {mass_kg!r}\nmax_thrust_n = {max_thrust_n!r}\n\n"
        f"[companion.estimator]\nsource = \"{estimate}\"\n{noise}"
        + ("" if payload_sys_id is None else f"\n[companion.mission]\npayload_sys_id = {payload_sys_id}\n"))
    return path


def _configure(bridge: Px4Bridge, doc: dict, status: StatusLine) -> tuple[float, float]:
    """The airframe model read from every instance (they must agree) and the scenario's [params]
    set on each, where PX4 has them."""
    models = {(bridge.read_param(k, "SIH_MASS"), SIH_ROTORS * bridge.read_param(k, "SIH_T_MAX"))
              for k in range(len(bridge.sys_ids))}
    if len(models) != 1:
        raise RuntimeError(f"the PX4 instances disagree on SIH_MASS / SIH_T_MAX: {sorted(models)}")
    for name, value in doc.get("params", {}).items():
        for k in range(len(bridge.sys_ids)):
            try:
                bridge.read_param(k, name, tries=3)
            except RuntimeError:
                status.say(f"gcs run: PX4 has no parameter {name}: not set")
                break
            bridge.set_param(k, name, value, integer=bridge.param_types[k][name] == mavlink.MAV_PARAM_TYPE_INT32)
    return models.pop()


def _write_truth(rows: list[tuple], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TRUTH_FIELDS)
        for r in rows:
            w.writerow([f"{r[0]:.6f}", r[1], *(f"{x:.4f}" for x in r[2:8]), *(f"{x:.6f}" for x in r[8:])])


def _sim_span_s(rows: list[tuple]) -> float:
    """The longest stretch of one vehicle's own clock the bridge saw (simulated seconds)."""
    spans: dict[int, list[float]] = {}
    for r in rows:
        spans.setdefault(r[1], [r[0], r[0]])[1] = r[0]
    return max((b - a for a, b in spans.values()), default=0.0)


def run_on_px4(config: Path, out_dir: Path, timeout_s: float = 600.0, status: StatusLine | None = None,
               speed: float = 1.0, instance_base: int = 0, estimate: str = "mocap"):
    """One flight of the companion on real PX4 SIH; the same folder and summary as `run_scenario`
    (returns a gcs.runner.RunResult)."""
    from gcs.runner import RunResult, evaluate

    status = status or StatusLine()
    px4_dir, doc, n = checked_px4_run(config, status, instance_base)
    _refuse_unsupported(doc, config)
    out_dir.mkdir(parents=True, exist_ok=True)
    instances = list(range(instance_base, instance_base + n))
    world = WorldReference()
    mocap = doc.get("mocap", {})
    mocap_port = free_port_block(1)
    gcs_port = free_port_block(1)
    px4s: list[Px4Instance] = []
    bridge = recorder = companion = None
    companion_code, wall = None, 0.0
    fleet = FleetStatus()
    companion_log = open(out_dir / "companion.log", "w")
    start_unix_us = int(time.time() * 1e6)
    try:
        for i, v in zip(instances, doc["vehicles"]):
            lat, lon = world.to_global(*v.get("start_ned_m", (0.0, 0.0, 0.0))[:2])
            px4s.append(Px4Instance(px4_dir, i, speed, log_dir=out_dir, env={
                "PX4_HOME_LAT": f"{lat:.9f}", "PX4_HOME_LON": f"{lon:.9f}", "PX4_HOME_ALT": f"{world.alt_m}"}))
        status.say(f"gcs run: {config.name}: {n} PX4 SIH instance(s) ({', '.join(map(str, instances))}) "
                   f"at x{speed:g} real time, waiting until ready")
        for p in px4s:
            p.wait_ready()
        bridge = Px4Bridge(instances, world, ("127.0.0.1", mocap_port) if estimate == "mocap" else None,
                           float(mocap.get("rate_hz", 100.0)), float(mocap.get("position_noise_m", 0.001)),
                           math.radians(float(mocap.get("attitude_noise_deg", 0.1))))
        mass_kg, max_thrust_n = _configure(bridge, doc, status)
        overlay = write_overlay(config, out_dir, mass_kg, max_thrust_n, estimate,
                                imu_noise=(SIH_ACCEL_NOISE_DENSITY, SIH_GYRO_NOISE_DENSITY))
        status.say(f"gcs run: PX4 ready (SIH_MASS {mass_kg:g} kg, thrust {max_thrust_n:g} N), starting the companion")
        recorder = TlogRecorder(gcs_port, observer=fleet,
                                peers=tuple(("127.0.0.1", GCS_PORT_BASE + i) for i in instances)).start()
        bridge.start()
        companion = spawn([
            sys.executable, "-m", "flightstack", "run", str(overlay), "--log", str(out_dir / "companion.csv"),
            "--manifest", str(out_dir / COMPANION_FILE), "--timeout", str(timeout_s),
            *[a for i in instances for a in ("--connect", f"udpin://127.0.0.1:{ONBOARD_REMOTE_BASE + i}")],
            *(["--mocap", f"udpin://127.0.0.1:{mocap_port}"] if estimate == "mocap" else []),
        ], stdout=companion_log, stderr=subprocess.STDOUT)
        wall0 = time.monotonic()
        while (companion_code := companion.poll()) is None:
            wall = time.monotonic() - wall0
            if wall > timeout_s or any(p.proc.poll() is not None for p in px4s):
                companion_code = stop(companion)
                break
            status.show(f"{fleet.view().summary()} | {wall:.0f} s")
            time.sleep(PROGRESS_PERIOD_S)
        wall = time.monotonic() - wall0
    finally:
        if companion is not None:
            stop(companion)
        truth = bridge.stop() if bridge is not None else []
        px4_codes = [p.stop() for p in px4s]
        frames = recorder.stop(out_dir / "flight.tlog") if recorder is not None else 0
        companion_log.close()
    if not (out_dir / COMPANION_FILE).exists():
        raise RuntimeError(f"the companion exited ({companion_code}) before flying:\n"
                           f"{(out_dir / 'companion.log').read_text()[-3000:]}")
    _write_truth(truth, out_dir / "truth.csv")
    sim_s = _sim_span_s(truth)
    manifest = {"format": 1, "process": "px4", "config_file": str(config), "seed": doc.get("sim", {}).get("seed", 0),
                "pace": f"PX4 SIH x{speed:g}", "payload_sysid": None, "sim_time_s": round(sim_s, 3),
                "scenario": {"payload": None, "disturbances": []},
                "vehicles": [{"sysid": i + 1, "px4_instance": i, "exit_code": c} for i, c in zip(instances, px4_codes)],
                "versions": {"px4": "v1.16.0 (SIH)"}}
    (out_dir / SITL_FILE).write_text(json.dumps(manifest, indent=2) + "\n")
    summary = {
        "scenario": doc.get("name", config.stem), "autopilot": "px4", "estimate": estimate,
        "pace": manifest["pace"], "start_time_unix_s": start_unix_us * 1e-6,
        "start_time_utc": datetime.fromtimestamp(start_unix_us * 1e-6, timezone.utc).isoformat(),
        "sim_time_s": manifest["sim_time_s"], "wall_time_s": round(wall, 3),
        "real_time_factor": round(sim_s / wall, 3) if wall > 0 else None,
        "companion_exit_code": companion_code, "px4_exit_codes": px4_codes, "tlog_frames": frames,
    }
    summary.update(evaluate(out_dir)[0])
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    status.close()
    return RunResult(summary, out_dir, max((abs(c or 0) for c in px4_codes), default=0), companion_code)
