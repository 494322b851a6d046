"""Paper 001's online trajectory correction (eq. 4-8) applied to paper 000's formation.

Paper 000's controllers hold every vehicle on r_id = r_pd + L_i q_i and know nothing of the
payload, so nothing damps the payload's motion relative to the formation; on tether10's
7 m cables it swings inside the cone of cables (docs/transport.md). Paper 001 damps a
single vehicle's payload by moving the vehicle towards it: eps' = -gamma_x^2 eps +
gamma_theta^2 h_theta, with h_theta = m (p - xi + l e3) the payload's displacement from
hanging straight below times its mass (ERRATA's eq. 5). The same for a formation, with the
apex of the formation (where the payload would hang if the vehicles flew their references
exactly: r_pd plus the vehicles' mean tracking error) in place of xi - l e3:

    h   = m_p (p - apex),   apex = r_pd + mean_i(r_i - r_id)
    eps' = -gamma_x^2 eps + gamma_theta^2 h

every vehicle's reference shifted by eps and eps' (the fixed-time controller takes no
acceleration feed-forward, so eps'' is not formed). p is the payload's motion-capture
position. Not in paper 000: off (gamma_theta = 0) unless a scenario asks for it. Pure;
discretised as `TrajectoryCorrection` is (exact, h held over the step).
"""

from __future__ import annotations

import math

import numpy as np

from flightstack.control.base import Reference
from flightstack.control.trajectory_correction import CorrectionGains


class FormationDamping:
    def __init__(self, gains: CorrectionGains, payload_mass_kg: float):
        self.g = gains
        self.m = payload_mass_kg
        self.eps = np.zeros(3)
        self.eps_dot = np.zeros(3)
        self._t: float | None = None

    def update(self, t_s: float, payload_m: np.ndarray | None, apex_m: np.ndarray | None) -> None:
        """Advance to t_s with the payload's and the apex's positions (None: no swing term)."""
        gx2, gt2 = self.g.gamma_x**2, self.g.gamma_theta**2
        h = np.zeros(3) if payload_m is None or apex_m is None else self.m * (payload_m - apex_m)
        dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
        self._t = t_s
        decay = math.exp(-gx2 * dt)
        self.eps = decay * self.eps + (1.0 - decay) / gx2 * gt2 * h
        self.eps_dot = -gx2 * self.eps + gt2 * h

    def shift(self, reference: Reference) -> Reference:
        return Reference(reference.position_enu_m + self.eps, reference.velocity_enu_m_s + self.eps_dot,
                         reference.acceleration_enu_m_s2, reference.yaw_rad)
