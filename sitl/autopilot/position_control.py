"""PX4's multicopter position controller (PX4 `PositionControl.cpp`), NED.

Cascade: position P -> velocity setpoint (plus feed-forward, limited) ->
velocity PID -> acceleration setpoint (plus feed-forward) -> thrust vector with
the hover thrust as the gravity feed-forward and the tilt limited ->
attitude setpoint from the thrust direction and the yaw setpoint
(`ControlMath::bodyzToAttitude`).

Thrust is normalised (0..1) as in PX4: hover thrust MPC_THR_HOVER balances g. `position_step`
is written for numba (its state in arrays): the fleet's compiled cascade runs it
(`sitl.autopilot.cascade`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba.extending import register_jitable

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

    def __post_init__(self) -> None:
        # in the order of the PG_* offsets: what the compiled cascade reads (`position_step`'s g)
        object.__setattr__(self, "packed", (
            *self.pos_p, *self.vel_p, *self.vel_i, *self.vel_d, self.vel_max_xy, self.vel_max_up, self.vel_max_down,
            self.hover_thrust, self.thrust_min, self.thrust_max, self.tilt_max_rad, 1.0 if self.decouple_tilt else 0.0))


@dataclass(frozen=True)
class PositionSetpoint:
    """What the position controller tracks; None means "not controlled"."""

    position_ned: tuple[float | None, float | None, float | None] | None  # None entries: not held
    velocity_ned: Vec3 | None  # feed-forward (the setpoint on axes without a position)
    acceleration_ned: Vec3 | None  # feed-forward
    yaw: float
    yawspeed: float = 0.0


#: `PositionGains.packed`: the gains as the compiled cascade reads them (`position_step`'s g)
PG_POS_P, PG_VEL_P, PG_VEL_I, PG_VEL_D = 0, 3, 6, 9
PG_VEL_MAX_XY, PG_VEL_MAX_UP, PG_VEL_MAX_DOWN, PG_HOVER, PG_THRUST_MIN, PG_THRUST_MAX, PG_TILT_MAX, PG_DECOUPLE = (
    12, 13, 14, 15, 16, 17, 18, 19)
N_PG = 20


@register_jitable
def position_step(pos, vel, p_sp, v_ff, a_ff, yaw, g, vel_int, vel_prev, dt):
    """One period of PX4's position and velocity loops: (attitude setpoint, normalised
    collective thrust). p_sp: NaN on an axis whose position is not held; v_ff, a_ff:
    feed-forwards (zeros for none); g: `PositionGains.packed`; vel_int and vel_prev (NaN after
    a reset: no D term yet) are the loop's state, updated in place."""
    # position -> velocity
    vel_sp = [v_ff[0], v_ff[1], v_ff[2]]
    for i in range(3):
        if not math.isnan(p_sp[i]):
            vel_sp[i] += g[PG_POS_P + i] * (p_sp[i] - pos[i])
    vel_max_xy = g[PG_VEL_MAX_XY]
    vxy = math.hypot(vel_sp[0], vel_sp[1])
    if vxy > vel_max_xy > 0.0:
        vel_sp[0] *= vel_max_xy / vxy
        vel_sp[1] *= vel_max_xy / vxy
    vel_sp[2] = max(-g[PG_VEL_MAX_UP], min(g[PG_VEL_MAX_DOWN], vel_sp[2]))

    # velocity -> acceleration (the D term on the measured acceleration, none the period after a reset)
    accel_meas = [0.0, 0.0, 0.0]
    if not math.isnan(vel_prev[0]):
        for i in range(3):
            accel_meas[i] = (vel[i] - vel_prev[i]) / dt
    for i in range(3):
        vel_prev[i] = vel[i]
    err = [vel_sp[i] - vel[i] for i in range(3)]
    acc_sp = [a_ff[i] + g[PG_VEL_P + i] * err[i] + vel_int[i] - g[PG_VEL_D + i] * accel_meas[i] for i in range(3)]

    # acceleration -> thrust vector (NED, normalised); body z opposes thrust. With
    # g[PG_DECOUPLE] the tilt assumes gravity's specific force vertically (PX4's
    # MPC_ACC_DECOUPLE = 1): a vertical acceleration setpoint changes the thrust only
    f_z = GRAVITY_M_S2 if g[PG_DECOUPLE] != 0.0 else GRAVITY_M_S2 - acc_sp[2]
    body_z = _normalize((-acc_sp[0], -acc_sp[1], f_z))
    body_z = _limit_tilt(body_z, g[PG_TILT_MAX])
    thrust_z = (acc_sp[2] - GRAVITY_M_S2) * (g[PG_HOVER] / GRAVITY_M_S2)  # NED z: negative = up
    collective = -thrust_z / max(body_z[2], 1e-3)
    thrust_min, thrust_max = g[PG_THRUST_MIN], g[PG_THRUST_MAX]
    saturated_high = collective > thrust_max
    saturated_low = collective < thrust_min
    collective = max(thrust_min, min(thrust_max, collective))

    # integrate, except z into a saturated thrust (anti-windup; NED: err_z < 0 asks for more thrust)
    vel_int[0] += g[PG_VEL_I] * err[0] * dt
    vel_int[1] += g[PG_VEL_I + 1] * err[1] * dt
    if not ((saturated_high and err[2] < 0.0) or (saturated_low and err[2] > 0.0)):
        vel_int[2] += g[PG_VEL_I + 2] * err[2] * dt
    lim_xy = 0.5 * GRAVITY_M_S2
    vel_int[0] = max(-lim_xy, min(lim_xy, vel_int[0]))
    vel_int[1] = max(-lim_xy, min(lim_xy, vel_int[1]))
    vel_int[2] = max(-GRAVITY_M_S2, min(GRAVITY_M_S2, vel_int[2]))

    return attitude_from_body_z(body_z, yaw), collective


@register_jitable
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


@register_jitable
def _normalize(v: Vec3) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


@register_jitable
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
