"""Paper 002's joint-space controllers for a cable-driven arm: the non-singular fast terminal
sliding mode (NFTSM, eq. 8-15) with the power function's smoothing, and the baselines PID
(eq. 22) and saturated sliding mode (eq. 23); the lumped disturbance H_0 of eq. 2 by
time-delay estimation. Pure: vectors in, torques out (one value per joint); the only state
(the PID's integral, the estimator's last sample) is in small objects with explicit updates.

Corrections to the printed equations (docs/dual_arm.md, "Errata"):
- eq. 9: s' = e' + k1 alpha |e|^(alpha-1) e' + k2 beta |e'|^(beta-1) e'' (printed |e|^(beta-1)).
- eq. 10: s' = 0 gives e'' = -(1 / (k2 beta)) (1 + k1 alpha |e|^(alpha-1)) sig(e')^(2-beta)
  (printed "(k1 alpha |e|^(alpha-1) e' + I_6) sgn(e')^(2 beta - 1)", which is not what eq. 8
  differentiates to); 2 - beta = 0.5 is table 1's power p.
- eq. 11: the reaching term acts on s, M_bar (c1 s + c2 sig(s)^h), as eq. 19's Lyapunov
  derivative needs (printed sgn(e)^h).
- eq. 14: fal replaces sig in both: fal(e', 2 - beta, delta) and fal(s, h, delta).
- eq. 22 and 23 use e = q_d - q (their signs are stable only so); eq. 7's e = q - q_d is the
  NFTSM's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def sig(x: np.ndarray, p) -> np.ndarray:
    """sig(x)^p = sign(x) |x|^p (eq. 8's notation)."""
    return np.sign(x) * np.abs(x) ** p


def fal(x: np.ndarray, p, delta: float) -> np.ndarray:
    """Eq. 13: |x|^p sign(x) outside +-delta, x / delta^(1-p) inside (continuous at delta)."""
    x = np.asarray(x, float)
    return np.where(np.abs(x) > delta, sig(x, p), x / delta ** (1.0 - np.asarray(p, float)))


@dataclass(frozen=True)
class NftsmGains:
    """Table 1's NFTSM row (per joint): eq. 8's k1, k2, alpha, beta; eq. 11's c1, c2, h; eq.
    13's p (the power on e', 2 - beta) and delta."""

    k1: np.ndarray
    k2: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    h: np.ndarray
    p: float
    delta: float


def nftsm_surface(e: np.ndarray, e_dot: np.ndarray, g: NftsmGains) -> np.ndarray:
    """Eq. 8: s = e + k1 sig(e)^alpha + k2 sig(e')^beta."""
    return e + g.k1 * sig(e, g.alpha) + g.k2 * sig(e_dot, g.beta)


def nftsm_torque(e: np.ndarray, e_dot: np.ndarray, qdd_d: np.ndarray, H0: np.ndarray, M_bar: np.ndarray,
                 g: NftsmGains, smooth: bool = True) -> np.ndarray:
    """Eq. 14 (eq. 12 with smooth=False), corrected as the module says:

        tau = M_bar q''_d + H_0 - M_bar (1 + k1 alpha |e|^(alpha-1)) fal(e', p, delta) / (k2 beta)
              - M_bar (c1 s + c2 fal(s, h, delta))

    e = q - q_d (eq. 7); M_bar a diagonal (one value per joint)."""
    s = nftsm_surface(e, e_dot, g)
    if smooth:
        de, ds = fal(e_dot, g.p, g.delta), fal(s, g.h, g.delta)
    else:
        de, ds = sig(e_dot, 2.0 - g.beta), sig(s, g.h)
    equivalent = (1.0 + g.k1 * g.alpha * np.abs(e) ** (g.alpha - 1.0)) * de / (g.k2 * g.beta)
    return M_bar * qdd_d + H0 - M_bar * equivalent - M_bar * (g.c1 * s + g.c2 * ds)


def smc_torque(e: np.ndarray, e_dot: np.ndarray, qdd_d: np.ndarray, H0: np.ndarray, M_bar: np.ndarray,
               lam: np.ndarray, Gamma: np.ndarray, Delta: float) -> np.ndarray:
    """Eq. 23, e = q_d - q: s1 = lambda e + e', tau = M_bar (q''_d + lambda e') + H_0 + Gamma sat(s1 / Delta)
    (sat, the printed "sgn(s1 / Delta)" inside its boundary layer Delta)."""
    s1 = lam * e + e_dot
    return M_bar * (qdd_d + lam * e_dot) + H0 + Gamma * np.clip(s1 / Delta, -1.0, 1.0)


class Pid:
    """Eq. 22, e = q_d - q: tau = K_p e + K_i int(e) + K_d e'."""

    def __init__(self, Kp: np.ndarray, Ki: np.ndarray, Kd: np.ndarray):
        self.Kp, self.Ki, self.Kd = (np.asarray(k, float) for k in (Kp, Ki, Kd))
        self.integral = np.zeros_like(self.Kp)

    def torque(self, e: np.ndarray, e_dot: np.ndarray, dt_s: float) -> np.ndarray:
        self.integral = self.integral + e * dt_s
        return self.Kp * e + self.Ki * self.integral + self.Kd * e_dot


class TimeDelayEstimator:
    """H_0 of eq. 2 by time-delay estimation (the reading of eq. 2's "estimate matrix M_bar"
    that paper 002's ref. [17] uses): H_0(t) ~ tau(t - T) - M_bar q''(t - T), with q'' the motor
    side's acceleration over the last period from its encoder's rate (the link side's carries
    the cables' resonance) and tau(t - T) the torque the motors applied over it (as their drive
    reports it: saturation included). Before two samples it estimates 0."""

    def __init__(self, M_bar: np.ndarray):
        self.M_bar = np.asarray(M_bar, float)
        self._rate: np.ndarray | None = None
        self._t: float | None = None

    def estimate(self, t_s: float, theta_dot: np.ndarray, tau_applied: np.ndarray) -> np.ndarray:
        """H_0 now, from the motor rates now and the torque applied since the last call."""
        H0 = np.zeros_like(self.M_bar)
        if self._rate is not None and t_s > self._t:
            H0 = np.asarray(tau_applied, float) - self.M_bar * (theta_dot - self._rate) / (t_s - self._t)
        self._rate, self._t = np.asarray(theta_dot, float).copy(), t_s
        return H0
