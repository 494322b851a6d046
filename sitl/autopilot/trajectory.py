"""The straight-line moves of the automatic modes (mission legs, DO_REPOSITION): a trapezoidal
speed profile along the segment, accelerating at MPC_ACC_HOR to the cruise speed and
stopping at the goal, as PX4's auto trajectory does at a sharp corner (PX4 also limits the
jerk, MPC_JERK_AUTO, which this leaves out).

Pure: `setpoint(t_s)` is a function of the time since the move began.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.rotation import Vec3


@dataclass(frozen=True)
class StraightMove:
    start_ned_m: Vec3
    goal_ned_m: Vec3
    speed_m_s: float
    accel_m_s2: float

    @property
    def length_m(self) -> float:
        return math.dist(self.start_ned_m, self.goal_ned_m)

    def _peak_m_s(self) -> float:
        """The top speed: the cruise speed, or less on a leg too short to reach it."""
        return min(self.speed_m_s, math.sqrt(self.accel_m_s2 * self.length_m))

    def duration_s(self) -> float:
        L, a, v = self.length_m, self.accel_m_s2, self._peak_m_s()
        if L <= 0.0 or v <= 0.0:
            return 0.0
        return v / a + L / v

    def setpoint(self, t_s: float) -> tuple[Vec3, Vec3]:
        """(position, velocity) along the segment t_s after the move began."""
        L, a, v = self.length_m, self.accel_m_s2, self._peak_m_s()
        T = self.duration_s()
        if L <= 1e-9 or t_s >= T:
            return self.goal_ned_m, (0.0, 0.0, 0.0)
        t_acc = v / a
        if t_s < t_acc:
            s, ds = 0.5 * a * t_s * t_s, a * t_s
        elif t_s < T - t_acc:
            s, ds = 0.5 * a * t_acc * t_acc + v * (t_s - t_acc), v
        else:
            left = T - t_s
            s, ds = L - 0.5 * a * left * left, a * left
        u = tuple((g - p) / L for p, g in zip(self.start_ned_m, self.goal_ned_m))
        return tuple(p + s * e for p, e in zip(self.start_ned_m, u)), tuple(ds * e for e in u)
