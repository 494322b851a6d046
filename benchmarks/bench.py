"""`make bench`: speed of the SITL, printed as a table and written to benchmarks/results.json.

Cases:
  sitl_physics_n{1,3,10}  the truth dynamics alone: one compiled RK4 call per 1 kHz step
  sitl_full_n{1,3,10}     the whole SITL unpaced: physics, autopilots (armed, flying a
                          takeoff and hover), every default telemetry stream of both links
                          encoded and sent over UDP (nobody listening), inbound polled
Real-time factor = simulated seconds / wall seconds, on one core (median of repeats).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from gcs.ports import sitl_port_bases
from sitl.dynamics import quadrotor as quad
from sitl.runtime.fleet import Fleet
from sitl.scenario import default_scenario
from sitl.vehicle_model import load_vehicle_model

RESULTS = Path(__file__).resolve().parent / "results.json"
REPEATS = 3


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
            before = sum(lk.udp.datagrams_sent for ep in fleet.endpoints for lk in ep.links)
            end = fleet.t_us + int(sim_s * 1e6)
            t0 = time.perf_counter()
            while fleet.t_us < end:
                fleet.step()
            walls.append(time.perf_counter() - t0)
            sent = sum(lk.udp.datagrams_sent for ep in fleet.endpoints for lk in ep.links) - before
            assert all(ap.armed and not ap.land.landed for ap in fleet.autopilots), "vehicles did not fly"
        finally:
            fleet.close()
    wall = statistics.median(walls)
    return {"case": f"sitl_full_n{n}", "vehicles": n, "sim_s": sim_s, "wall_s": round(wall, 4),
            "real_time_factor": round(sim_s / wall, 1), "datagrams_per_sim_s": round(sent / sim_s)}


def main() -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core, as the goals say
    results = [physics_case(n) for n in (1, 3, 10)] + [full_case(n) for n in (1, 3, 10)]
    print(f"{'case':<20} {'vehicles':>8} {'sim s':>7} {'wall s':>8} {'x real time':>12}")
    for r in results:
        print(f"{r['case']:<20} {r['vehicles']:>8} {r['sim_s']:>7g} {r['wall_s']:>8.3f} {r['real_time_factor']:>12.1f}")
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
