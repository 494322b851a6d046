"""The simulation loop without I/O: N vehicles' physics and their autopilots.

One `step()` is one control period: every autopilot reads its estimate and
commands its rotors, then the physics advances `physics_steps_per_tick` RK4
steps. Time is kept in integer microseconds so that it never drifts. Socket and
clock handling live in `sitl.runtime.fleet`; this part is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.inputs import Estimate
from sitl.dynamics import quadrotor as quad
from sitl.dynamics.battery import CELL_FULL_V, BatteryState, battery_step
from sitl.rotation import q_rotate_inv
from sitl.vehicle_model import GRAVITY_M_S2, VehicleModel


@dataclass(frozen=True)
class VehicleSetup:
    model: VehicleModel
    start_ned_m: tuple[float, float, float]  # world NED, on the ground (z = 0)
    yaw_rad: float = 0.0


class Simulation:
    def __init__(
        self,
        vehicles: list[VehicleSetup],
        autopilots: list[Autopilot],
        physics_dt_us: int,
        physics_steps_per_tick: int,
    ):
        n = len(vehicles)
        self.vehicles = vehicles
        self.autopilots = autopilots
        self.dt_us = physics_dt_us
        self.steps = physics_steps_per_tick
        self.tick_us = physics_dt_us * physics_steps_per_tick
        self.t_us = 0
        self.X = np.array([quad.initial_state(v.start_ned_m, v.yaw_rad) for v in vehicles])
        self.P = np.array([quad.pack_params(v.model, GRAVITY_M_S2) for v in vehicles])
        self.W_cmd = np.zeros((n, 4))
        self.F_ext = np.zeros((n, 3))
        self.Tau_ext = np.zeros((n, 3))
        self.origins = [(v.start_ned_m[0], v.start_ned_m[1], 0.0) for v in vehicles]
        # specific force over the last period, body FRD [m/s^2] (what an IMU integrates)
        self.specific_force_frd = [(0.0, 0.0, -GRAVITY_M_S2)] * n
        # compile (or load from cache) the physics kernel now, not in the first period
        quad.step_fleet(self.X.copy(), self.W_cmd, self.P, self.F_ext, self.Tau_ext, 1e-3, 0)
        self.batteries = [BatteryState(voltage_v=v.model.battery_cells * CELL_FULL_V) for v in vehicles]

    def estimate(self, i: int) -> Estimate:
        """Vehicle i's estimate in its own local frame (origin at its start point)."""
        x = self.X[i].tolist()
        ox, oy, oz = self.origins[i]
        return Estimate(
            t_us=self.t_us,
            position_ned_m=(x[0] - ox, x[1] - oy, x[2] - oz),
            velocity_ned_m_s=(x[3], x[4], x[5]),
            q=(x[6], x[7], x[8], x[9]),
            rates_frd_rad_s=(x[10], x[11], x[12]),
        )

    def sync_clocks(self) -> None:
        """Give every autopilot the current time, before inputs for this period are applied."""
        for ap in self.autopilots:
            ap.t_us = self.t_us

    def step(self) -> None:
        """Advance one control period."""
        for i, ap in enumerate(self.autopilots):
            self.W_cmd[i] = ap.tick(self.estimate(i))
        v_before = self.X[:, 3:6].copy()
        quad.step_fleet(self.X, self.W_cmd, self.P, self.F_ext, self.Tau_ext, self.dt_us * 1e-6, self.steps)
        self.t_us += self.tick_us
        accel = (self.X[:, 3:6] - v_before) / (self.tick_us * 1e-6)
        dt_s = self.tick_us * 1e-6
        for i, v in enumerate(self.vehicles):
            a = accel[i]
            q = tuple(self.X[i, 6:10])
            self.specific_force_frd[i] = q_rotate_inv(q, (a[0], a[1], a[2] - GRAVITY_M_S2))
            m = v.model
            self.batteries[i] = battery_step(
                self.batteries[i], self.X[i, 13:17].tolist(), m.hover_rotor_speed_rad_s,
                m.hover_current_a, m.battery_cells, m.battery_capacity_mah, dt_s,
            )
