"""Minimum-snap payload trajectory through waypoints (paper 000 §2.1, eq. 12-14; after
Mellinger and Kumar 2011, the paper's ref. [12]).

Piecewise polynomials r_p(t) (eq. 12) through the waypoints r_p0 .. r_pm at t_0 .. t_m,
minimising the integral of ||d^6 r_p / dt^6||^2 (eq. 13). ERRATA: as printed (only the 1st
and 2nd derivatives continuous, and zero at every waypoint) the problem is ill-posed and
stopping at every waypoint makes the cost identically zero. What we solve: degree
`DEGREE` = 11, derivatives 1 .. 5 continuous at the interior waypoints, derivatives 1 .. 3
zero at the two ends (`REST_DERIVATIVES`; ERRATA's resolution asks for velocity and
acceleration, we also stop the jerk: the vehicles fly r_id = r_pd + L_i q_i, whose velocity
holds q_i', which follows the payload's jerk (the cables tilt with its acceleration), so
with a jerk at the start their references would step from hover to ~L j / g: 0.9 m/s on
tether10's 7 m cables), every constraint an equality; a QP (eq. 14) solved by OSQP
with l = u. The three axes share the cost and the constraint matrix and are solved one
after the other with the same factorisation.

Segment j in its normalised time s = (t - t_j) / T_j in [0, 1]: x_j(t) = sum_k c_jk s^k, so
d^r x / dt^r = T_j^-r sum_k c_jk k! / (k - r)! s^(k - r), and its cost is
T_j^(1 - 2 * 6) integral_0^1 (d^6 x / ds^6)^2 ds (normalising keeps the QP well scaled
with 5 s segments and s^11).

The §2.1 time allocation: the segment durations are stretched (all by the same factor)
until a feasibility test of the whole trajectory passes (`plan_feasible`): the paper's
"increase the time between waypoints until the wrench constraint holds".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from math import factorial

import numpy as np
import osqp
import scipy.sparse as sp

DEGREE = 11
CONTINUOUS_DERIVATIVES = 5  # 1 .. 5 continuous at interior waypoints
MINIMISED_DERIVATIVE = 6
REST_DERIVATIVES = 3  # 1 .. 3 zero at the start and the end


def _derivative_row(r: int, s: float, T: float, n: int = DEGREE) -> np.ndarray:
    """Row vector mapping a segment's coefficients to d^r x / dt^r at normalised time s."""
    row = np.zeros(n + 1)
    for k in range(r, n + 1):
        row[k] = factorial(k) / factorial(k - r) * s ** (k - r) / T**r
    return row


def _cost_block(T: float, n: int = DEGREE, r: int = MINIMISED_DERIVATIVE) -> np.ndarray:
    """H with c^T H c = integral over the segment of (d^r x / dt^r)^2."""
    H = np.zeros((n + 1, n + 1))
    for k in range(r, n + 1):
        for l in range(r, n + 1):
            fk, fl = factorial(k) / factorial(k - r), factorial(l) / factorial(l - r)
            H[k, l] = fk * fl / (k + l - 2 * r + 1)
    return H * T ** (1 - 2 * r)


@dataclass(frozen=True)
class PiecewisePolynomial:
    """r_p(t) of eq. 12: knots t_0 .. t_m, coefficients (m, DEGREE + 1, 3) in normalised time."""

    knots_s: np.ndarray
    coeffs: np.ndarray

    @property
    def start_s(self) -> float:
        return float(self.knots_s[0])

    @property
    def end_s(self) -> float:
        return float(self.knots_s[-1])

    @cached_property
    def _rest_points(self) -> tuple[np.ndarray, np.ndarray]:
        """r_p just inside its start and its end: where it rests outside the plan (asked for
        every control period of the hold and the put-down)."""
        return (self.derivative(float(self.knots_s[0] + 1e-12)), self.derivative(float(self.knots_s[-1] - 1e-12)))

    def derivative(self, t: float, r: int = 0) -> np.ndarray:
        """d^r r_p / dt^r at t; before the start and after the end it rests at the end points."""
        if t <= self.knots_s[0] or t >= self.knots_s[-1]:
            if r > 0:
                return np.zeros(3)
            return self._rest_points[0 if t <= self.knots_s[0] else 1].copy()
        j = min(int(np.searchsorted(self.knots_s, t, side="right")) - 1, len(self.coeffs) - 1)
        T = self.knots_s[j + 1] - self.knots_s[j]
        return _derivative_row(r, (t - self.knots_s[j]) / T, T, self.coeffs.shape[1] - 1) @ self.coeffs[j]


def min_snap(waypoints: np.ndarray, times_s: np.ndarray) -> PiecewisePolynomial:
    """Eq. 13-14 with ERRATA's constraints: waypoints (m + 1, 3) at times (m + 1,)."""
    waypoints = np.asarray(waypoints, float)
    times_s = np.asarray(times_s, float)
    if waypoints.ndim != 2 or waypoints.shape[1] != 3 or len(waypoints) < 2 or len(times_s) != len(waypoints):
        raise ValueError("min_snap needs (m + 1, 3) waypoints with m + 1 times, m >= 1")
    durations = np.diff(times_s)
    if np.any(durations <= 0.0):
        raise ValueError("waypoint times must increase")
    m, n1 = len(durations), DEGREE + 1
    H = sp.block_diag([_cost_block(T) for T in durations], format="csc")
    H = H / abs(H).max()  # the scale of the cost does not change its minimiser
    rows, rhs = [], []  # rhs: a function of the axis

    def constraint(blocks: dict[int, np.ndarray], value: Callable[[int], float]) -> None:
        row = np.zeros(m * n1)
        for j, b in blocks.items():
            row[j * n1:(j + 1) * n1] += b
        rows.append(row)
        rhs.append(value)

    for j, T in enumerate(durations):
        constraint({j: _derivative_row(0, 0.0, T)}, lambda a, j=j: waypoints[j, a])
        constraint({j: _derivative_row(0, 1.0, T)}, lambda a, j=j: waypoints[j + 1, a])
    for j in range(m - 1):
        for r in range(1, CONTINUOUS_DERIVATIVES + 1):
            constraint({j: _derivative_row(r, 1.0, durations[j]), j + 1: -_derivative_row(r, 0.0, durations[j + 1])},
                       lambda a: 0.0)
    for r in range(1, REST_DERIVATIVES + 1):
        constraint({0: _derivative_row(r, 0.0, durations[0])}, lambda a: 0.0)
        constraint({m - 1: _derivative_row(r, 1.0, durations[-1])}, lambda a: 0.0)
    # variables c = S c~ with H~ = S H S of unit diagonal where H has one: the high-order
    # coefficients' cost entries span ~9 decades, which ADMM alone does not converge through
    # (OSQP's own Ruiz scaling off: on top of this one it stalled short of 1e-10 on some axes)
    h = H.diagonal()
    S = sp.diags(np.where(h > 0.0, 1.0 / np.sqrt(np.where(h > 0.0, h, 1.0)), 1.0))
    A = sp.csc_matrix(np.array(rows)) @ S
    solver = osqp.OSQP()
    b0 = np.array([f(0) for f in rhs])
    solver.setup(sp.triu(S @ H @ S, format="csc"), np.zeros(m * n1), sp.csc_matrix(A), b0, b0, verbose=False,
                 eps_abs=1e-10, eps_rel=1e-10, scaling=0, max_iter=200000, polishing=True, delta=1e-12,
                 polish_refine_iter=50)
    coeffs = np.zeros((m, n1, 3))
    for axis in range(3):
        b = np.array([f(axis) for f in rhs])
        solver.update(l=b, u=b)
        result = solver.solve(raise_error=False)
        if result.info.status_val != 1:
            raise RuntimeError(f"min-snap QP: OSQP {result.info.status}")
        coeffs[:, :, axis] = (S @ result.x).reshape(m, n1)
    return PiecewisePolynomial(times_s.copy(), coeffs)


def plan_feasible(waypoints: np.ndarray, times_s: np.ndarray, feasible: Callable[[PiecewisePolynomial], bool],
                  stretch: float = 1.1, max_stretches: int = 40) -> PiecewisePolynomial:
    """§2.1: the min-snap trajectory, its segment durations stretched by `stretch` until
    `feasible` accepts it (the wrench constraint along the whole trajectory)."""
    times_s = np.asarray(times_s, float)
    for _ in range(max_stretches + 1):
        plan = min_snap(waypoints, times_s)
        if feasible(plan):
            return plan
        times_s = times_s[0] + (times_s - times_s[0]) * stretch
    raise ValueError(f"no feasible timing found after stretching the durations {stretch:g}^{max_stretches}")
