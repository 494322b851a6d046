"""Reference trajectories: rest-to-rest minimum-jerk segments through waypoints, and formations.

Between consecutive waypoints p_k -> p_k+1 over T_k, the quintic
s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (tau = t / T_k) minimises the integral of
the squared jerk with zero velocity and acceleration at both ends (Flash and
Hogan, 1985). Paper 000's minimum-snap payload planning comes later
(issue 5); this is the companion's first mission.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from flightstack.control.base import Reference
from flightstack.geometry import floats


def min_jerk_share(T: float, t: float) -> float:
    """How far along a minimum-jerk move of duration T it is at t: 0 .. 1."""
    tau = min(max(t / T, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def min_jerk(p0: np.ndarray, p1: np.ndarray, T: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of the move p0 -> p1 over T at t (on floats: once per
    vehicle and control step)."""
    tau = min(max(t / T, 0.0), 1.0)
    s = min_jerk_share(T, t)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T * T)
    a0, a1, a2 = floats(p0)
    b0, b1, b2 = floats(p1)
    d0, d1, d2 = b0 - a0, b1 - a1, b2 - a2
    return (np.array((a0 + s * d0, a1 + s * d1, a2 + s * d2)), np.array((ds * d0, ds * d1, ds * d2)),
            np.array((dds * d0, dds * d1, dds * d2)))


@dataclass(frozen=True)
class WaypointTrajectory:
    """Waypoints (K x 3, ENU) reached at times (K,), starting at times[0], stopping at each."""

    waypoints: tuple[tuple[float, float, float], ...]
    times: tuple[float, ...]
    yaw_rad: float

    @property
    def end_s(self) -> float:
        return self.times[-1]

    def at(self, t: float, offset: np.ndarray | None = None) -> Reference:
        k = bisect_right(self.times, t) - 1
        k = min(max(k, 0), len(self.times) - 2)
        p, v, a = min_jerk(self.waypoints[k], self.waypoints[k + 1], self.times[k + 1] - self.times[k], t - self.times[k])
        if offset is not None:
            p = p + offset
        return Reference(p, v, a, self.yaw_rad)


def square(start_enu: np.ndarray, altitude_m: float, side_m: float, segment_s: float, t0: float,
           laps: int, yaw_rad: float) -> WaypointTrajectory:
    """Climb/settle to `altitude_m` above the start, then `laps` times round a square (east, north, west, south)."""
    c = np.array([start_enu[0], start_enu[1], altitude_m])
    corners = [c + [side_m, 0.0, 0.0], c + [side_m, side_m, 0.0], c + [0.0, side_m, 0.0], c]
    points = [np.asarray(start_enu, float), c] + corners * laps
    times = t0 + segment_s * np.arange(len(points))
    return WaypointTrajectory(tuple(map(tuple, np.array(points).tolist())), tuple(times.tolist()), yaw_rad)
