"""The cooperative-transport plan: payload trajectory, tensions, vehicle references (paper 000 §2).

z-up ENU world. Steps, as §2 orders them:
1. the payload's min-snap trajectory through the waypoints (eq. 12-14), its timing stretched
   until the wrench it needs stays inside the effective wrench space all along (§2.1): at
   every sample the tension margin gamma (eq. 8-11) of the nominal cable configuration,
   with the vehicles accelerating with the payload, must be >= 0;
2. the tension distribution (eq. 15-17) at `sample_hz`, warm-started along the trajectory
   from the initial cable directions;
3. vehicle i's reference r_id = r_pd + L_i q_i (§2.2), with q_i between samples from an
   interpolating quintic spline, so that r_id', r_id'' are smooth and consistent with r_id.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.interpolate import make_interp_spline

from flightstack.planning import minsnap, wrench
from flightstack.planning.tension import TensionDistributor, TensionLimits, payload_wrench


@dataclass(frozen=True)
class TransportTask:
    """What the plan needs to know (all z-up ENU, SI)."""

    waypoints_m: np.ndarray  # (m + 1, 3) payload waypoints
    times_s: np.ndarray  # (m + 1,) when the payload passes them, from 0
    payload_mass_kg: float
    cable_lengths_m: np.ndarray  # (N,)
    initial_directions: np.ndarray  # (N, 3) unit q_i at the start (hover)
    vehicle_masses_kg: np.ndarray  # (N,)
    thrust_max_n: np.ndarray  # (N,) f_imax
    limits: TensionLimits
    sample_hz: float = 20.0


@dataclass(frozen=True)
class TransportPlan:
    task: TransportTask
    payload: minsnap.PiecewisePolynomial
    sample_times_s: np.ndarray  # (K,)
    forces_n: np.ndarray  # (K, N, 3) cable forces T_i q_i at the samples
    _q: object  # the spline of the directions, (K,) -> (N * 3,)
    # the newest (t, its payload state and directions q, q', q''): every vehicle's reference
    # asks for the same instant, and one evaluation of the spline gives all N directions
    _at: list = field(default_factory=lambda: [None], compare=False, repr=False)

    @property
    def end_s(self) -> float:
        return self.payload.end_s

    @cached_property
    def tensions_n(self) -> np.ndarray:
        return np.linalg.norm(self.forces_n, axis=2)

    def tensions_at(self, t: float) -> np.ndarray:
        """The planned T_i (N,) at t, linear between samples; the ends' outside the plan."""
        ts, T = self.sample_times_s, self.tensions_n
        k = int(np.clip(np.searchsorted(ts, t) - 1, 0, len(ts) - 2))
        w = float(np.clip((t - ts[k]) / (ts[k + 1] - ts[k]), 0.0, 1.0))
        return (1.0 - w) * T[k] + w * T[k + 1]

    def directions(self, t: float, r: int = 0) -> np.ndarray:
        """q_i (N, 3) at t, or its r-th derivative; constant outside the plan."""
        t0, t1 = self.sample_times_s[0], self.sample_times_s[-1]
        if r > 0 and not t0 < t < t1:
            return np.zeros_like(self.forces_n[0])
        q = self._q(float(np.clip(t, t0, t1)), r).reshape(-1, 3)
        return q / np.linalg.norm(q, axis=1, keepdims=True) if r == 0 else q

    def payload_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.payload.derivative(t), self.payload.derivative(t, 1), self.payload.derivative(t, 2)

    def vehicle_state(self, i: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """r_id = r_pd + L_i q_i and its first two derivatives."""
        if self._at[0] is None or self._at[0][0] != t:
            self._at[0] = (t, self.payload_state(t), tuple(self.directions(t, r) for r in range(3)))
        _, (p, v, a), (q, dq, ddq) = self._at[0]
        L = self.task.cable_lengths_m[i]
        return p + L * q[i], v + L * dq[i], a + L * ddq[i]


def _wrench_feasible(task: TransportTask):
    def feasible(plan: minsnap.PiecewisePolynomial) -> bool:
        for t in np.arange(plan.start_s, plan.end_s, 1.0 / task.sample_hz):
            gamma = wrench.tension_margin(task.initial_directions, task.vehicle_masses_kg, task.thrust_max_n,
                                          task.limits.T_min_n, task.payload_mass_kg, plan.derivative(t, 2),
                                          task.limits.T_max_n)
            if gamma < 0.0:
                return False
        return True
    return feasible


def plan_transport(task: TransportTask) -> TransportPlan:
    payload = minsnap.plan_feasible(task.waypoints_m, task.times_s, _wrench_feasible(task))
    times = np.arange(payload.start_s, payload.end_s + 0.5 / task.sample_hz, 1.0 / task.sample_hz)
    distributor = TensionDistributor(len(task.cable_lengths_m), task.limits)
    w0 = payload_wrench(task.payload_mass_kg, np.zeros(3))
    q0 = np.asarray(task.initial_directions, float)
    f = q0 * (w0[2] / q0[:, 2].sum())  # a first guess: the hover load shared by vertical parts
    forces = []
    for t in times:
        f = distributor.solve(payload_wrench(task.payload_mass_kg, payload.derivative(t, 2)), f)
        forces.append(f)
    forces = np.array(forces)
    q = forces / np.linalg.norm(forces, axis=2, keepdims=True)
    spline = make_interp_spline(times, q.reshape(len(times), -1), k=5)
    return TransportPlan(task, payload, times, forces, spline)
