"""AUTO.MISSION: the uploaded mission's items, already in the vehicle's local NED frame.

What PX4's navigator does with each item a multicopter flies (`navigator/mission.cpp`,
`mission_block.cpp`), reduced to what a ground station sees:

* NAV_WAYPOINT: fly there at the cruise speed (MPC_XY_CRUISE, or a DO_CHANGE_SPEED
  value); reached within the item's acceptance radius (param2, else NAV_ACC_RAD)
  horizontally and NAV_MC_ALT_RAD vertically once the straight move there
  (`sitl.autopilot.trajectory`) has run its course, then held for param1 seconds.
* NAV_TAKEOFF: climb to the item's altitude above where the vehicle is; on the ground,
  a mission that starts with another item gets such a takeoff inserted, to the first
  item's altitude (at least MIS_TAKEOFF_ALT).
* NAV_LAND: to the item's position at the current altitude, then down; the mission
  ends landed (and the vehicle disarms as after any landing).
* NAV_RETURN_TO_LAUNCH: the mission hands over to AUTO.RTL.
* DO_CHANGE_SPEED: the horizontal speed from the next item on (param2, -1 keeps it).

Pure: positions in, targets out; the autopilot owns the mode and the control loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from sitl.rotation import Vec3


class ItemKind(IntEnum):
    WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    LAND = mavlink.MAV_CMD_NAV_LAND
    RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED


#: Mission commands this autopilot flies (anything else makes a mission invalid at upload).
FLOWN = frozenset(int(k) for k in ItemKind)


@dataclass(frozen=True)
class MissionItem:
    """One item: where (local NED; None where the item leaves it to the vehicle), how."""

    kind: ItemKind
    position_ned_m: tuple[float | None, float | None, float | None] = (None, None, None)
    hold_s: float = 0.0
    acceptance_m: float = 0.0  # 0: NAV_ACC_RAD
    speed_m_s: float = -1.0  # DO_CHANGE_SPEED: -1 keeps the current one
    yaw_rad: float | None = None


class Step(IntEnum):
    """What the mission asks of the autopilot this tick."""

    GO = 0  # fly to `target` (at `speed`)
    LAND = 1  # descend at `target`'s horizontal position
    RETURN = 2  # switch to AUTO.RTL
    DONE = 3  # the mission is over: hold where it ended


@dataclass(frozen=True)
class Target:
    step: Step
    position_ned_m: Vec3 | None = None
    yaw_rad: float | None = None


class MissionRun:
    """Progress through one mission: the current item, the holding timer, the cruise speed.

    `reached` lists the item indices reached since the last call of `take_reached()`
    (MISSION_ITEM_REACHED); `current` is what MISSION_CURRENT reports."""

    def __init__(self, items: tuple[MissionItem, ...], start: int = 0):
        self.items = items
        self.current = min(max(start, 0), max(len(items) - 1, 0))
        self.speed_m_s: float | None = None
        self._arrived_us: int | None = None
        self._takeoff: Vec3 | None = None  # an inserted takeoff's target, while it climbs
        self._goal: Vec3 | None = None  # the current item's target, fixed when it became current
        self._reached: list[int] = []
        self.finished = not items

    def take_reached(self) -> list[int]:
        out, self._reached = self._reached, []
        return out

    def set_current(self, seq: int) -> None:
        self.current = seq
        self._arrived_us = None
        self._goal = None
        self.finished = False

    def start_on_ground(self, here_ned_m: Vec3, min_takeoff_alt_m: float, home_z_ned_m: float) -> None:
        """Armed on the ground in AUTO.MISSION: climb first (PX4 inserts a takeoff)."""
        item = self.items[self.current] if self.items else None
        if item is not None and item.kind == ItemKind.TAKEOFF:
            return
        z_item = next((it.position_ned_m[2] for it in self.items[self.current:] if it.position_ned_m[2] is not None),
                      None)
        z_min = home_z_ned_m - min_takeoff_alt_m
        self._takeoff = (here_ned_m[0], here_ned_m[1], z_min if z_item is None else min(z_item, z_min))

    def step(self, t_us: int, here_ned_m: Vec3, yaw_rad: float, acc_rad_m: float, alt_rad_m: float,
             under_way: bool = False) -> Target:
        """Advance over the items reached and return what to do now; `under_way`: the move to
        the current item's position has not run its course yet (a multicopter arrives there
        nearly stopped, as PX4's trajectory slows down for a sharp corner)."""
        x, y, z = here_ned_m
        if self._takeoff is not None:
            if abs(z - self._takeoff[2]) > alt_rad_m:
                return Target(Step.GO, self._takeoff, yaw_rad)
            self._takeoff = None
        while not self.finished:
            item = self.items[self.current]
            if item.kind == ItemKind.CHANGE_SPEED:  # done at once, and reported reached, as PX4
                if item.speed_m_s > 0:
                    self.speed_m_s = item.speed_m_s
                self._reached.append(self.current)
                self._advance()
                continue
            if item.kind == ItemKind.RETURN_TO_LAUNCH:
                self._reached.append(self.current)
                self.finished = True
                return Target(Step.RETURN)
            if self._goal is None:  # what the item leaves open is where the vehicle is as it begins
                px, py, pz = item.position_ned_m
                self._goal = (x if px is None else px, y if py is None else py, z if pz is None else pz)
                if item.kind == ItemKind.TAKEOFF:
                    self._goal = (x, y, self._goal[2])
            goal = self._goal
            if item.kind == ItemKind.LAND:
                if math.hypot(goal[0] - x, goal[1] - y) > (item.acceptance_m or acc_rad_m):
                    return Target(Step.GO, (goal[0], goal[1], z), item.yaw_rad)
                return Target(Step.LAND, (goal[0], goal[1], z), item.yaw_rad)
            radius = item.acceptance_m if item.acceptance_m > 0 else acc_rad_m
            if self._arrived_us is None:
                if under_way or math.hypot(goal[0] - x, goal[1] - y) > radius or abs(goal[2] - z) > alt_rad_m:
                    return Target(Step.GO, goal, item.yaw_rad)
                self._arrived_us = t_us
                self._reached.append(self.current)
            if t_us - self._arrived_us < item.hold_s * 1e6:
                return Target(Step.GO, goal, item.yaw_rad)
            self._advance()
        return Target(Step.DONE)

    def _advance(self) -> None:
        self._arrived_us = None
        self._goal = None
        if self.current + 1 < len(self.items):
            self.current += 1
        else:
            self.finished = True
