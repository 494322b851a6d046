"""The physics kernels compiled ahead of a run.

The truth dynamics (`sitl.dynamics.quadrotor`, `sitl.dynamics.cables`) are numba kernels
compiled on first use and cached on disk (in `NUMBA_CACHE_DIR` if it is set, else beside
their sources). A cold compile of every kernel takes ~50 s on the project's 2-core
machine (~40 s of it the payload kernel's); a warm start loads every kernel in well under a
second. `sitl compile` (run by the Makefile's install step) and the start of `sitl run` both
call `compile_kernels`, so that a run never compiles in its first control period. Before any of them runs, the cache
entries of those whose sources changed are emptied (`sitl.runtime.kernel_cache`: numba itself
notices a change to a kernel's own file only).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.cascade import cascade_fleet
from sitl.autopilot.fixed_time_attitude import N_K, N_S, fixed_time_step
from sitl.autopilot.params import Parameters, default_specs
from sitl.dynamics import cables
from sitl.dynamics.battery import battery_fleet
from sitl.dynamics import quadrotor as quad
from sitl.mavlink import compiled_streams
from sitl.mavlink.mocap_stream import MocapFrameWriter, covariance, encode_mocap_frames
from sitl.runtime.kernel_cache import flush_stale
from sitl.runtime.setup import CableSetup, PayloadSetup, VehicleSetup
from sitl.runtime.simulation import Simulation
from sitl.scenario import SimSettings, default_scenario
from sitl.sensors.fleet_step import sense_fleet
from sitl.sensors.mocap import BodyId, add_noise

KERNELS = (quad.step_fleet, quad.rotation_matrix, quad.rotor_wrench, cables.step_coupled, sense_fleet, battery_fleet,
           cascade_fleet, compiled_streams.encode_frames, add_noise, encode_mocap_frames, fixed_time_step)


@dataclass(frozen=True)
class KernelReport:
    wall_s: float
    compiled: int  # kernels compiled now (a cold or stale cache)
    loaded: int  # kernels loaded from the cache
    cache_dir: str

    def describe(self) -> str:
        return (f"physics kernels ready in {self.wall_s:.1f} s ({self.compiled} compiled, {self.loaded} loaded; "
                f"cache {self.cache_dir})")


def compile_kernels() -> KernelReport:
    """Compile (or load from numba's cache) every kernel the simulation calls, with the
    argument types it calls them with: by building a `Simulation` of one vehicle carrying a
    payload on one cable (its constructor runs both the vehicle and the coupled kernel once),
    stepping it once (the sensors' kernel), the control cascade's, the telemetry's, the motion
    capture's and the fixed-time attitude law's kernels and the truth log's helpers on it."""
    t0 = time.perf_counter()
    flush_stale(KERNELS)
    sim_cfg = SimSettings()
    model = default_scenario().vehicles[0].model
    autopilot = Autopilot(Parameters(default_specs(model, 1)), 1.0 / sim_cfg.autopilot_rate_hz, 0.0)
    payload = PayloadSetup(0.5, (0.0, 0.0, 0.0), (CableSetup(0, 1.0),))
    sim = Simulation([VehicleSetup(model, (0.0, 0.0, 0.0))], [autopilot], sim_cfg.physics_dt_us,
                     sim_cfg.physics_steps_per_tick, payload=payload)
    quad.rotor_wrench(sim.X[0, quad.ROTORS], sim.P[0])
    sim.step()  # the sensors' and the batteries' kernels
    autopilot.cascade.bank.run()  # the control cascade's (nothing is asked of it on the ground: loaded, not run)
    compiled_streams.FrameWriter().frames(np.zeros(compiled_streams.N_R), [0], 0, 1, 1)  # the telemetry's
    poses = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    add_noise(poses, np.zeros((1, 6)), 0.0, 0.0, poses)  # the motion capture's
    MocapFrameWriter(covariance(0.0, 0.0)).frames(0, (BodyId(1),), poses)
    q = (1.0, 0.0, 0.0, 0.0)
    fixed_time_step(np.zeros(N_S), q, (0.0, 0.0, 0.0), q, np.ones(N_K), 0.004)  # paper 000's attitude law's
    return KernelReport(time.perf_counter() - t0, sum(sum(k.stats.cache_misses.values()) for k in KERNELS),
                        sum(sum(k.stats.cache_hits.values()) for k in KERNELS), KERNELS[0].stats.cache_path)

