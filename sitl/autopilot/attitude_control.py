"""PX4's multicopter attitude and rate loops, as pure functions and a small PID state.

Attitude: the quaternion P controller of PX4 `AttitudeControl.cpp` (Brescianini,
Hehn, D'Andrea, "Nonlinear quadrocopter attitude control", ETH 2013): the thrust
direction (reduced attitude) is corrected first, yaw is blended in with weight
MC_YAW_WEIGHT, and the rate setpoint is P times the attitude error vector.

Rates: PID on the body-rate error with a low-passed D term on the measured rate
and a clamped integrator (PX4 `RateControl.cpp`), `rate_step`, its state in arrays (the
compiled fleet cascade, `sitl.autopilot.cascade`, runs it). The output is an angular
acceleration [rad/s^2]; `torque_from_acceleration` turns it into torque with the
airframe model's inertia and the gyroscopic term omega x I omega.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit
from numba.extending import register_jitable

from sitl.rotation import Quat, Vec3, dcm_z, q_canonical, q_conj, q_from_two_vectors, q_mul, q_rotate_inv


@dataclass(frozen=True)
class AttitudeGains:
    p: Vec3  # MC_ROLL_P, MC_PITCH_P, MC_YAW_P [1/s]
    yaw_weight: float  # MC_YAW_WEIGHT
    rate_max: Vec3  # [rad/s]


@dataclass(frozen=True)
class RateGains:
    p: Vec3  # [1/s]
    i: Vec3  # [1/s^2]
    d: Vec3  # [-]
    int_lim: float  # [rad/s^2]
    dterm_cutoff_hz: float
    inertia: Vec3  # VEH_IXX, VEH_IYY, VEH_IZZ [kg m^2]


@njit(cache=True)
def _rate_setpoint(q, q_sp, yawspeed_ff, p, rate_max, yaw_weight):
    """PX4's AttitudeControl (run by `sitl.autopilot.cascade`): the tilt first (the shortest
    rotation of the thrust axis), the yaw left over weighted by yaw_weight, then P on the
    attitude error, clipped per axis."""
    e_z = dcm_z(q)
    e_z_d = dcm_z(q_sp)
    q_red = q_from_two_vectors(e_z, e_z_d)
    if abs(q_red[1]) > 1.0 - 1e-5 or abs(q_red[2]) > 1.0 - 1e-5:
        # thrust direction reversed: a pure tilt would be ambiguous; use the full attitude
        q_red = q_sp
    else:
        q_red = q_mul(q_red, q)
    # the yaw part left over after the tilt, scaled by the yaw weight
    q_mix = q_canonical(q_mul(q_conj(q_red), q_sp))
    w = max(-1.0, min(1.0, q_mix[0]))
    z = max(-1.0, min(1.0, q_mix[3]))
    a = yaw_weight * math.acos(w)
    b = yaw_weight * math.asin(z)
    q_sp_mixed = q_mul(q_red, (math.cos(a), 0.0, 0.0, math.sin(b)))
    q_err = q_canonical(q_mul(q_conj(q), q_sp_mixed))
    r0, r1, r2 = 2.0 * q_err[1] * p[0], 2.0 * q_err[2] * p[1], 2.0 * q_err[3] * p[2]
    if yawspeed_ff != 0.0:
        # yaw rate feed-forward about the world z axis, in body coordinates
        ff = q_rotate_inv(q, (0.0, 0.0, yawspeed_ff))
        r0, r1, r2 = r0 + ff[0], r1 + ff[1], r2 + ff[2]
    return (
        max(-rate_max[0], min(rate_max[0], r0)),
        max(-rate_max[1], min(rate_max[1], r1)),
        max(-rate_max[2], min(rate_max[2], r2)),
    )


@register_jitable
def rate_step(rate, rate_sp, p, i, d, int_lim, dterm_cutoff_hz, dt, integrate, limited, integral, rate_lp,
              rate_lp_prev):
    """One period of PX4's rate PID: the angular acceleration setpoint [rad/s^2]. The D term
    acts on the measured rate low-passed at dterm_cutoff_hz (first order; rate_lp NaN after a
    reset: it starts at the rate); limited: the axes the allocation could not deliver last
    period, whose integrators do not grow further in the saturated direction (anti-windup).
    integral, rate_lp and rate_lp_prev are the loop's state, updated in place."""
    if math.isnan(rate_lp[0]):
        for k in range(3):
            rate_lp[k] = rate[k]
            rate_lp_prev[k] = rate[k]
    alpha = 1.0 if dterm_cutoff_hz <= 0.0 else 1.0 - math.exp(-2.0 * math.pi * dterm_cutoff_hz * dt)
    out = [0.0, 0.0, 0.0]
    for k in range(3):
        rate_lp_prev[k] = rate_lp[k]
        rate_lp[k] += alpha * (rate[k] - rate_lp[k])
        rate_dot = (rate_lp[k] - rate_lp_prev[k]) / dt
        err = rate_sp[k] - rate[k]
        u = p[k] * err + integral[k] - d[k] * rate_dot
        out[k] = u
        if integrate and not (limited[k] and err * u > 0.0):
            integral[k] = max(-int_lim, min(int_lim, integral[k] + i[k] * err * dt))
    return (out[0], out[1], out[2])


@register_jitable
def torque_from_acceleration(alpha: Vec3, rate: Vec3, inertia: Vec3) -> Vec3:
    """tau = I alpha + omega x (I omega), body FRD [N m]."""
    Ixx, Iyy, Izz = inertia
    wx, wy, wz = rate
    return (
        Ixx * alpha[0] + (Izz - Iyy) * wy * wz,
        Iyy * alpha[1] + (Ixx - Izz) * wz * wx,
        Izz * alpha[2] + (Iyy - Ixx) * wx * wy,
    )
