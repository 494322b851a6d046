"""Internal-force control for a payload on more than three cables (not in paper 000).

With N > 3 inextensible cables the cone is statically indeterminate: a payload at rest is
held by W T = w_p (W = [q_1 ... q_N], eq. 16) plus any internal tensions in null(W)
(N - 3 of them), which move nothing. Vehicles that each integrate their own position error
(eq. 29's eta-integral) hold whatever internal tensions their history left them: a few mm
of inconsistency between their references and one integral winds up until its rotors
saturate while its neighbour's cable goes slack (tether10: cables at 0 N and at 8 N, the
most a vehicle can pull beside its weight). The plan's tension distribution (eq. 15-17) is
then not what flies. This loop makes it so, without a tension sensor: each vehicle's cable
force is estimated from what it flies and what it feels,

    F_i = m_i R_i (s_i - b_i) - f_i R_i e3      (accelerometer s_i, its bias b_i, commanded thrust f_i)

low-passed over `time_constant_s`; its tension along the planned direction is
T_hat_i = -F_i . q_i (the cable pulls the vehicle towards the payload); and every vehicle's
reference moves along its cable by

    delta = -k_f P (T_hat - T_plan),   P = I - W^T (W W^T)^-1 W

P keeps internal tension only: the payload's position and the wrench on it stay the plan's
(and N = 3 gives P = 0: nothing to share). delta moves at most `max_rate_m_s`: at the start
the internal tensions can be far off (tether10's hand-over leaves cables at 0 and 8 N), and
a 10 cm step in ten references at once jerks the payload off its cables. A vehicle whose
reference sits beyond where its cable lets it go is blocked, and its position loop's
integral turns the offset into a growing pull; so this law is proportional, and together
they bring T_hat to T_plan in the internal directions. Pure; the low-pass is exact for a sample held over the step.
"""

from __future__ import annotations

import math

import numpy as np

from flightstack.geometry import rotation

E3 = np.array([0.0, 0.0, 1.0])


def cable_force_enu(mass_kg: float, q_enu_flu: np.ndarray, accel_flu_m_s2: np.ndarray, accel_bias_flu: np.ndarray,
                    thrust_n: float) -> np.ndarray:
    """What pulls the vehicle beside gravity and its thrust: m R (s - b) - f R e3 (z-up world)."""
    R = rotation(q_enu_flu)
    return R @ (mass_kg * (np.asarray(accel_flu_m_s2, float) - accel_bias_flu) - thrust_n * E3)


def internal_projector(q: np.ndarray) -> np.ndarray:
    """P = I - W^T (W W^T)^-1 W for the directions q (N, 3): the tensions that move nothing."""
    W = np.asarray(q, float).T
    return np.eye(W.shape[1]) - W.T @ np.linalg.solve(W @ W.T, W)


class LoadSharing:
    def __init__(self, n_cables: int, gain_m_per_n: float, time_constant_s: float = 0.2,
                 max_rate_m_s: float = 0.2):
        self.k_f = gain_m_per_n
        self.tau = time_constant_s
        self.max_rate_m_s = max_rate_m_s
        self.force_n = np.zeros((n_cables, 3))  # the low-passed F_i
        self.delta_m = np.zeros(n_cables)
        self._t: float | None = None

    def update(self, t_s: float, forces_n: np.ndarray, q: np.ndarray, T_plan_n: np.ndarray) -> np.ndarray:
        """Advance to t_s with the measured cable forces F_i (N, 3), the planned directions q
        (N, 3) and tensions (N,); returns delta (N,), each vehicle's shift along its q_i [m]."""
        forces_n = np.asarray(forces_n, float)
        dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
        a = 1.0 if self._t is None else 1.0 - math.exp(-dt / self.tau)  # the first sample as it is
        self.force_n = self.force_n + a * (forces_n - self.force_n)
        self._t = t_s
        T_hat = -np.einsum("ij,ij->i", self.force_n, q)
        target = -self.k_f * internal_projector(q) @ (T_hat - T_plan_n)
        step = self.max_rate_m_s * dt
        self.delta_m = self.delta_m + np.clip(target - self.delta_m, -step, step)
        return self.delta_m
