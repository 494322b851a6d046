"""PX4 flight modes and their encoding in HEARTBEAT.custom_mode / base_mode.

PX4 (`px4_custom_mode.h`): custom_mode = (sub_mode << 24) | (main_mode << 16). base_mode
as PX4 v1.16 sends it (measured, `tests/conformance`): CUSTOM_MODE_ENABLED, SAFETY_ARMED
when armed, and the flags of what the mode controls: AUTO | GUIDED | STABILIZE in AUTO
modes (0x1d), MANUAL_INPUT | STABILIZE in MANUAL, STABILIZED, ALTCTL, POSCTL (0x51),
MANUAL_INPUT in ACRO (0x41), and in OFFBOARD only STABILIZE, once a setpoint stream
controls the attitude (0x01 disarmed, 0x91 armed). pymavlink's `interpret_px4_mode`
therefore names OFFBOARD "UNKNOWN" on real PX4 and here alike.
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


@dataclass(frozen=True, eq=False)
class FlightMode:
    """A PX4 flight mode; one instance per mode (the constants below, which `decode_custom_mode`
    returns), so modes compare by identity: the autopilot compares its mode a dozen times a tick."""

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


MANUAL = FlightMode(MainMode.MANUAL)
STABILIZED = FlightMode(MainMode.STABILIZED)
ACRO = FlightMode(MainMode.ACRO)
POSCTL = FlightMode(MainMode.POSCTL)
ALTCTL = FlightMode(MainMode.ALTCTL)
OFFBOARD = FlightMode(MainMode.OFFBOARD)
AUTO_READY = FlightMode(MainMode.AUTO, AutoSubMode.READY)
AUTO_TAKEOFF = FlightMode(MainMode.AUTO, AutoSubMode.TAKEOFF)
AUTO_LOITER = FlightMode(MainMode.AUTO, AutoSubMode.LOITER)
AUTO_MISSION = FlightMode(MainMode.AUTO, AutoSubMode.MISSION)
AUTO_RTL = FlightMode(MainMode.AUTO, AutoSubMode.RTL)
AUTO_LAND = FlightMode(MainMode.AUTO, AutoSubMode.LAND)

_BY_MODE = {(m.main, m.sub): m for m in list(globals().values()) if isinstance(m, FlightMode)}  # the constants above

#: Modes flown from the pilot's sticks (MANUAL_CONTROL): not armable, and not entered in the
#: air, without them.
STICK_MODES = (MANUAL, STABILIZED, ACRO, ALTCTL, POSCTL)


def decode_custom_mode(main_mode: int, sub_mode: int) -> FlightMode | None:
    """The FlightMode asked for by DO_SET_MODE params 2 and 3, or None if unknown."""
    try:
        main = MainMode(int(main_mode))
    except ValueError:
        return None
    if main == MainMode.AUTO:
        try:
            return _BY_MODE[(main, AutoSubMode(int(sub_mode)))]
        except ValueError:
            return None
    return _BY_MODE[(main, 0)]


def base_mode(mode: FlightMode, armed: bool, offboard_attitude: bool = False) -> int:
    """HEARTBEAT.base_mode as PX4 v1.16 sends it; `offboard_attitude`: in OFFBOARD, a setpoint
    stream that controls the attitude (position, velocity or attitude setpoints) is alive."""
    M = mavlink
    flags = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= M.MAV_MODE_FLAG_SAFETY_ARMED
    if mode.main == MainMode.AUTO:
        flags |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    elif mode.main == MainMode.ACRO:
        flags |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif mode.main == MainMode.OFFBOARD:
        flags |= M.MAV_MODE_FLAG_STABILIZE_ENABLED if offboard_attitude else 0
    else:
        flags |= M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    return flags
