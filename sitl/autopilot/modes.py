"""PX4 flight modes and their encoding in HEARTBEAT.custom_mode / base_mode.

PX4 (`px4_custom_mode.h`): custom_mode = (sub_mode << 24) | (main_mode << 16).
In OFFBOARD and AUTO modes PX4 also sets MAV_MODE_FLAG_AUTO_ENABLED |
GUIDED_ENABLED | STABILIZE_ENABLED in base_mode; pymavlink's
`interpret_px4_mode` (used by MAVProxy) needs those flags to name the mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink


class MainMode(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


@dataclass(frozen=True)
class FlightMode:
    main: MainMode
    sub: int = 0

    @property
    def name(self) -> str:
        if self.main == MainMode.AUTO:
            return f"AUTO.{AutoSubMode(self.sub).name}"
        return self.main.name

    @property
    def custom_mode(self) -> int:
        return (self.sub << 24) | (int(self.main) << 16)


POSCTL = FlightMode(MainMode.POSCTL)
ALTCTL = FlightMode(MainMode.ALTCTL)
OFFBOARD = FlightMode(MainMode.OFFBOARD)
AUTO_TAKEOFF = FlightMode(MainMode.AUTO, AutoSubMode.TAKEOFF)
AUTO_LOITER = FlightMode(MainMode.AUTO, AutoSubMode.LOITER)
AUTO_RTL = FlightMode(MainMode.AUTO, AutoSubMode.RTL)
AUTO_LAND = FlightMode(MainMode.AUTO, AutoSubMode.LAND)

#: Modes this autopilot flies. MANUAL, STABILIZED, ACRO need RC sticks, which a
#: SITL with no RC input does not have; AUTO.MISSION needs a mission.
SUPPORTED_MODES = (POSCTL, ALTCTL, OFFBOARD, AUTO_TAKEOFF, AUTO_LOITER, AUTO_RTL, AUTO_LAND)


def decode_custom_mode(main_mode: int, sub_mode: int) -> FlightMode | None:
    """The FlightMode asked for by DO_SET_MODE params 2 and 3, or None if unknown."""
    try:
        main = MainMode(int(main_mode))
    except ValueError:
        return None
    if main == MainMode.AUTO:
        try:
            return FlightMode(main, AutoSubMode(int(sub_mode)))
        except ValueError:
            return None
    return FlightMode(main)


def base_mode(mode: FlightMode, armed: bool) -> int:
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode.main in (MainMode.OFFBOARD, MainMode.AUTO):
        flags |= (
            mavlink.MAV_MODE_FLAG_AUTO_ENABLED
            | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
    elif mode.main in (MainMode.POSCTL, MainMode.ALTCTL, MainMode.STABILIZED):
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if mode.main == MainMode.POSCTL:
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return flags
