"""Resuming a carry after a restart of the companion (issue 18, docs/faults.md "Resume").

A restarted companion finds the fleet in the air, holding where its autopilots were left
(PX4's offboard-loss Hold, or in lockstep simply frozen). It does not re-fly the plan from
the first waypoint: it takes the plan's time whose payload reference is nearest to where the
motion capture sees the payload (`nearest_plan_time`), and flies on from there. The vehicles
are at rest and the plan at that time may not be: the plan's clock is started from rest,
its rate rising from 0 to 1 along a minimum-jerk profile over `ramp_s` (`TimeWarp`), so that
the references' velocity and acceleration start at zero and join the plan's without a step.
The autopilots' hold braked the fleet and set the payload swinging on its cables: the carry
resumes once the payload has been still for a while (`Settling`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.control.base import Reference


def nearest_plan_time(payload_at, end_s: float, payload_enu_m: np.ndarray, step_s: float = 0.01) -> tuple[float, float]:
    """The plan time tau in [0, end_s] whose payload position (payload_at(tau)) is nearest to
    payload_enu_m, and that distance [m]; on a tie the earliest."""
    taus = np.arange(0.0, end_s + 0.5 * step_s, step_s)
    d = np.array([np.linalg.norm(payload_at(t) - payload_enu_m) for t in taus])
    k = int(np.argmin(d))
    return float(taus[k]), float(d[k])


@dataclass(frozen=True)
class TimeWarp:
    """The mission's clock tau(t) from tau0 at t0, at rest, reaching rate 1 after ramp_s: the
    rate is the minimum-jerk step 10 s^3 - 15 s^4 + 6 s^5 of s = (t - t0) / ramp_s."""

    t0: float
    tau0: float
    ramp_s: float

    def at(self, t: float) -> tuple[float, float, float]:
        """(tau, dtau/dt, d2tau/dt2) at t."""
        if t <= self.t0:
            return self.tau0, 0.0, 0.0
        s = (t - self.t0) / self.ramp_s
        if s >= 1.0:
            return self.tau0 + self.ramp_s * 0.5 + (t - self.t0 - self.ramp_s), 1.0, 0.0
        rate = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        rate_dot = s * s * (30.0 - 60.0 * s + 30.0 * s * s) / self.ramp_s
        return self.tau0 + self.ramp_s * s**4 * (2.5 - 3.0 * s + s * s), rate, rate_dot

    def end(self, tau_end: float) -> float:
        """The time t at which tau reaches tau_end (after the ramp)."""
        return self.t0 + self.ramp_s + (tau_end - self.tau0 - 0.5 * self.ramp_s)

    def warped(self, reference, t: float) -> Reference:
        """reference (a function of the mission's clock) seen on the warped clock: position at
        tau(t), velocity v tau', acceleration a tau'^2 + v tau''."""
        tau, rate, rate_dot = self.at(t)
        r = reference(tau)
        return Reference(r.position_enu_m, r.velocity_enu_m_s * rate,
                         r.acceleration_enu_m_s2 * rate * rate + r.velocity_enu_m_s * rate_dot, r.yaw_rad)


class Settling:
    """How long a body has been still: its velocity from successive poses, low-passed (TAU_S),
    then its speed (the filter first: the norm of noisy differences does not average out)."""

    TAU_S = 0.2

    def __init__(self, still_m_s: float):
        self.still_m_s = still_m_s
        self._last: tuple[float, np.ndarray] | None = None
        self._velocity: np.ndarray | None = None
        self._still_from: float | None = None

    def add(self, t_s: float, position: np.ndarray) -> None:
        position = np.asarray(position, dtype=float)
        if self._last is not None and t_s > self._last[0]:
            dt = t_s - self._last[0]
            v = (position - self._last[1]) / dt
            self._velocity = v if self._velocity is None else self._velocity + min(1.0, dt / self.TAU_S) * (v - self._velocity)
            if float(np.linalg.norm(self._velocity)) < self.still_m_s:
                self._still_from = t_s if self._still_from is None else self._still_from
            else:
                self._still_from = None
        self._last = (t_s, position)

    def still_since(self, now_s: float) -> float:
        """For how long the body has been still [s] (0 if it is not)."""
        return 0.0 if self._still_from is None else max(0.0, now_s - self._still_from)
