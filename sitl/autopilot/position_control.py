"""PX4's multicopter position controller (PX4 `PositionControl.cpp`), NED.

Cascade: position P -> velocity setpoint (plus feed-forward, limited) ->
velocity PID -> acceleration setpoint (plus feed-forward) -> thrust vector with
the hover thrust as the gravity feed-forward and the tilt limited ->
attitude setpoint from the thrust direction and the yaw setpoint
(`ControlMath::bodyzToAttitude`).

Thrust is normalised (0..1) as in PX4: hover thrust MPC_THR_HOVER balances g.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.rotation import Quat, Vec3, cross, q_from_rotation_matrix

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class PositionGains:
    pos_p: Vec3  # MPC_XY_P, MPC_XY_P, MPC_Z_P
    vel_p: Vec3  # MPC_XY_VEL_P_ACC, .., MPC_Z_VEL_P_ACC
    vel_i: Vec3
    vel_d: Vec3
    vel_max_xy: float
    vel_max_up: float
    vel_max_down: float
    hover_thrust: float
    thrust_min: float
    thrust_max: float
    tilt_max_rad: float
    decouple_tilt: bool = False


@dataclass(frozen=True)
class PositionSetpoint:
    """What the position controller tracks; None means "not controlled"."""

    position_ned: tuple[float | None, float | None, float | None] | None  # None entries: not held
    velocity_ned: Vec3 | None  # feed-forward (the setpoint on axes without a position)
    acceleration_ned: Vec3 | None  # feed-forward
    yaw: float
    yawspeed: float = 0.0


@dataclass(frozen=True)
class AttitudeSetpoint:
    q: Quat
    thrust: float  # normalised collective thrust, 0..1
    yawspeed_ff: float = 0.0


class PositionController:
    """Holds the velocity integrator and the previous velocity for the D term."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.vel_int = [0.0, 0.0, 0.0]
        self._vel_prev: Vec3 | None = None

    def update(
        self, pos: Vec3, vel: Vec3, sp: PositionSetpoint, g: PositionGains, dt: float
    ) -> tuple[AttitudeSetpoint, Vec3]:
        """Attitude/thrust setpoint and the velocity setpoint used (for telemetry)."""
        # position -> velocity
        vff = sp.velocity_ned or (0.0, 0.0, 0.0)
        vel_sp = list(vff)
        if sp.position_ned is not None:
            for i, p_sp in enumerate(sp.position_ned):
                if p_sp is not None:
                    vel_sp[i] += g.pos_p[i] * (p_sp - pos[i])
        vxy = math.hypot(vel_sp[0], vel_sp[1])
        if vxy > g.vel_max_xy > 0.0:
            vel_sp[0] *= g.vel_max_xy / vxy
            vel_sp[1] *= g.vel_max_xy / vxy
        vel_sp[2] = max(-g.vel_max_up, min(g.vel_max_down, vel_sp[2]))

        # velocity -> acceleration
        accel_meas = (0.0, 0.0, 0.0)
        if self._vel_prev is not None:
            accel_meas = tuple((vel[i] - self._vel_prev[i]) / dt for i in range(3))
        self._vel_prev = vel
        aff = sp.acceleration_ned or (0.0, 0.0, 0.0)
        err = [vel_sp[i] - vel[i] for i in range(3)]
        acc_sp = [aff[i] + g.vel_p[i] * err[i] + self.vel_int[i] - g.vel_d[i] * accel_meas[i] for i in range(3)]

        # acceleration -> thrust vector (NED, normalised); body z opposes thrust. With
        # g.decouple_tilt the tilt assumes gravity's specific force vertically (PX4's
        # MPC_ACC_DECOUPLE = 1): a vertical acceleration setpoint changes the thrust only
        f_z = GRAVITY_M_S2 if g.decouple_tilt else GRAVITY_M_S2 - acc_sp[2]
        body_z = _normalize((-acc_sp[0], -acc_sp[1], f_z))
        body_z = _limit_tilt(body_z, g.tilt_max_rad)
        thrust_z = (acc_sp[2] - GRAVITY_M_S2) * (g.hover_thrust / GRAVITY_M_S2)  # NED z: negative = up
        collective = -thrust_z / max(body_z[2], 1e-3)
        saturated_high = collective > g.thrust_max
        saturated_low = collective < g.thrust_min
        collective = max(g.thrust_min, min(g.thrust_max, collective))

        # integrate, except z into a saturated thrust (anti-windup; NED: err_z < 0 asks for more thrust)
        self.vel_int[0] += g.vel_i[0] * err[0] * dt
        self.vel_int[1] += g.vel_i[1] * err[1] * dt
        if not ((saturated_high and err[2] < 0.0) or (saturated_low and err[2] > 0.0)):
            self.vel_int[2] += g.vel_i[2] * err[2] * dt
        lim_xy = 0.5 * GRAVITY_M_S2
        self.vel_int[0] = max(-lim_xy, min(lim_xy, self.vel_int[0]))
        self.vel_int[1] = max(-lim_xy, min(lim_xy, self.vel_int[1]))
        self.vel_int[2] = max(-GRAVITY_M_S2, min(GRAVITY_M_S2, self.vel_int[2]))

        q_sp = attitude_from_body_z(body_z, sp.yaw)
        return AttitudeSetpoint(q_sp, collective, sp.yawspeed), (vel_sp[0], vel_sp[1], vel_sp[2])


def attitude_from_body_z(body_z: Vec3, yaw: float) -> Quat:
    """Attitude whose body z axis is body_z (NED) and whose heading is yaw."""
    y_c = (-math.sin(yaw), math.cos(yaw), 0.0)
    body_x = cross(y_c, body_z)
    if body_z[2] < 0.0:
        body_x = (-body_x[0], -body_x[1], -body_x[2])
    if abs(body_z[2]) < 1e-6:
        body_x = (0.0, 0.0, 1.0)
    body_x = _normalize(body_x)
    body_y = cross(body_z, body_x)
    return q_from_rotation_matrix(body_x, body_y, body_z)


def _normalize(v: Vec3) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def _limit_tilt(body_z: Vec3, tilt_max: float) -> Vec3:
    """Rotate body_z towards the vertical until its tilt is at most tilt_max."""
    cos_tilt = body_z[2]
    if cos_tilt >= math.cos(tilt_max):
        return body_z
    horiz = math.hypot(body_z[0], body_z[1])
    if horiz < 1e-9:
        return (0.0, 0.0, 1.0)
    s = math.sin(tilt_max) / horiz
    return (body_z[0] * s, body_z[1] * s, math.cos(tilt_max))
