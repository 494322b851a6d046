"""Telemetry stream rates per link kind, and the per-link schedule SET_MESSAGE_INTERVAL edits.

Defaults are PX4's (`mavlink_main.cpp`): the onboard/API link (MAV_MODE
ONBOARD) and the GCS link (MAV_MODE NORMAL).
"""

from __future__ import annotations

from enum import Enum

from pymavlink.dialects.v20 import common as mavlink


class LinkKind(Enum):
    ONBOARD = "onboard"  # offboard/API link: companion, MAVSDK (binds 14580+i, sends to 14540+i)
    GCS = "gcs"  # ground station link: QGC, MAVProxy (binds 18570+i, sends to 14550)


M = mavlink
DEFAULT_RATES_HZ: dict[LinkKind, dict[int, float]] = {
    LinkKind.ONBOARD: {
        M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
        M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
        M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
        M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
        M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
        M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
        M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
        M.MAVLINK_MSG_ID_TIMESYNC: 10.0,
        M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
        M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
        M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,  # MAVSDK's gps_info (measured on PX4's API link)
        M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,  # MAVSDK's mission progress
        M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
        M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    },
    # PX4's SITL start script (px4-rc.mavlink) raises the GCS link's position, attitude, target
    # and servo streams to 50 Hz (and RC_CHANNELS, OPTICAL_FLOW_RAD, which a vehicle without
    # RC or flow does not have); the rest are mavlink_main's NORMAL-mode defaults. Measured on
    # PX4 v1.16 SIH over 10 s (tests/conformance).
    LinkKind.GCS: {
        M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
        M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
        M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
        M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 50.0,
        M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 50.0,
        M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
        M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
        M.MAVLINK_MSG_ID_ALTITUDE: 1.0,
        M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
        M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
        M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0,
        M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
        M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 0.5,
        M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
        M.MAVLINK_MSG_ID_VIBRATION: 0.1,
    },
}


def send_rank(msg_id: int) -> int:
    """Where a stream goes among a period's: the messages without a time stamp first
    (time_boot_ms or time_usec: what a companion keys its lockstep answer on), then
    HIGHRES_IMU, then the other stamped ones. On a byte stream a lockstep companion answers
    after the read that brings the period's first stamp: the period's state and its IMU sample
    are in by then wherever the reads cut before it (docs/px4.md, "Serial links and clocks")."""
    if msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU:
        return 1
    fields = mavlink.mavlink_map[msg_id].fieldnames
    return 2 if "time_boot_ms" in fields or "time_usec" in fields else 0


class StreamSchedule:
    """Which periodic messages are due on one link, in `send_rank`'s order; intervals in integer
    microseconds."""

    def __init__(self, kind: LinkKind, phase_us: int = 0):
        """Every default stream first due at phase_us, then once per interval."""
        self._defaults = {mid: int(round(1e6 / hz)) for mid, hz in DEFAULT_RATES_HZ[kind].items()}
        self.interval_us: dict[int, int] = dict(self._defaults)
        self._next_us: dict[int, int] = {mid: phase_us for mid in sorted(self.interval_us, key=send_rank)}
        self._earliest_us = phase_us  # the soonest any stream is due (most periods none is)

    def set_interval(self, msg_id: int, interval_us: float, t_us: int) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 stops, 0 restores the default, > 0 sets."""
        if interval_us < 0:
            self.interval_us.pop(msg_id, None)
            self._next_us.pop(msg_id, None)
            return
        if interval_us == 0:
            if msg_id not in self._defaults:
                self.interval_us.pop(msg_id, None)
                self._next_us.pop(msg_id, None)
                return
            interval_us = self._defaults[msg_id]
        self.interval_us[msg_id] = max(1, int(round(interval_us)))
        self._next_us[msg_id] = t_us
        self._next_us = {mid: self._next_us[mid] for mid in sorted(self._next_us, key=send_rank)}
        self._earliest_us = min(self._earliest_us, t_us)

    def due(self, t_us: int) -> list[int]:
        """Message ids due at t_us; each is rescheduled one interval later."""
        if t_us < self._earliest_us:
            return []
        out = []
        next_us = self._next_us
        earliest = None  # of the times after this pass (none: no stream left)
        for mid, at_us in next_us.items():
            if at_us <= t_us:
                out.append(mid)
                interval = self.interval_us[mid]
                nxt = at_us + interval
                at_us = next_us[mid] = nxt if nxt > t_us else t_us + interval
            if earliest is None or at_us < earliest:
                earliest = at_us
        self._earliest_us = t_us + 1 if earliest is None else earliest
        return out


class Every:
    """Due once per period (integer microseconds)."""

    def __init__(self, period_us: int):
        self.period_us = max(1, period_us)
        self.next_us = 0

    def due(self, t_us: int) -> bool:
        if t_us < self.next_us:
            return False
        self.next_us += self.period_us
        if self.next_us <= t_us:  # fell behind: no burst, just the next period from now
            self.next_us = t_us + self.period_us
        return True
