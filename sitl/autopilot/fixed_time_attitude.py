"""Paper 000's fixed-time attitude loop (eq. 33-35), selectable in place of PX4's cascade.

A custom-firmware option, chosen by MC_ATT_CTRL = 1 (0: PX4's attitude P and rate PID).
Per Euler angle x of (roll phi, pitch theta, yaw psi) (ZYX, body FRD in NED; the paper's
are z-up, the law per axis has the same form), with e = x - x_d and e' = x' - x_d':

    x''_cmd = x_d'' - k_p (sig^a1(e) + sig^a2(e')) - k_d (sig^b1(e) + sig^b2(e'))

which is eq. 33-35 divided by I/l: the printed laws multiply by the inertia and eq. 19
divides by it, so the gains are inertia-normalised (ERRATA). a2 = 2 a1 / (a1 + 1),
b2 = 2 b1 / (b1 + 1) as in eq. 31; sig^a(x) = |x|^a sign(x).

x_d, x_d' and x_d'': how the paper forms them is not said (ERRATA: plain differences of the
outer loop's command destabilise it). A second-order command filter on the setpoint's
angles, x_d'' = w_n^2 (x_sp - x_d) - 2 zeta w_n x_d' (FXT_ATT_WN, FXT_ATT_ZETA), started at
the current attitude at rest, provides all three. Its acceleration is limited to a share
(FXT_ATT_ACC) of what the airframe can give about each axis at hover, its rates to
MC_*RATE_MAX and to what still lets it stop at the setpoint: with the printed, soft gains
the law leans on the feed-forward x_d'', and a step in the setpoint would otherwise ask for
a yaw acceleration ten times what the rotors' drag torque can give (the vehicle then falls
behind the filter and is thrown the wrong way).

The Euler-angle accelerations become the body angular acceleration through the
kinematics w = W(phi, theta) x' (so w' = W x'' + W' x'), which the caller turns into torque
(I w' + w x I w) as it does the rate loop's output.

One period of the law is a compiled kernel (`fixed_time_step`, 1.1 us against 10.8 us
interpreted: the tethered fleets fly it on every vehicle every period); its helpers are
`register_jitable`, so Python callers run the same arithmetic. Interpreted
(`fixed_time_step.py_func`) the kernel is the reference tests/property/test_fixed_time_attitude.py
holds the compiled one to, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from numba.extending import register_jitable

from sitl.rotation import Quat, Vec3, q_to_euler

FILTER_SUBSTEPS = 4

#: `FixedTimeAttitudeGains.packed`, what `fixed_time_step` reads
K_KP, K_KD, K_A1, K_A2, K_B1, K_B2, K_WN, K_ZETA, K_ACC_MAX, K_RATE_MAX = 0, 1, 2, 3, 4, 5, 6, 7, 8, 11
N_K = 14
#: the command filter's state: the filtered angles x_d, their rates x_d', 1.0 once started
S_X_D, S_V_D, S_STARTED = 0, 3, 6
N_S = 7


@dataclass(frozen=True)
class FixedTimeAttitudeGains:
    kp: float  # FXT_ATT_KP [rad^(1 - a) / s^2 ...: per unit of sig]
    kd: float  # FXT_ATT_KD
    alpha1: float  # FXT_ATT_A1, 0 < a1 < 1
    beta1: float  # FXT_ATT_B1, b1 > 1
    filter_wn_rad_s: float  # FXT_ATT_WN
    filter_zeta: float  # FXT_ATT_ZETA
    filter_acc_max: Vec3  # [rad/s^2] per Euler axis
    filter_rate_max: Vec3  # [rad/s] per Euler axis

    @property
    def alpha2(self) -> float:
        return 2.0 * self.alpha1 / (self.alpha1 + 1.0)

    @property
    def beta2(self) -> float:
        return 2.0 * self.beta1 / (self.beta1 + 1.0)

    @cached_property
    def packed(self) -> np.ndarray:
        """The gains as `fixed_time_step` reads them (K_*)."""
        return np.array([self.kp, self.kd, self.alpha1, self.alpha2, self.beta1, self.beta2, self.filter_wn_rad_s,
                         self.filter_zeta, *self.filter_acc_max, *self.filter_rate_max], dtype=np.float64)


@register_jitable
def _sig(x: float, a: float) -> float:
    return math.copysign(abs(x) ** a, x)


@register_jitable
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@register_jitable
def euler_rates(euler: Vec3, w: Vec3) -> Vec3:
    """x' = W^-1 w: ZYX Euler-angle rates from body rates (FRD)."""
    phi, theta, _ = euler
    p, q, r = w
    sp, cp, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    return (p + (q * sp + r * cp) * math.tan(theta), q * cp - r * sp, (q * sp + r * cp) / ct)


@register_jitable
def body_acceleration(euler: Vec3, rates: Vec3, acc: Vec3) -> Vec3:
    """w' = W x'' + W' x' for Euler angles, their rates and accelerations (ZYX)."""
    phi, theta, _ = euler
    dphi, dtheta, dpsi = rates
    ddphi, ddtheta, ddpsi = acc
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return (
        ddphi - ddpsi * st - dpsi * dtheta * ct,
        ddtheta * cp - dtheta * dphi * sp + ddpsi * sp * ct + dpsi * dphi * cp * ct - dpsi * dtheta * sp * st,
        -ddtheta * sp - dtheta * dphi * cp + ddpsi * cp * ct - dpsi * dphi * sp * ct - dpsi * dtheta * cp * st,
    )


@njit(cache=True)
def fixed_time_step(s, q, rates_frd, q_sp, k, dt):
    """One period of eq. 33-35 with the command filter: the body angular acceleration for
    attitude q, body rates rates_frd and setpoint q_sp; s (S_*) is the filter's state, updated
    in place (started at the current attitude at rest when s[S_STARTED] is 0); k: the gains (K_*)."""
    euler = q_to_euler(q)
    tr, tp, ty = q_to_euler(q_sp)
    if s[S_STARTED] == 0.0:
        for i in range(3):
            s[S_X_D + i], s[S_V_D + i] = euler[i], 0.0
        s[S_STARTED] = 1.0
    target = (tr, tp, s[S_X_D + 2] + _wrap(ty - s[S_X_D + 2]))  # yaw: the nearest turn
    wn, zeta = k[K_WN], k[K_ZETA]
    h = dt / FILTER_SUBSTEPS
    a_d = [0.0, 0.0, 0.0]
    for _ in range(FILTER_SUBSTEPS):  # semi-implicit Euler
        for i in range(3):
            x_d, v_d = s[S_X_D + i], s[S_V_D + i]
            a_max = k[K_ACC_MAX + i]
            # no faster than it can stop at the target with a_max (else it overshoots)
            v_max = min(k[K_RATE_MAX + i], math.sqrt(2.0 * a_max * abs(target[i] - x_d)) + a_max * h)
            a_d[i] = max(-a_max, min(a_max, wn * wn * (target[i] - x_d) - 2.0 * zeta * wn * v_d))
            v = v_d + h * a_d[i]
            if abs(v) > v_max:  # at the rate limit the acceleration is what reaching it took
                v = math.copysign(v_max, v)
                a_d[i] = (v - v_d) / h
            s[S_V_D + i] = v
            s[S_X_D + i] = x_d + h * v
    s[S_X_D + 2] = euler[2] + _wrap(s[S_X_D + 2] - euler[2])  # keep the filter's yaw near the vehicle's
    x_rates = euler_rates(euler, rates_frd)
    acc = [0.0, 0.0, 0.0]
    for i in range(3):
        e = _wrap(euler[i] - s[S_X_D + i]) if i == 2 else euler[i] - s[S_X_D + i]
        e_v = x_rates[i] - s[S_V_D + i]
        acc[i] = (a_d[i] - k[K_KP] * (_sig(e, k[K_A1]) + _sig(e_v, k[K_A2]))
                  - k[K_KD] * (_sig(e, k[K_B1]) + _sig(e_v, k[K_B2])))
    return body_acceleration(euler, x_rates, (acc[0], acc[1], acc[2]))


class FixedTimeAttitude:
    """Eq. 33-35 with the command filter; `update` returns the body angular acceleration."""

    def __init__(self) -> None:
        self.state = np.zeros(N_S)
        self.reset()

    def reset(self) -> None:
        self.state[S_STARTED] = 0.0  # the filter starts again at the attitude of the next update

    def update(self, q: Quat, rates_frd: Vec3, q_sp: Quat, g: FixedTimeAttitudeGains, dt: float) -> Vec3:
        return fixed_time_step(self.state, tuple(q), tuple(rates_frd), tuple(q_sp), g.packed, dt)
