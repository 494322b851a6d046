"""Cable tension distribution along the payload trajectory (paper 000 §2.2, eq. 15-17).

z-up world. At each instant the payload needs the wrench w_p = m_p (r_pd'' + g e3) (eq. 15)
from its cables, w_p = W T = sum_i T_i q_i (eq. 16). With N >= 3 cables that is
under-determined; eq. 17 (garbled in print, ERRATA) picks one solution. What we solve,
in the cable force vectors f_i = T_i q_i (so T_i = |f_i|, q_i = f_i / T_i):

    min  sum_i |f_i|^2  +  rho sum_i |f_i - f_i,prev|^2
    s.t. sum_i f_i = w_p
         T_min^2 <= |f_i|^2 <= T_imax^2
         f_i . f_j <= cos(phi) |f_i| |f_j|      every pair: cables at least phi apart
         f_i . e3 >= sin(elevation_min) |f_i|  every cable rises from the payload
         f_i . w_p <= cos(spread_min) |f_i| |w_p|   every cable at least spread_min off the force axis

The 2-norm of the tensions, as ERRATA found (the sum of tensions is degenerate: one cable
along the force, the others at T_min). With phi = table 1's 60 deg it gives the symmetric
cone of the paper's initial cable directions. The cone's rotation about the force axis is
free; the small continuity term (rho) fixes it to the least rotation from the previous
sample, starting from the configuration given (hover). Solved by CasADi's IPOPT, each
sample warm-started from the previous one.

spread_min (not in the paper; 0 by default) keeps the cone open. The least 2-norm packs many
cables as close to the force axis as phi lets them (tether10's ten: a cluster 5-15 deg from
vertical instead of the initial ring at 16.4 deg), and a narrow cone is a poorly conditioned
one: the payload's lateral position follows the vehicles' errors along their cables by about
1 / sin(angle off the axis), and a vehicle that sinks under the extra tension of a swing moves
the apex further into the swing, a negative stiffness that grows as 1 / sin^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import casadi as ca
import numpy as np

GRAVITY_M_S2 = 9.80665
CONTINUITY_WEIGHT = 1e-3


@dataclass(frozen=True)
class TensionLimits:
    T_min_n: float
    T_max_n: float
    min_angle_rad: float  # phi: the least angle between two cables
    min_elevation_rad: float = np.radians(10.0)
    min_spread_rad: float = 0.0  # the least angle between a cable and the force axis w_p


class TensionDistributor:
    """Eq. 17 for N cables, the NLP built once and re-solved per sample."""

    def __init__(self, n_cables: int, limits: TensionLimits, continuity_weight: float = CONTINUITY_WEIGHT):
        self.n = n_cables
        self.limits = limits
        f = ca.SX.sym("f", 3 * n_cables)
        p = ca.SX.sym("p", 3 + 3 * n_cables)  # w_p, then the previous f
        w_p, f_prev = p[0:3], p[3:]
        F = [f[3 * i:3 * i + 3] for i in range(n_cables)]
        norm2 = [ca.dot(fi, fi) for fi in F]
        g, lbg, ubg = [], [], []
        g.append(sum(F[1:], F[0]) - w_p)
        lbg += [0.0] * 3
        ubg += [0.0] * 3
        for n2 in norm2:
            g.append(n2)
            lbg.append(limits.T_min_n**2)
            ubg.append(limits.T_max_n**2)
        cos_phi = float(np.cos(limits.min_angle_rad))
        for i, j in combinations(range(n_cables), 2):
            g.append(ca.dot(F[i], F[j]) - cos_phi * ca.sqrt(norm2[i] * norm2[j]))
            lbg.append(-ca.inf)
            ubg.append(0.0)
        sin_e = float(np.sin(limits.min_elevation_rad))
        for fi, n2 in zip(F, norm2):
            g.append(fi[2] - sin_e * ca.sqrt(n2))
            lbg.append(0.0)
            ubg.append(ca.inf)
        if limits.min_spread_rad > 0.0:
            cos_s, w_norm = float(np.cos(limits.min_spread_rad)), ca.sqrt(ca.dot(w_p, w_p))
            for fi, n2 in zip(F, norm2):
                g.append(ca.dot(fi, w_p) - cos_s * ca.sqrt(n2) * w_norm)
                lbg.append(-ca.inf)
                ubg.append(0.0)
        cost = ca.sumsqr(f) + continuity_weight * ca.sumsqr(f - f_prev)
        options = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10, "ipopt.sb": "yes",
                   "ipopt.warm_start_init_point": "yes", "ipopt.max_iter": 500}
        self._solver = ca.nlpsol("tension_distribution", "ipopt", {"x": f, "p": p, "f": cost, "g": ca.vertcat(*g)},
                                 options)
        self._lbg, self._ubg = lbg, ubg
        self._lam_g = None

    def solve(self, w_p: np.ndarray, f_prev: np.ndarray) -> np.ndarray:
        """Cable force vectors (N, 3) for the wrench w_p, near the previous ones (N, 3)."""
        args = {"x0": f_prev.ravel(), "p": np.concatenate([w_p, f_prev.ravel()]), "lbg": self._lbg, "ubg": self._ubg}
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
        sol = self._solver(**args)
        if not self._solver.stats()["success"]:
            raise ValueError(f"tension distribution: IPOPT {self._solver.stats()['return_status']} for w_p = {w_p}")
        self._lam_g = sol["lam_g"]
        return np.array(sol["x"]).reshape(self.n, 3)


def payload_wrench(mass_kg: float, acceleration_m_s2: np.ndarray) -> np.ndarray:
    """Eq. 15: what the cables must supply, w_p = m_p (r_p'' + g e3), z-up."""
    return mass_kg * (np.asarray(acceleration_m_s2, float) + np.array([0.0, 0.0, GRAVITY_M_S2]))
