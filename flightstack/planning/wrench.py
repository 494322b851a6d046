"""Effective wrench space of a payload on N cables and its tension margin (paper 000 §1.2-1.3).

z-up world (the paper's). q_i is cable i's unit vector from the payload towards vehicle i,
T_i its tension; the payload's equation is m_p r_p'' = -m_p g e3 + sum_i T_i q_i (eq. 1), so
the wrench the cables must supply for an acceleration r_p'' is w_p = m_p (r_p'' + g e3)
(eq. 15), and the cables supply W T with W = [q_1 .. q_N] (eq. 16).

- Maximum tension (eq. 5-8, with ERRATA's mass in eq. 2): vehicle i's thrust vector is
  m_i a_i + T_i q_i with a_i = r_i'' + g e3 (eq. 7); |m_i a_i + T_i q_i| <= f_imax gives
  T_imax = -m_i a_i^T q_i + sqrt(f_imax^2 + m_i^2 ((a_i^T q_i)^2 - a_i^T a_i)); quasi-static
  (a_i = g e3) that is eq. 9.
- The effective wrench space (eq. 10-11) is the zonotope
  {sum_i alpha_i (T_imax - T_imin) q_i + W T_min : 0 <= alpha_i <= 1}: the convex hull of
  its 2^N vertices (scipy's Qhull).
- The tension margin gamma (§1.3): the distance from a wrench (the gravity wrench
  m_p g e3 at rest) to the boundary of that hull, positive inside, negative outside.

Conventions the paper leaves open: a cable's in-plane angle gamma_i is its azimuth about
the vertical, its out-of-plane angle theta_i its elevation above the horizontal plane, so
q_i = (cos theta_i cos gamma_i, cos theta_i sin gamma_i, sin theta_i).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.spatial import ConvexHull

GRAVITY_M_S2 = 9.80665
E3 = np.array([0.0, 0.0, 1.0])


def cable_direction(gamma_rad: float, theta_rad: float) -> np.ndarray:
    """q from the in-plane (azimuth) and out-of-plane (elevation) angles."""
    return np.array([np.cos(theta_rad) * np.cos(gamma_rad), np.cos(theta_rad) * np.sin(gamma_rad), np.sin(theta_rad)])


def max_tension_n(m_i_kg: float, f_max_n: float, a_i_m_s2: np.ndarray, q_i: np.ndarray) -> float:
    """Eq. 8 (eq. 9 with a_i = g e3): the largest tension vehicle i can hold; 0 if none."""
    aq = float(a_i_m_s2 @ q_i)
    disc = f_max_n**2 + m_i_kg**2 * (aq * aq - float(a_i_m_s2 @ a_i_m_s2))
    if disc < 0.0:
        return 0.0
    return max(0.0, -m_i_kg * aq + float(np.sqrt(disc)))


@dataclass(frozen=True)
class WrenchSpace:
    """The hull of eq. 10: vertices (2^N, 3) and facets n . w + b <= 0 with |n| = 1."""

    vertices: np.ndarray
    facets: np.ndarray  # (F, 4): n_x, n_y, n_z, b

    def margin(self, w: np.ndarray) -> float:
        """gamma: distance from w to the boundary, > 0 inside, < 0 outside (exact both ways)."""
        slack = -(self.facets[:, :3] @ w + self.facets[:, 3])
        if slack.min() >= 0.0:
            return float(slack.min())
        return -float(np.linalg.norm(w - self.project(w)))

    def project(self, w: np.ndarray) -> np.ndarray:
        """The point of the hull nearest to w (a small QP)."""
        solver = osqp.OSQP()
        A = sp.csc_matrix(self.facets[:, :3])
        solver.setup(sp.identity(3, format="csc"), -np.asarray(w, float), A, np.full(len(self.facets), -np.inf),
                     -self.facets[:, 3], verbose=False, eps_abs=1e-10, eps_rel=1e-10, polishing=True)
        return solver.solve(raise_error=False).x

    def mass_range_kg(self, u: np.ndarray) -> tuple[float, float]:
        """The payload masses m for which m u is inside (u = r_p'' + g e3, the wrench per kg):
        (lowest, highest); (nan, nan) if none. Below the lowest the cables cannot all keep
        their pre-tension T_min, above the highest some vehicle runs out of thrust."""
        nu = self.facets[:, :3] @ u
        b = self.facets[:, 3]
        lo, hi = 0.0, np.inf
        for n_u, b_f in zip(nu, b):
            if n_u > 1e-12:
                hi = min(hi, -b_f / n_u)
            elif n_u < -1e-12:
                lo = max(lo, -b_f / n_u)
            elif b_f > 0.0:
                return (float("nan"), float("nan"))
        return (lo, hi) if lo <= hi else (float("nan"), float("nan"))


def wrench_space(Q: np.ndarray, T_min_n: np.ndarray, T_max_n: np.ndarray) -> WrenchSpace:
    """Eq. 10-11 for cable directions Q (N, 3) and tension bounds (N,)."""
    Q = np.asarray(Q, float)
    T_min_n = np.broadcast_to(np.asarray(T_min_n, float), (len(Q),))
    dT = np.broadcast_to(np.asarray(T_max_n, float), (len(Q),)) - T_min_n
    base = Q.T @ T_min_n
    alphas = np.array(list(itertools.product((0.0, 1.0), repeat=len(Q))))
    vertices = base + (alphas * dT) @ Q
    hull = ConvexHull(vertices)
    facets = hull.equations.copy()
    return WrenchSpace(vertices[hull.vertices], facets)


def configuration_space(Q: np.ndarray, masses_kg: np.ndarray, f_max_n: np.ndarray, T_min_n: np.ndarray,
                        accelerations_m_s2: np.ndarray | None = None, T_cap_n: float = np.inf) -> WrenchSpace:
    """The effective wrench space of a configuration: eq. 8 per vehicle (vehicle
    accelerations r_i'' (N, 3), zero if None: eq. 9), capped at T_cap (a cable's own limit)."""
    Q = np.asarray(Q, float)
    acc = np.zeros_like(Q) if accelerations_m_s2 is None else np.asarray(accelerations_m_s2, float)
    masses = np.broadcast_to(np.asarray(masses_kg, float), (len(Q),))
    f_max = np.broadcast_to(np.asarray(f_max_n, float), (len(Q),))
    T_max = np.array([min(T_cap_n, max_tension_n(m, f, a + GRAVITY_M_S2 * E3, q))
                      for m, f, a, q in zip(masses, f_max, acc, Q)])
    return wrench_space(Q, T_min_n, np.maximum(T_max, np.broadcast_to(T_min_n, (len(Q),))))


def tension_margin(Q: np.ndarray, masses_kg, f_max_n, T_min_n, payload_mass_kg: float,
                   payload_acceleration_m_s2: np.ndarray | None = None, T_cap_n: float = np.inf) -> float:
    """gamma for a payload accelerating at r_p'' (at rest if None) with the whole formation
    accelerating with it (vehicle accelerations = the payload's)."""
    acc_p = np.zeros(3) if payload_acceleration_m_s2 is None else np.asarray(payload_acceleration_m_s2, float)
    space = configuration_space(Q, masses_kg, f_max_n, T_min_n, np.tile(acc_p, (len(Q), 1)), T_cap_n)
    return space.margin(payload_mass_kg * (acc_p + GRAVITY_M_S2 * E3))


def heaviest_payload_kg(Q: np.ndarray, masses_kg, f_max_n, T_min_n, acceleration_m_s2: np.ndarray | None = None,
                        T_cap_n: float = np.inf) -> float:
    """The heaviest payload the configuration carries while it accelerates as one at r_p''
    (at rest if None): the upper end of the carriable mass range (figs. 2-3); nan if none."""
    acc_p = np.zeros(3) if acceleration_m_s2 is None else np.asarray(acceleration_m_s2, float)
    space = configuration_space(Q, masses_kg, f_max_n, T_min_n, np.tile(acc_p, (len(Q), 1)), T_cap_n)
    return space.mass_range_kg(acc_p + GRAVITY_M_S2 * E3)[1]
