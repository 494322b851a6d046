"""Online trajectory correction for swing suppression (paper 001 §2.1, eq. 4-8).

The vehicle tracks xi_D = xi_r + eps_x instead of the reference xi_r, where (eq. 8, and
eq. 4 with ERRATA's dots)

    eps_x'  = -gamma_x^2 eps_x  + gamma_theta^2 h_theta
    eps_x'' = -gamma_x^2 eps_x' + gamma_theta^2 h_theta',   h_theta' = M_x^T theta' (eq. 6)

so xi_D' = xi_r' + eps_x' and xi_D'' = xi_r'' + eps_x'' (ERRATA: the feed-forward must
carry eps_x''; dropping it loses about half the benefit). h_theta (eq. 5, ERRATA) is the
swing's displacement of the payload times m: it pulls the vehicle towards the side the
payload swings to, which takes energy out of the swing (eq. 15: V' <= 0 once xi_r rests).
gamma_x = 1, gamma_theta = 4 (§3). Discretised at the control rate by the exact solution
of the linear filter with h_theta held over the step (zero-order hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.estimation import swing_dynamics as sd
from flightstack.control.base import Reference


@dataclass(frozen=True)
class CorrectionGains:
    gamma_x: float  # eq. 4: eps' = -gamma_x^2 eps + gamma_theta^2 h_theta
    gamma_theta: float


class TrajectoryCorrection:
    def __init__(self, gains: CorrectionGains, payload_mass_kg: float, cable_length_m: float):
        self.g = gains
        self.m, self.l = payload_mass_kg, cable_length_m
        self.reset()

    def reset(self) -> None:
        self.eps = np.zeros(3)
        self.eps_dot = np.zeros(3)
        self._t: float | None = None

    def correct(self, t_s: float, reference: Reference, theta: np.ndarray, dtheta: np.ndarray) -> Reference:
        """xi_D, xi_D', xi_D'' at t for the reference xi_r and the current swing estimate."""
        gx2, gt2 = self.g.gamma_x**2, self.g.gamma_theta**2
        h = sd.h_theta(theta, self.m, self.l)
        dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
        self._t = t_s
        decay = math.exp(-gx2 * dt)
        self.eps = decay * self.eps + (1.0 - decay) / gx2 * gt2 * h  # eq. 8, h held over the step
        self.eps_dot = -gx2 * self.eps + gt2 * h
        eps_ddot = -gx2 * self.eps_dot + gt2 * (sd.M_x(theta, self.m, self.l).T @ dtheta)
        return Reference(reference.position_enu_m + self.eps, reference.velocity_enu_m_s + self.eps_dot,
                         reference.acceleration_enu_m_s2 + eps_ddot, reference.yaw_rad)
