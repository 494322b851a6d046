"""`gcs run CONFIG.toml --out DIR`: one scenario end to end, SITL and companion as real processes.

1. pick free loopback ports; start `python -m sitl run CONFIG` (lockstep or real
   time, truth log to DIR/truth.csv) and wait until it runs;
2. record the GCS-port traffic to DIR/flight.tlog;
3. start `python -m flightstack run CONFIG` on the SITL's ports, log to
   DIR/companion.csv, and wait for it to finish the scenario;
4. stop the SITL, write DIR/summary.json and the plots.

The three packages meet only through MAVLink and these files: nothing here
imports `sitl` or `flightstack`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from gcs import dual_arm_report, manipulator_report, swing_report
from gcs.manifests import COMPANION_FILE, SITL_FILE, RunManifests
from gcs.ports import sitl_port_bases
from gcs.processes import Interrupted, PROGRESS_PERIOD_S, check_scenario, spawn, stop, wait_exit, wait_until_running
from gcs.progress import FleetStatus, StatusLine
from gcs.report import load_tracks, plot, vehicle_metrics
from gcs.tlog import TlogRecorder
from gcs.transport_report import load_payload_reference, load_truth_table, plot_transport, transport_metrics

#: the report modules of the missions whose methods are compared (papers 001, 002, 003), by
#: kind, and their key in summary.json
COMPARED = {"swing": (swing_report, "swing"), "manipulator": (manipulator_report, "manipulator"),
            "dual_arm": (dual_arm_report, "dual_arm")}



@dataclass(frozen=True)
class RunResult:
    summary: dict
    out_dir: Path
    sitl_exit_code: int
    companion_exit_code: int
    method_run: object = None  # a compared scenario's loaded run (swing_report / manipulator_report)


def outcome(run: RunManifests, companion_code: int, sitl_code: int) -> str:
    """The run's outcome: "completed", "failsafe: <sysid, mode, time>" (an autopilot took a
    vehicle over: the companion stopped claiming it) or "aborted: <why>"."""
    if companion_code == 0 and sitl_code == 0:
        return "completed"
    failsafes = [v["failure"].removeprefix("failsafe: ") for v in run.companion.get("vehicles", [])
                 if v.get("phase") == "failsafe"]
    if failsafes:
        return "failsafe: " + "; ".join(failsafes)
    if companion_code != 0:
        return f"aborted: {run.companion.get('exit_reason', f'the companion exited {companion_code}')}"
    return f"aborted: the sitl exited {sitl_code}"


def _write_interrupted_summary(out_dir: Path, config: Path, pace: str, why: Interrupted, sitl_code: int,
                               companion_code: int | None, frames: int) -> None:
    """summary.json of a run stopped by a signal: what was flown until then (no figures or plots)."""
    summary = {"scenario": config.stem, "pace": pace, "outcome": f"interrupted: {why}", "sitl_exit_code": sitl_code,
               "companion_exit_code": companion_code, "tlog_frames": frames}
    try:
        summary["sim_time_s"] = RunManifests.load(out_dir).sim_time_s
    except (OSError, ValueError, KeyError):
        pass  # a process stopped before it wrote its manifest
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def _fly(companion: subprocess.Popen, sitl: subprocess.Popen, fleet: FleetStatus, status: StatusLine, label: str,
         wall0: float, timeout_s: float) -> int:
    """Wait for the companion to finish, showing the fleet's phase, simulated time and speed;
    stop it when timeout_s passes or the SITL exits under it. Returns its exit code."""
    while True:
        wall = time.monotonic() - wall0
        if wall > timeout_s or sitl.poll() is not None:
            return stop(companion)
        view = fleet.view()
        rtf = view.sim_time_s / wall if wall > 0 else 0.0
        status.show(f"{label}{view.summary()} | t = {view.sim_time_s:.1f} s simulated | x{rtf:.2f} real time | "
                    f"{wall:.0f} s")
        if (code := wait_exit(companion, PROGRESS_PERIOD_S)) is not None:  # the moment it exits
            return code


def _transport_report(run: RunManifests, tracks, out_dir: Path) -> dict:
    """The payload's part of the summary, and the transport plots (gcs.transport_report)."""
    payload, carriers = run.payload_sysid, run.carriers
    truth = load_truth_table(out_dir / "truth.csv")
    ref_t, ref = load_payload_reference(out_dir / "companion.csv")
    metrics = transport_metrics(truth, payload, carriers, ref_t, ref)
    in_mission = {tr.sysid: (tr.t_s[tr.in_mission], tr.reference_enu[tr.in_mission]) for tr in tracks}
    setpoints = {tr.sysid: (tr.t_s, tr.setpoint_q_enu_flu) for tr in tracks}
    plot_transport(truth, payload, carriers, ref_t, ref, in_mission, setpoints, out_dir)
    return metrics


def evaluate(out_dir: Path, run: RunManifests | None = None) -> tuple[dict, object]:
    """What a flown run's folder gives: each vehicle's tracking and estimate figures, the
    mission's own (payload, swing or manipulator), the plots; and, for a compared mission, its
    loaded run (for --compare's overlays). From the logs and manifests alone: `gcs report DIR`."""
    run = run or RunManifests.load(out_dir)
    tracks = load_tracks(out_dir / "truth.csv", out_dir / "companion.csv")
    out: dict = {"vehicles": [vehicle_metrics(t) for t in tracks]}
    method_run = None
    if run.mission["kind"] in COMPARED:
        report, key = COMPARED[run.mission["kind"]]
        method_run = report.load_run(out_dir, run)
        out[key] = {"controller": run.method, **report.metrics(method_run)}
        report.plot([method_run], out_dir)
    elif run.payload_sysid is not None:
        out["payload"] = _transport_report(run, tracks, out_dir)
    plot(tracks, out_dir)
    return out, method_run


def compare_controllers(config: Path, out_dir: Path, pace: str = "lockstep", timeout_s: float = 600.0,
                        status: StatusLine | None = None, start_unix_s: float | None = None) -> dict:
    """The comparison of paper 001 (swing) or paper 003 (manipulator): the scenario flown by each
    method (out_dir/<method>/), then summary.json with every method's figures, table.md (tables
    1-3) and the overlaid plots."""
    results, runs, codes = {}, [], {}
    status = status or StatusLine()
    doc = check_scenario(config, status)
    kind = doc.get("companion", {}).get("mission", {}).get("kind")
    if kind not in COMPARED:
        raise ValueError(f"{config}: --compare needs [companion.mission] kind = {' or '.join(map(repr, COMPARED))}")
    report, key = COMPARED[kind]
    for k, name in enumerate(report.METHODS):
        result = run_scenario(config, out_dir / name, pace, timeout_s, status, controller=name,
                              start_unix_s=start_unix_s, label=f"[{k + 1}/{len(report.METHODS)} {name}] ",
                              checked=doc)
        results[name] = result.summary[key]
        codes[name] = (result.sitl_exit_code, result.companion_exit_code)
        runs.append(result.method_run)
    status.show("report: the comparison's table and plots")
    report.plot(runs, out_dir)
    status.close()
    text = report.table(results)
    (out_dir / "table.md").write_text(text + "\n")
    summary = {"scenario": str(doc.get("name", config.stem)), "pace": pace, "controllers": results,
               "exit_codes": {k: {"sitl": a, "companion": b} for k, (a, b) in codes.items()}, "table": text}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def run_scenario(config: Path, out_dir: Path, pace: str = "lockstep", timeout_s: float = 600.0,
                 status: StatusLine | None = None, controller: str | None = None,
                 start_unix_s: float | None = None, label: str = "", checked: dict | None = None) -> RunResult:
    """One flight. controller: paper 001's or 003's method for a swing or manipulator scenario
    (`flightstack run --controller`); None keeps the scenario's. start_unix_s: the instant the
    lockstep tlog counts simulated time from (None: the wall clock now; give one for runs that
    must be byte-identical). status: where progress goes (a status line on stdout by default),
    each line prefixed with label. The scenario is checked first (`check_scenario`; checked:
    the file as the caller's check resolved it): a bad file raises ConfigError and nothing is
    started or written."""
    status = status or StatusLine()
    run0 = time.monotonic()
    doc = checked if checked else check_scenario(config, status)
    file_pace = doc.get("pace", {}).get("mode")
    if file_pace is not None and file_pace != pace:
        status.say(f"gcs run: {label}{config.name}: its [pace] mode = \"{file_pace}\" is not used: the run is "
                   f"{pace} (gcs run's --lockstep or --realtime; lockstep when neither is given)")
    out_dir.mkdir(parents=True, exist_ok=True)
    n = len(doc["vehicles"])
    onboard_bind, onboard_remote, gcs_bind, gcs_remote, mocap_bind, mocap_remote = sitl_port_bases(n)
    sitl_cmd = [
        sys.executable, "-m", "sitl", "run", str(config), f"--{pace}",
        "--truth-log", str(out_dir / "truth.csv"), "--manifest", str(out_dir / SITL_FILE),
        "--onboard-bind-base", str(onboard_bind), "--onboard-remote-base", str(onboard_remote),
        "--gcs-bind-base", str(gcs_bind), "--gcs-remote-port", str(gcs_remote),
        "--mocap-bind-port", str(mocap_bind), "--mocap-remote-port", str(mocap_remote),
    ]
    companion_cmd = [
        sys.executable, "-m", "flightstack", "run", str(config), "--log", str(out_dir / "companion.csv"),
        "--manifest", str(out_dir / COMPANION_FILE),
        "--mocap", f"udpin://127.0.0.1:{mocap_remote}", "--timeout", str(timeout_s),
        *[a for i in range(n) for a in ("--connect", f"udpin://127.0.0.1:{onboard_remote + i}")],
        *(["--controller", controller] if controller else []),
    ]
    start_unix_us = int(round((time.time() if start_unix_s is None else start_unix_s) * 1e6))
    fleet = FleetStatus()
    recorder = TlogRecorder(gcs_remote, stamp="sim" if pace == "lockstep" else "wall",
                            start_unix_us=start_unix_us, observer=fleet).start()
    sitl_log = open(out_dir / "sitl.log", "w")
    companion_log = open(out_dir / "companion.log", "w")
    sitl = spawn(sitl_cmd, stdout=sitl_log, stderr=subprocess.STDOUT)
    companion = None
    interrupted: Interrupted | None = None
    try:
        # the companion starts alongside: its imports and set-up (~0.5 s) overlap the SITL's
        # start-up, and it waits for the vehicles' telemetry (on their clocks: no timeout runs)
        companion_started = time.monotonic()
        companion = spawn(companion_cmd, stdout=companion_log, stderr=subprocess.STDOUT)
        running = wait_until_running(sitl, out_dir / "sitl.log", status, label)
        status.say(f"gcs run: {label}{config.name}: sitl running ({pace}), the companion started alongside")
        wall0 = max(running, companion_started)  # the flight can begin from here
        companion_code = _fly(companion, sitl, fleet, status, label, wall0, timeout_s)
        flown = time.monotonic()
        wall = flown - wall0
    except Interrupted as exc:
        interrupted = exc
    finally:
        companion_code = stop(companion) if companion is not None else None
        sitl_code = stop(sitl)
        sitl_log.close()
        companion_log.close()
        frames = recorder.stop(out_dir / "flight.tlog")
    if interrupted is not None:
        _write_interrupted_summary(out_dir, config, pace, interrupted, sitl_code, companion_code, frames)
        status.close()
        raise interrupted
    try:
        status.show(f"{label}report: summary and plots")
        if not (out_dir / "companion.csv").exists() or not (out_dir / COMPANION_FILE).exists():
            raise RuntimeError(f"the companion exited ({companion_code}) before flying:\n"
                               f"{(out_dir / 'companion.log').read_text()[-3000:]}")
        run = RunManifests.load(out_dir)
        sim_s = run.sim_time_s
        summary = {
            "scenario": run.companion["name"],
            "seed": run.sitl["seed"],
            "pace": pace,
            "start_time_unix_s": start_unix_us * 1e-6,
            "start_time_utc": datetime.fromtimestamp(start_unix_us * 1e-6, timezone.utc).isoformat(),
            "sim_time_s": sim_s,
            "wall_time_s": round(wall, 3),  # from the SITL running (and the companion started) to the companion's end
            "real_time_factor": round(sim_s / wall, 3) if wall > 0 else None,
            "companion_exit_code": companion_code,
            "sitl_exit_code": sitl_code,
            "outcome": outcome(run, companion_code, sitl_code),
            "tlog_frames": frames,
        }
        evaluation, method_run = evaluate(out_dir, run)
        summary.update(evaluation)
        first = fleet.view().first_wall_s
        # wall seconds from the start of this run to each step (docs/performance.md, "Start-up")
        summary["wall_timeline_s"] = {name: round(t - run0, 3) for name, t in (
            ("sitl_running", wall0), ("first_takeoff", first.get("taking off")), ("mission", first.get("mission")),
            ("flight_done", flown), ("report_done", time.monotonic())) if t is not None}
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        status.close()
    except Interrupted as exc:  # while the report was being written: the flight's files are all there
        _write_interrupted_summary(out_dir, config, pace, exc, sitl_code, companion_code, frames)
        raise
    return RunResult(summary, out_dir, sitl_code, companion_code, method_run)

