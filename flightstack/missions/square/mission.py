"""The formation flies a square (`flightstack.reference.square`) round the centre of the
vehicles' hold points, each vehicle keeping its offset from it, then holds and lands."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from flightstack.control.base import Reference
from flightstack.missions.base import FleetSettings, FlyingVehicle, MissionBase
from flightstack.missions.square.config import SquareConfig
from flightstack.reference import WaypointTrajectory, square


class SquareMission(MissionBase):
    kind = "square"
    Config = SquareConfig

    def __init__(self, cfg: SquareConfig, fleet: FleetSettings, say: Callable[[str], None]):
        self.cfg = cfg
        self._traj: WaypointTrajectory | None = None
        self._offsets: dict[int, tuple[np.ndarray, float]] = {}  # vehicle -> (offset, yaw)
        self._centre_at: tuple[float, Reference] | None = None  # the newest instant's centre reference

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        m = self.cfg
        centre = np.array([v.hold.position_enu_m for v in vehicles]).mean(axis=0)
        self._traj = square(centre, m.altitude_m, m.side_m, m.segment_s, t0, m.laps, 0.0)
        for v in vehicles:
            offset = v.hold.position_enu_m - centre
            offset[2] = 0.0
            self._offsets[v.index] = (offset, v.hold.yaw_rad)
        self.end_s = self._traj.end_s + m.hold_s
        return self.end_s

    def reference(self, i: int, t: float) -> Reference:
        offset, yaw = self._offsets[i]
        r = self._centre(t)
        return Reference(r.position_enu_m + offset, r.velocity_enu_m_s.copy(), r.acceleration_enu_m_s2.copy(), yaw)

    def prepare(self, t_s: float) -> None:
        if self._traj is not None:
            self._centre(t_s)

    def _centre(self, t: float) -> Reference:
        """The square's centre at t: every vehicle asks for the same instant each period (kept
        for the newest; `prepare` evaluates it while the companion waits)."""
        if self._centre_at is None or self._centre_at[0] != t:
            self._centre_at = (t, self._traj.at(t))
        return self._centre_at[1]


MISSION = SquareMission
