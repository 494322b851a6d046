"""`make bench`: speed of the SITL, printed as a table and written to benchmarks/results.json.

Cases:
  sitl_physics_n{1,3,10}     the truth dynamics alone: one compiled RK4 call per 1 kHz step
  sitl_physics_payload_n{1,3,10}  vehicles and a payload on taut cables (paper 000's
                             geometry), the coupled Udwadia-Kalaba kernel, 1 kHz, called as the
                             SITL calls it: once per 4 ms control period
  sitl_full_n{1,3,10}        the whole SITL unpaced: physics, autopilots (armed, flying a
                             takeoff and hover), every default telemetry stream of both links
                             encoded and sent over UDP (nobody listening), inbound polled
  loop_lockstep_n{1,3,10}    SITL + companion processes over UDP in lockstep (`gcs run`):
                             IMU at 250 Hz, estimator on, control at 250 Hz, the whole flight
                             (takeoff, a 3 m formation square, landing)
  loop_realtime_latency_n10  the same in real time, 10 vehicles: telemetry-to-setpoint
                             latency (the SITL times each stamp until its answer arrives)
  scenario_*                 the shipped scenarios as `gcs run --lockstep` flies them: tether3
                             (`make demo`), tether10, swing1 (paper 001's correction),
                             manipulator_stiff (paper 003's compensated law)
Real-time factor = simulated seconds / wall seconds. The sitl_* cases run pinned to
one core (median of repeats); the loop and scenario cases use both cores, one run each.
Each case with a goal (issue 17) prints it beside its figure; results.json also records the
commit and the machine's core count. `python -m benchmarks.bench --scaling` runs the payload
physics, the full SITL and the closed loop at 1, 3, 10 and 30 vehicles instead (scaling.json).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.manifests import RunManifests
from gcs.ports import sitl_port_bases
from gcs.progress import StatusLine
from gcs.runner import run_scenario
from sitl.dynamics import quadrotor as quad
from sitl.runtime.fleet import Fleet
from sitl.scenario import default_scenario
from sitl.vehicle_model import load_vehicle_model

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results.json"
SCALING = ROOT / "benchmarks" / "scaling.json"  # `python -m benchmarks.bench --scaling`
REPEATS = 3
#: case -> (the figure, the goal it must reach or stay under)
GOALS = {
    "sitl_physics_payload_n10": ("real_time_factor", 100.0),
    "sitl_full_n3": ("real_time_factor", 20.0),
    "sitl_full_n10": ("real_time_factor", 10.0),
    "loop_lockstep_n1": ("real_time_factor", 20.0),
    "loop_lockstep_n3": ("real_time_factor", 10.0),
    "loop_lockstep_n10": ("real_time_factor", 3.0),
    "loop_realtime_latency_n10": ("latency_p99_ms_worst_vehicle", 2.0),
    "scenario_tether3": ("real_time_factor", 5.0),
    "scenario_tether10": ("real_time_factor", 2.0),
}
#: scenario cases: (case, scenario file, method)
SCENARIOS = (("scenario_tether3", "tether3", None), ("scenario_tether10", "tether10", None),
             ("scenario_swing1", "swing1", "correction"), ("scenario_manipulator_stiff", "manipulator_stiff", "compensated"))


def physics_case(n: int, sim_s: float = 10.0) -> dict:
    model = load_vehicle_model(Path(__file__).resolve().parents[1] / "configs" / "vehicles" / "paper000_quad.toml")
    p = quad.pack_params(model)
    X = np.tile(quad.initial_state((0.0, 0.0, -10.0)), (n, 1))
    W = np.full((n, 4), model.hover_rotor_speed_rad_s * 1.001)
    P, F, T = np.tile(p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    quad.step_fleet(X, W, P, F, T, 1e-3, 1)  # compile / load
    steps = int(sim_s * 1000)
    walls = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(steps):
            quad.step_fleet(X, W, P, F, T, 1e-3, 1)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return {"case": f"sitl_physics_n{n}", "vehicles": n, "sim_s": sim_s, "wall_s": round(wall, 4),
            "real_time_factor": round(sim_s / wall, 1), "us_per_step": round(wall / steps * 1e6, 2)}


def payload_case(n: int, sim_s: float = 10.0) -> dict:
    from sitl.dynamics import cables

    model = load_vehicle_model(Path(__file__).resolve().parents[1] / "configs" / "vehicles" / "paper000_quad.toml")
    L, m_p = 1.5, 0.5
    horizontal, vertical = L / math.sqrt(3), L * math.sqrt(2 / 3)  # the cable angle of paper 000 §4.1
    angles = [2 * math.pi * i / n for i in range(n)]
    X = np.array([quad.initial_state((horizontal * math.cos(a), horizontal * math.sin(a), -10.0)) for a in angles])
    P = np.tile(quad.pack_params(model, ground_z_m=1e6), (n, 1))
    w = math.sqrt((model.mass_kg + m_p / n) * 9.80665 / (4 * model.thrust_coef_n_s2))
    X[:, 13:17] = w
    W = np.full((n, 4), w)
    Pp = cables.pack_payload_params(m_p, 0.0, 1e6, 9.80665, 10.0, 10.0)
    Xp = np.array([0.0, 0.0, -10.0 + vertical, 0.0, 0.0, 0.0])
    cv, cl, co = np.arange(n), np.full(n, L), np.zeros((n, 3))
    taut, on_ground, F, T = np.ones(n, dtype=np.bool_), np.array([False]), np.zeros((n, 3)), np.zeros(n + 1)
    cables.step_coupled(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground, F, 1e-3, 4, T)  # compile / load
    calls = int(sim_s * 250)
    walls = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(calls):
            cables.step_coupled(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground, F, 1e-3, 4, T)
        walls.append(time.perf_counter() - t0)
    assert taut.all() and T[:n].min() > 0.0, "the cables went slack: not the case measured"
    wall = statistics.median(walls)
    return {"case": f"sitl_physics_payload_n{n}", "vehicles": n, "sim_s": sim_s, "wall_s": round(wall, 4),
            "real_time_factor": round(sim_s / wall, 1), "us_per_step": round(wall / (calls * 4) * 1e6, 2)}


def full_case(n: int, sim_s: float = 20.0) -> dict:
    walls, sent = [], 0
    for _ in range(REPEATS):
        fleet = Fleet(default_scenario(n).on_ports(*sitl_port_bases(n)))
        try:
            while fleet.t_us < 1_100_000:  # past preflight
                fleet.step()
            for ap in fleet.autopilots:
                ap.arm()
                ap.takeoff(None)
            before = sum(lk.transport.datagrams_sent for ep in fleet.endpoints for lk in ep.links)
            end = fleet.t_us + int(sim_s * 1e6)
            t0 = time.perf_counter()
            while fleet.t_us < end:
                fleet.step()
            walls.append(time.perf_counter() - t0)
            sent = sum(lk.transport.datagrams_sent for ep in fleet.endpoints for lk in ep.links) - before
            assert all(ap.armed and not ap.land.landed for ap in fleet.autopilots), "vehicles did not fly"
        finally:
            fleet.close()
    wall = statistics.median(walls)
    return {"case": f"sitl_full_n{n}", "vehicles": n, "sim_s": sim_s, "wall_s": round(wall, 4),
            "real_time_factor": round(sim_s / wall, 1), "datagrams_per_sim_s": round(sent / sim_s)}


def loop_scenario(n: int, directory: Path, pace: str) -> Path:
    """n paper-000 vehicles on a 3 m grid flying a 3 m square (companion defaults otherwise)."""
    cols = math.ceil(math.sqrt(n))
    vehicles = "".join(
        f"[[vehicles]]\nmodel = \"paper000_quad\"\nstart_ned_m = [{3.0 * (i // cols)}, {3.0 * (i % cols)}, 0.0]\n\n"
        for i in range(n)
    )
    path = directory / f"loop_n{n}_{pace}.toml"
    path.write_text(
        f"name = \"loop_n{n}\"\n[sim]\nseed = 1\n[pace]\nmode = \"{pace}\"\nlockstep_timeout_s = 10.0\n"
        "[params]\nMIS_TAKEOFF_ALT = 2.0\n"
        "[companion]\ntakeoff_alt_m = 2.0\n[companion.mission]\nside_m = 3.0\naltitude_m = 2.5\n"
        "segment_s = 3.0\nlaps = 1\nhold_s = 1.0\n\n" + vehicles
    )
    return path


def completed(summary: dict) -> bool:
    """The run's own verdict (`gcs run`'s summary: both processes exited 0), not the companion's
    exit code alone: a SITL that had to be killed at the end is not a completed run."""
    return summary["outcome"] == "completed"


def loop_lockstep_case(n: int, directory: Path, status: StatusLine) -> dict:
    result = run_scenario(loop_scenario(n, directory, "lockstep"), directory / f"lockstep_n{n}", "lockstep",
                          timeout_s=1200, status=status, label=f"loop_lockstep_n{n}: ")
    s = result.summary
    return {"case": f"loop_lockstep_n{n}", "vehicles": n, "sim_s": s["sim_time_s"], "wall_s": s["wall_time_s"],
            "real_time_factor": s["real_time_factor"], "completed": completed(s),
            "pos_rms_error_m_max": max(v["pos_rms_error_m"] for v in s["vehicles"])}


def loop_latency_case(n: int, directory: Path, status: StatusLine) -> dict:
    result = run_scenario(loop_scenario(n, directory, "realtime"), directory / f"realtime_n{n}", "realtime",
                          timeout_s=1200, status=status, label=f"loop_realtime_latency_n{n}: ")
    manifest = RunManifests.load(directory / f"realtime_n{n}").sitl
    lat = [(v["latency_ms"]["p50"], v["latency_ms"]["p99"]) for v in manifest["vehicles"] if v["latency_ms"]]
    s = result.summary
    return {"case": f"loop_realtime_latency_n{n}", "vehicles": n, "sim_s": s["sim_time_s"], "wall_s": s["wall_time_s"],
            "real_time_factor": s["real_time_factor"], "completed": completed(s),
            "latency_p50_ms": round(statistics.median(p for p, _ in lat), 3),
            "latency_p99_ms_worst_vehicle": round(max(q for _, q in lat), 3)}


def scenario_case(name: str, scenario: str, method: str | None, directory: Path, status: StatusLine) -> dict:
    result = run_scenario(ROOT / "configs" / "scenarios" / f"{scenario}.toml", directory / name, "lockstep",
                          timeout_s=1800, status=status, controller=method, label=f"{name}: ")
    s = result.summary
    n = len(RunManifests.load(directory / name).sitl["scenario"]["vehicles"])
    return {"case": name, "vehicles": n, "sim_s": s["sim_time_s"],
            "wall_s": s["wall_time_s"], "real_time_factor": s["real_time_factor"],
            "completed": completed(s), **({"method": method} if method else {})}


def goal(r: dict) -> str:
    """The case's goal and whether it is met ("" without one)."""
    if r["case"] not in GOALS:
        return ""
    key, target = GOALS[r["case"]]
    value = r.get(key)
    if key.startswith("latency"):
        return f"p99 <= {target:g} ms: {'met' if value is not None and value <= target else 'NOT met'}"
    return f">= {target:g}x: {'met' if value is not None and value >= target else 'NOT met'}"


def row(r: dict) -> str:
    other = ", ".join(f"{k} {v}" for k, v in r.items() if k not in ("case", "vehicles", "sim_s", "wall_s", "real_time_factor"))
    return (f"{r['case']:<26} {r['vehicles']:>8} {r['sim_s']:>8g} {r['wall_s']:>8.3f} "
            f"{r['real_time_factor']:>12.2f}  {goal(r):<22} {other}")


def commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def plan(directory: Path, status: StatusLine, scaling: bool) -> list[tuple]:
    """The cases to run: (name, case, vehicles, pinned to one core). The sitl_* cases on one core,
    as the goals say; the loop cases are two processes: both cores. scaling: physics, full SITL
    and the closed loop at 1, 3, 10 and 30 vehicles instead (docs/performance.md)."""
    loop = lambda n: loop_lockstep_case(n, directory, status)  # noqa: E731
    if scaling:
        counts = (1, 3, 10, 30)
        return ([("sitl_physics_payload", payload_case, n, True) for n in counts]
                + [("sitl_full", full_case, n, True) for n in counts]
                + [("loop_lockstep", loop, n, False) for n in counts])
    cases = [("sitl_physics", physics_case, n, True) for n in (1, 3, 10)]
    cases += [("sitl_physics_payload", payload_case, n, True) for n in (1, 3, 10)]
    cases += [("sitl_full", full_case, n, True) for n in (1, 3, 10)]
    cases += [("loop_lockstep", loop, n, False) for n in (1, 3, 10)]
    cases.append(("loop_realtime_latency", lambda n: loop_latency_case(n, directory, status), 10, False))
    cases += [(name, lambda n, name=name, sc=sc, m=m: scenario_case(name, sc, m, directory, status), None, False)
              for name, sc, m in SCENARIOS]
    return cases


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The bench's options (an unknown one is an error, not a run of the whole bench)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench", description=__doc__, allow_abbrev=False,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scaling", action="store_true",
                        help="the scaling cases at 1, 3, 10 and 30 vehicles instead (benchmarks/scaling.json)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    scaling = parse_args(argv).scaling
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    status = StatusLine(sys.stderr)  # progress on stderr, the table and JSON on stdout
    with tempfile.TemporaryDirectory() as tmp:
        cases = plan(Path(tmp), status, scaling)
        print(f"{'case':<26} {'vehicles':>8} {'sim s':>8} {'wall s':>8} {'x real time':>12}  {'goal':<22} other",
              flush=True)
        results = []
        t0 = time.monotonic()
        for k, (name, case, n, pinned) in enumerate(cases):
            status.show(f"bench: [{k + 1}/{len(cases)}] {name}{'' if n is None else f'_n{n}'} "
                        f"({time.monotonic() - t0:.0f} s so far)")
            if cores:
                os.sched_setaffinity(0, {cores[0]} if pinned else set(cores))
            results.append(case(n))
            status.close()
            print(row(results[-1]), flush=True)
    run = {"commit": commit(), "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "cpu_count": os.cpu_count(), "cores_used": len(cores) or None, "machine": platform.machine(),
           "python": platform.python_version(), "results": results}
    (SCALING if scaling else RESULTS).write_text(json.dumps(run, indent=2) + "\n")
    print(json.dumps(run))
    return 0


if __name__ == "__main__":
    sys.exit(main())
