"""The simulation loop without I/O: N vehicles' physics, sensors and autopilots.

One `step()` is one control period: every autopilot reads its estimate and
commands its rotors (`tick(i)` runs one ahead of the others when its inputs are in),
the physics advances `physics_steps_per_tick` RK4 steps, then each vehicle's IMU
is sampled and its autopilot estimate formed from the new truth, all vehicles in
one compiled call (`sitl.sensors.fleet_step`), and every battery stepped in another
(`sitl.dynamics.battery`). The IMU sees what a delta-velocity / delta-angle IMU integrates over
the period: the mean rate Log(q0^-1 q1) / T and the mean specific force
(v1 - v0) / T - g expressed at the mid-period attitude. With a payload the
vehicles and the payload are one coupled system (`sitl.dynamics.cables`). Time is
kept in integer microseconds so that it never drifts.
Randomness comes only from generators spawned from the scenario seed, one per
vehicle and sensor, so a run is the same for the same seed. Sockets and clocks
live in `sitl.runtime.fleet`.
"""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np

from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.inputs import Estimate
from sitl.dynamics import cables
from sitl.dynamics import quadrotor as quad
from sitl.dynamics.battery import CELL_FULL_V, BatteryState, battery_fleet
from sitl.environment import DrydenGusts
from sitl.runtime.setup import (AerialArmsSetup, ArmSetup, DisturbanceSetup, FaultSetup, PayloadSetup, SensorSettings,
                                VehicleSetup, WindSetup)
from sitl.sensors.estimate_error import EstimateErrorProcess
from sitl.sensors.fleet_step import ESTIMATE_ROW, sense_fleet
from sitl.sensors.imu import Imu, ImuSample
from sitl.vehicle_model import GRAVITY_M_S2


#: the acceleration error a GNSS-less estimate integrates, per horizontal axis [m/s^2] (an
#: accelerometer bias and tilt error the EKF no longer observes: 0.6 m after 5 s at one sigma)
GNSS_DR_ACCEL_SIGMA = 0.05
FAKE_POSITION_TAU_S = 1.0  # how fast the velocity error fades once the position is declared invalid


class Simulation:
    def __init__(
        self,
        vehicles: list[VehicleSetup],
        autopilots: list[Autopilot],
        physics_dt_us: int,
        physics_steps_per_tick: int,
        sensors: SensorSettings = SensorSettings(),
        seed: int = 0,
        payload: PayloadSetup | None = None,
        arm: ArmSetup | None = None,
        disturbances: tuple[DisturbanceSetup, ...] = (),
        aerial_arms: AerialArmsSetup | None = None,
        wind: WindSetup | None = None,
        faults: tuple[FaultSetup, ...] = (),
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
        self.arm = arm
        self.disturbances = disturbances
        if arm is not None:
            self._init_arm(arm)
        self.aerial_arms = aerial_arms
        if aerial_arms is not None:
            self._init_aerial_arms(aerial_arms)
        # one generator per vehicle and sensor, independent of the vehicle count before it
        streams = [s.spawn(2) for s in np.random.SeedSequence(seed).spawn(n)]
        self.imus = [Imu(sensors.imu, np.random.default_rng(s[0])) for s in streams]
        self.estimate_errors = [EstimateErrorProcess(sensors.estimate, np.random.default_rng(s[1])) for s in streams]
        rest = (0.0, 0.0, -GRAVITY_M_S2)
        self.specific_force_frd = [rest] * n  # truth over the last period, body FRD [m/s^2]
        self.imu_samples: list[ImuSample] = [ImuSample(0, rest, (0.0, 0.0, 0.0)) for _ in vehicles]
        self.estimates: list[Estimate] = [self._estimate(i, (0.0, 0.0, 0.0)) for i in range(n)]
        self.batteries = [BatteryState(voltage_v=v.model.battery_cells * CELL_FULL_V) for v in vehicles]
        self._battery = np.array([astuple(b) for b in self.batteries])  # `battery_fleet`'s rows
        self._esc_a = np.zeros((n, 4))
        models = [v.model for v in vehicles]
        self._hover_w = np.array([m.hover_rotor_speed_rad_s for m in models])
        self._hover_w3 = np.array([m.hover_rotor_speed_rad_s**3 for m in models])  # as Python computes it
        self._hover_i = np.array([m.hover_current_a for m in models])
        self._cells = np.array([m.battery_cells for m in models], dtype=np.int64)
        self._capacity = np.array([m.battery_capacity_mah for m in models])
        self.payload = payload
        if payload is not None:
            self._init_payload(payload)
        self._ticked = [False] * n  # autopilots already run for the coming period
        self._pending: list[int] = []  # of those, the ones whose cascade row waits for its bank's run
        self._banks = list({id(ap.cascade.bank): ap.cascade.bank for ap in autopilots if ap.cascade is not None}.values())
        self._before: tuple[np.ndarray, np.ndarray] | None = None  # velocities, attitudes before the period (`sense`)
        self._sensed: tuple[list, ...] | None = None  # `sample_sensors`' outputs, for `read_sensors`
        # [[faults]] and [wind] (docs/faults.md, "Vehicle faults")
        self.faults = faults
        self._rotor_scale = np.ones((n, 4))  # each rotor's speed per its command (a motor fault)
        self._drain_a = np.zeros(n)  # extra battery current [A] (a battery fault)
        self.gusts = None if wind is None else DrydenGusts(
            wind.mean_ned_m_s, wind.sigma_horizontal_m_s, wind.sigma_vertical_m_s, wind.length_horizontal_m,
            wind.length_vertical_m, self.tick_us * 1e-6,
            np.random.default_rng(np.random.SeedSequence([seed, 0x77696E64])))  # "wind": apart from the others
        self.wind_ned_m_s = np.zeros(3)
        # a GNSS outage: the autopilot's estimate dead-reckons (north, east, vn, ve error), from an
        # acceleration error drawn when the fix is lost (`_dead_reckon`)
        self._dr = np.zeros((n, 4))
        self._dr_accel = np.zeros((n, 2))
        self._gnss_fix = [True] * n
        self._gnss_rngs = [np.random.default_rng(np.random.SeedSequence([seed, 0x676E7373, i])) for i in range(n)]
        self._drag = np.array([np.diag(v.model.linear_drag_n_s_m) for v in vehicles])
        # the sensors' state and work arrays, one row per vehicle (`sitl.sensors.fleet_step`): the
        # Imu and EstimateErrorProcess objects give the initial state and the generators only
        self._origins = np.array(self.origins, dtype=float)
        self._accel_bias = np.array([imu.accel_bias for imu in self.imus])
        self._gyro_bias = np.array([imu.gyro_bias for imu in self.imus])
        self._est_e = np.array([p.e for p in self.estimate_errors])
        self._z_imu, self._z_est = np.zeros((n, 12)), np.zeros((n, 12))
        self._force, self._imu = np.zeros((n, 3)), np.zeros((n, 6))
        self._est = np.zeros((n, ESTIMATE_ROW))
        # each vehicle's draws into its rows of _z_imu and _z_est, from its own generators
        self._draws = [(imu.rng.standard_normal, z_imu, err.rng.standard_normal, z_est)
                       for imu, z_imu, err, z_est in zip(self.imus, self._z_imu, self.estimate_errors, self._z_est)]
        self._sensor_dt_s: float | None = None

        # compile (or load from cache) the physics kernel now, not in the first period
        quad.step_fleet(self.X.copy(), self.W_cmd, self.P, self.F_ext, self.Tau_ext, 1e-3, 0)
        if payload is not None:
            self._step_physics(0)

    def _init_payload(self, p: PayloadSetup) -> None:
        self.Xp = np.zeros(cables.PAYLOAD_STATE_SIZE)
        self.Xp[cables.PAYLOAD_POS] = p.start_ned_m
        self.Pp = cables.pack_payload_params(p.mass_kg, p.drag_n_s_m, 0.0, GRAVITY_M_S2,
                                             p.baumgarte_alpha, p.baumgarte_beta)
        self.cable_vehicle = np.array([c.vehicle for c in p.cables], dtype=np.int64)
        self.cable_length = np.array([c.length_m for c in p.cables])
        self.cable_offset = np.array([c.attach_offset_frd_m for c in p.cables], dtype=float).reshape(-1, 3)
        d = [np.linalg.norm(self.X[c.vehicle, quad.POS] + quad.rotation_matrix(self.X[c.vehicle, quad.QUAT]) @ np.asarray(c.attach_offset_frd_m)
                            - self.Xp[cables.PAYLOAD_POS]) for c in p.cables]
        self.cable_taut = np.array([di >= c.length_m - 1e-9 for di, c in zip(d, p.cables)], dtype=np.bool_)
        self.payload_on_ground = np.array([self.Xp[2] >= 0.0])
        self.tensions = np.zeros(len(p.cables) + 1)  # per cable [N], then the ground's normal force

    def _init_arm(self, a: ArmSetup) -> None:
        from sitl.dynamics.manipulator import Manipulator  # Pinocchio only for the scenarios that need it

        v = self.vehicles[a.vehicle]
        self.manipulator = Manipulator(v.model, a.arm, a.servo, GRAVITY_M_S2)
        start = (v.start_ned_m[0], v.start_ned_m[1], v.start_ned_m[2] - a.landing_gear_m)
        joints = a.initial_joints_rad or (0.0,) * self.manipulator.n_joints
        self.arm_q, self.arm_v = self.manipulator.neutral(start, joints)
        self.arm_q[3:7] = (0.0, 0.0, math.sin(0.5 * v.yaw_rad), math.cos(0.5 * v.yaw_rad))
        self.arm_w = np.zeros(4)
        self.arm_command = np.array(joints, float)  # what the servos are told (MAVLink)
        self.arm_setpoint = self.arm_command.copy()  # where the servos are going (rate-limited)
        self.arm_ground_z = -a.landing_gear_m
        self.origins[a.vehicle] = (v.start_ned_m[0], v.start_ned_m[1], -a.landing_gear_m)
        self.X[a.vehicle] = self.manipulator.vehicle_state(self.arm_q, self.arm_v, self.arm_w)

    def _init_aerial_arms(self, s: AerialArmsSetup) -> None:
        """Paper 002: every vehicle with its cable-driven arm (and the rod) in one MuJoCo scene."""
        from sitl.dynamics.aerial_arms import AerialArms  # MuJoCo only for the scenarios that need it

        self.world = AerialArms([(v.model, v.start_ned_m, v.yaw_rad) for v in self.vehicles], s,
                                self.dt_us * 1e-6, GRAVITY_M_S2)
        for i, v in enumerate(self.vehicles):
            self.origins[i] = (v.start_ned_m[0], v.start_ned_m[1], -s.landing_gear_m)
            self.X[i] = self.world.vehicle_state(i)

    def command_arm(self, joints_rad) -> None:
        """The joint angles the companion commands (validated at the MAVLink boundary)."""
        self.arm_command = np.array(joints_rad[: self.manipulator.n_joints], float)

    @property
    def arm_joints_rad(self) -> np.ndarray:
        return self.arm_q[7:].copy()

    def fault_active(self, kind: str, vehicle: int) -> bool:
        """Whether a fault of this kind is on for this vehicle now (mocap: vehicle -1 is every body)."""
        return any(f.kind == kind and f.vehicle in (vehicle, -1) and f.active(self.t_us) for f in self.faults)

    def _apply_faults_and_wind(self) -> None:
        """A motor fault slows its rotor to sqrt(thrust_fraction) of its command (thrust ~ w^2);
        the wind pushes each vehicle through its drag on the air's velocity (the dynamics' drag
        -R D R^T v, with the wind: -R D R^T (v - w)) and the payload through its own."""
        if self.faults:
            self._rotor_scale[:] = 1.0
            self._drain_a[:] = 0.0
            for f in (f for f in self.faults if f.active(self.t_us)):
                if f.kind == "motor":
                    self._rotor_scale[f.vehicle, f.motor] = math.sqrt(f.thrust_fraction)
                elif f.kind == "battery":
                    self._drain_a[f.vehicle] += f.drain_a
            self.W_cmd *= self._rotor_scale
            self._dead_reckon(self.tick_us * 1e-6)
        if self.gusts is not None:
            self.wind_ned_m_s = w = self.gusts.step()
            for i in range(len(self.vehicles)):
                R = quad.rotation_matrix(self.X[i, quad.QUAT])
                self.F_ext[i] = R @ self._drag[i] @ R.T @ w
            if self.payload is not None:
                self.Pp[cables.PP_WIND] = w

    def _dead_reckon(self, dt_s: float) -> None:
        """Without a GNSS fix the autopilot's estimator (PX4's EKF2) integrates its IMU alone: its
        horizontal position drifts from an acceleration error it can no longer observe, drawn
        (GNSS_DR_ACCEL_SIGMA per axis) when the fix goes; once it declares the position invalid
        (EKF2_NOAID_TOUT) its fake-position fusion stops the velocity error growing; when the fix
        comes back the estimate resets to it. Each autopilot is told whether it has a fix."""
        for i, ap in enumerate(self.autopilots):
            fix = not self.fault_active("gnss", i)
            if fix:
                self._dr[i] = 0.0
            else:
                if self._gnss_fix[i]:
                    self._dr_accel[i] = GNSS_DR_ACCEL_SIGMA * self._gnss_rngs[i].standard_normal(2)
                if ap.position_valid:
                    self._dr[i, 2:] += self._dr_accel[i] * dt_s
                else:  # declared invalid, PX4 fuses a fake stationary position: the velocity error fades
                    self._dr[i, 2:] *= math.exp(-dt_s / FAKE_POSITION_TAU_S)
                self._dr[i, :2] += self._dr[i, 2:] * dt_s
            self._gnss_fix[i] = fix
            ap.gnss_status(fix)

    def _apply_schedules(self) -> None:
        for d in self.disturbances:
            on = self.t_us >= d.start_us and (d.end_us == 0 or self.t_us < d.end_us)
            self.Tau_ext[d.vehicle] = d.torque_frd_nm if on else (0.0, 0.0, 0.0)
        if self.arm is not None:
            due = [kg for t_us, kg in self.arm.loads if self.t_us >= t_us]
            mass = due[-1] if due else 0.0
            if mass != self.manipulator.grasped_kg:
                self.manipulator.set_grasped_mass(mass)

    def _step_arm(self, n_steps: int, dt: float) -> None:
        i, m = self.arm.vehicle, self.manipulator
        for _ in range(n_steps):
            self.arm_setpoint = m.servo_setpoint(self.arm_setpoint, self.arm_command, dt)
            self.arm_q, self.arm_v, self.arm_w = m.step(self.arm_q, self.arm_v, self.arm_w, self.W_cmd[i],
                                                        self.arm_setpoint, dt, self.Tau_ext[i])
            self.arm_q, self.arm_v = m.rest_on_ground(self.arm_q, self.arm_v, self.arm_w, self.arm_ground_z)
        self.X[i] = m.vehicle_state(self.arm_q, self.arm_v, self.arm_w)

    def _step_physics(self, n_steps: int) -> None:
        dt = self.dt_us * 1e-6
        if self.aerial_arms is not None:
            self.world.step(self.W_cmd, self.Tau_ext, n_steps)
            for i in range(len(self.vehicles)):
                self.X[i] = self.world.vehicle_state(i)
            return
        if self.payload is None:
            quad.step_fleet(self.X, self.W_cmd, self.P, self.F_ext, self.Tau_ext, dt, n_steps)
            if self.arm is not None:  # its row was stepped as a bare quadrotor: replace it
                self._step_arm(n_steps, dt)
            return
        cables.step_coupled(self.X, self.W_cmd, self.P, self.Xp, self.Pp, self.cable_vehicle, self.cable_length,
                            self.cable_offset, self.cable_taut, self.payload_on_ground, self.F_ext, dt, n_steps,
                            self.tensions)

    def truth(self, i: int) -> Estimate:
        """Vehicle i's true state in its own local frame (origin at its start point)."""
        x = self.X[i].tolist()
        ox, oy, oz = self.origins[i]
        return Estimate(self.t_us, (x[0] - ox, x[1] - oy, x[2] - oz), (x[3], x[4], x[5]),
                        (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12]))

    def _estimate(self, i: int, gyro_unbiased) -> Estimate:
        t = self.truth(i)
        return self.estimate_errors[i].apply(self.t_us, t.position_ned_m, t.velocity_ned_m_s, t.q, gyro_unbiased)

    def sync_clocks(self) -> None:
        """Give every autopilot the current time, before inputs for this period are applied."""
        for ap in self.autopilots:
            ap.t_us = self.t_us

    def ticked(self, i: int) -> bool:
        """Whether vehicle i's autopilot has already run for the coming period."""
        return self._ticked[i]

    def tick(self, i: int, cascade_now: bool = False) -> None:
        """Run vehicle i's autopilot's commander for the coming period, once its inputs are in (in
        lockstep, as soon as its companion has answered: the others' answers need not be waited
        for); its control cascade runs with the fleet's, in `step_physics`, or with cascade_now
        at once (lockstep: while the other vehicles' companions are still working, so that only
        the last vehicle's is left for the period's physics to wait for)."""
        if not self._ticked[i]:
            ap = self.autopilots[i]
            ap.t_us = self.t_us
            w = ap.begin_tick(self.estimates[i])
            if w is None and cascade_now:
                ap.cascade.bank.run()  # this row alone: the rows already run are IDLE
                w = ap.finish_tick()
            if w is None:
                self._pending.append(i)
            else:
                self.W_cmd[i] = w
            self._ticked[i] = True

    def _run_cascades(self) -> None:
        """Every vehicle's control cascade in one compiled call (`sitl.autopilot.cascade`), then
        each autopilot's rotor speed commands."""
        if self._pending:
            for bank in self._banks:
                bank.run()
            for i in self._pending:
                self.W_cmd[i] = self.autopilots[i].finish_tick()
            self._pending = []

    def step(self) -> None:
        """Advance one control period (every autopilot not yet ticked for it is ticked first)."""
        self.step_physics()
        self.sense()

    def step_physics(self) -> None:
        """The first half of `step`: the autopilots not yet ticked, then the physics over the
        period; the clock moves on. Until `sense`, the vehicles' IMU samples and estimates are the
        previous period's (the physics process sends the mocap poses in between: they depend on
        the bodies' truth only, and the companion can start on them while the sensors run)."""
        for i in range(len(self.autopilots)):
            self.tick(i)
        self._run_cascades()
        self._ticked = [False] * len(self.autopilots)
        self._apply_schedules()
        self._apply_faults_and_wind()
        self._before = (self.X[:, quad.VEL].copy(), self.X[:, quad.QUAT].copy())
        self._step_physics(self.steps)
        self.t_us += self.tick_us

    def sense(self) -> None:
        """The second half of `step`: the IMU samples, estimates and batteries over the period
        just stepped (`sample_sensors`, then `read_sensors` for each vehicle)."""
        self.sample_sensors()
        for i in range(len(self.vehicles)):
            self.read_sensors(i)

    def sample_sensors(self) -> None:
        """Every vehicle's IMU sample and autopilot estimate over the period just stepped, in one
        compiled call (`sitl.sensors.fleet_step`); `read_sensors(i)` hands vehicle i its own (the
        physics process reads each just before that vehicle's telemetry, so that the first
        vehicle's leaves without waiting for the others')."""
        v_before, q_before = self._before
        dt_s = self.tick_us * 1e-6
        if self._sensor_dt_s != dt_s:
            self._sensor_dt_s = dt_s
            noise = self.imus[0].noise
            root = math.sqrt(dt_s)
            self._imu_coeffs = np.array([noise.accel_noise_density / root, noise.gyro_noise_density / root,
                                         noise.accel_bias_random_walk * root, noise.gyro_bias_random_walk * root])
            self._phi, self._gain = self.estimate_errors[0].coefficients(dt_s)
        for draw_imu, z_imu, draw_est, z_est in self._draws:
            draw_imu(out=z_imu)
            draw_est(out=z_est)
        sense_fleet(self.X, v_before, q_before, self._origins, dt_s, GRAVITY_M_S2, self._accel_bias, self._gyro_bias,
                    self._z_imu, self._imu_coeffs, self._est_e, self._z_est, self._phi, self._gain, self._force,
                    self._imu, self._est)
        battery_fleet(self.X[:, quad.ROTORS], self._hover_w, self._hover_w3, self._hover_i, self._cells, self._capacity,
                      dt_s, self._drain_a, self._battery, self._esc_a)
        self._sensed = (self._force.tolist(), self._imu.tolist(), self._est.tolist(), self._battery.tolist(),
                        self._esc_a.tolist())

    def read_sensors(self, i: int) -> None:
        """Vehicle i's IMU sample, estimate and battery from `sample_sensors`."""
        forces, imus, ests, batteries, escs = self._sensed
        self.specific_force_frd[i] = tuple(forces[i])
        r = imus[i]
        self.imu_samples[i] = ImuSample(self.t_us, (r[0], r[1], r[2]), (r[3], r[4], r[5]))
        e = ests[i]
        if not self._gnss_fix[i]:
            d = self._dr[i]
            e[0], e[1], e[3], e[4] = e[0] + d[0], e[1] + d[1], e[3] + d[2], e[4] + d[3]
        self.estimates[i] = Estimate(self.t_us, (e[0], e[1], e[2]), (e[3], e[4], e[5]), (e[6], e[7], e[8], e[9]),
                                     (e[10], e[11], e[12]))
        b = batteries[i]
        self.batteries[i] = BatteryState(b[0], b[1], b[2], b[3])
        self.autopilots[i].power_status(b[3], tuple(escs[i]))
