"""Paper 003's backstepping attitude loop with centre-of-gravity compensation (eq. 19-28),
selectable by MC_ATT_CTRL = 3: a custom firmware for a multirotor carrying an arm.

Per Euler angle x of (roll phi, pitch theta, yaw psi), body FRD in NED (the law has the same
form per axis as the paper's z-up one), with the paper's small-angle kinematics x' = omega:

    z_1 = x - x_d,   alpha_1 = x_d' - beta_1 z_1,   z_2 = omega - alpha_1
    I omega'_cmd = I (x_d'' - beta_1 (omega - x_d') - z_1 - beta_2 z_2)        (eq. 21-26)

so that V = (z_1^2 + z_2^2) / 2 has V' = -beta_1 z_1^2 - beta_2 z_2^2, beta_1..6 = BST_B1..B6
(§5.2: 0.5; ERRATA: very soft against the arm's gravity torque, offer stiffer). The caller
adds omega x I omega (the paper's gyroscopic terms) when it turns the acceleration into
torque. x_d' and x_d'' are not defined in the paper (ERRATA: differences at 10 ms
destabilise it): a second-order command filter (BST_FILT_WN = 10 rad/s, zeta = 1) on the
setpoint's angles gives them.

Compensation (ERRATA: the printed c_i drop terms and omit the static gravity moment, the
dominant effect): the rotors' thrust T acts at the platform's origin, r_G away from the
centre of gravity, so about the centre of gravity it turns the vehicle by -r_G x (0, 0, -T);
the compensation adds m c = r_G x (0, 0, -T) (body FRD), passed through Q(s) of eq. 18
(tau_1 = 30, tau_2 = 5; BST_COMP = 1) or unfiltered (BST_COMP = 2), or not (0). r_G comes from
the companion, which estimates it from the arm's joint angles: DEBUG_VECT "COG" (body
FRD, metres), the latest one younger than COG_TIMEOUT_US (else no compensation).

Q(s) is discretised by Tustin at the loop's period (ERRATA: the printed eq. 31 has DC gain
0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.rotation import Quat, Vec3, q_to_euler

COG_TIMEOUT_US = 1_000_000
Q_TAU_1, Q_TAU_2 = 30.0, 5.0


@dataclass(frozen=True)
class BacksteppingGains:
    beta: tuple[float, float, float, float, float, float]  # BST_B1..B6: (beta_1, beta_2) roll, pitch, yaw
    filter_wn_rad_s: float  # BST_FILT_WN
    compensation: int  # BST_COMP: 0 off, 1 through Q(s), 2 unfiltered
    inertia: Vec3


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class _Biquad:
    """Q(z) by Tustin for three channels, started at rest at its first input."""

    def __init__(self, dt: float):
        k = 2.0 / dt
        a0 = k * k + Q_TAU_1 * k + Q_TAU_2
        self.b = ((Q_TAU_1 * k + Q_TAU_2) / a0, 2.0 * Q_TAU_2 / a0, (Q_TAU_2 - Q_TAU_1 * k) / a0)
        self.a = ((2.0 * Q_TAU_2 - 2.0 * k * k) / a0, (k * k - Q_TAU_1 * k + Q_TAU_2) / a0)
        self.s: list[list[float]] | None = None

    def step(self, x: Vec3) -> Vec3:
        (b0, b1, b2), (a1, a2) = self.b, self.a
        if self.s is None:
            self.s = [[(b1 - a1) * xi + (b2 - a2) * xi, (b2 - a2) * xi] for xi in x]
        y = []
        for i, xi in enumerate(x):
            s = self.s[i]
            yi = b0 * xi + s[0]
            s[0] = b1 * xi - a1 * yi + s[1]
            s[1] = b2 * xi - a2 * yi
            y.append(yi)
        return (y[0], y[1], y[2])


class BacksteppingAttitude:
    def __init__(self, dt: float):
        self.dt = dt
        self.cog_frd_m: Vec3 = (0.0, 0.0, 0.0)
        self.cog_t_us = -COG_TIMEOUT_US
        self.reset()

    def reset(self) -> None:
        self._x_d: list[float] | None = None
        self._v_d = [0.0, 0.0, 0.0]
        self._q = _Biquad(self.dt)
        self.compensation_raw_nm: Vec3 = (0.0, 0.0, 0.0)
        self.compensation_nm: Vec3 = (0.0, 0.0, 0.0)

    def set_cog(self, r_G_frd_m: Vec3, t_us: int) -> None:
        self.cog_frd_m, self.cog_t_us = r_G_frd_m, t_us

    def update(self, q: Quat, rates_frd: Vec3, q_sp: Quat, thrust_n: float, t_us: int,
               g: BacksteppingGains) -> tuple[Vec3, Vec3]:
        """(body angular acceleration [rad/s^2], compensation torque [N m]) for this period."""
        euler, target = q_to_euler(q), list(q_to_euler(q_sp))
        if self._x_d is None:
            self._x_d, self._v_d = list(euler), [0.0, 0.0, 0.0]
        target[2] = self._x_d[2] + _wrap(target[2] - self._x_d[2])
        wn, a_d = g.filter_wn_rad_s, [0.0, 0.0, 0.0]
        for i in range(3):  # critically damped command filter: x_d, x_d', x_d''
            a_d[i] = wn * wn * (target[i] - self._x_d[i]) - 2.0 * wn * self._v_d[i]
            self._v_d[i] += self.dt * a_d[i]
            self._x_d[i] += self.dt * self._v_d[i]
        acc = []
        for i in range(3):
            b1, b2 = g.beta[2 * i], g.beta[2 * i + 1]
            z1 = _wrap(euler[i] - self._x_d[i]) if i == 2 else euler[i] - self._x_d[i]
            z2 = rates_frd[i] - (self._v_d[i] - b1 * z1)
            acc.append(a_d[i] - b1 * (rates_frd[i] - self._v_d[i]) - z1 - b2 * z2)
        fresh = t_us - self.cog_t_us < COG_TIMEOUT_US
        x, y, _ = self.cog_frd_m if fresh else (0.0, 0.0, 0.0)
        raw = (-y * thrust_n, x * thrust_n, 0.0)  # r_G x (0, 0, -T)
        self.compensation_raw_nm = raw
        filtered = self._q.step(raw)
        self.compensation_nm = {0: (0.0, 0.0, 0.0), 1: filtered, 2: raw}[g.compensation]
        return (acc[0], acc[1], acc[2]), self.compensation_nm
