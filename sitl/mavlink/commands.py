"""COMMAND_LONG and COMMAND_INT: the commands a vehicle answers, one handler each.

Every command gets a COMMAND_ACK; a handler returns the outcome and, for the commands that
ask for a message, that message (sent after the ACK). Unused parameters may be NaN (MAVSDK
sends them so): each handler checks what it reads, and a bad value is DENIED and counted as
invalid. A command without a handler is UNSUPPORTED.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot import modes
from sitl.autopilot.autopilot import ACCEPTED, DENIED, Autopilot, CommandOutcome
from sitl.geo import LocalFrame
from sitl.mavlink import streams
from sitl.mavlink.rates import StreamSchedule
from sitl.mavlink.snapshot import VehicleSnapshot

C = mavlink
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196  # param2 of a forced arm / disarm
MAX_ALTITUDE_M = 1000.0  # above home: NAV_TAKEOFF, DO_REPOSITION
MAX_DISTANCE_M = 1.0e4  # DO_REPOSITION from the vehicle's origin
REQUESTS = {  # the older commands that each ask for one message (MAV_CMD_REQUEST_MESSAGE: param1)
    C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    C.MAV_CMD_REQUEST_PROTOCOL_VERSION: streams.MSG_ID_PROTOCOL_VERSION,
    C.MAV_CMD_GET_HOME_POSITION: C.MAVLINK_MSG_ID_HOME_POSITION,
}
Result = tuple[CommandOutcome, object]  # (outcome, a message to send after the ACK, or None)


class Commands:
    """count_invalid() is called for every command refused for a bad value."""

    def __init__(self, sys_id: int, ap: Autopilot, frame: LocalFrame, snapshot: Callable[[], VehicleSnapshot],
                 mission_current: Callable[[], object], count_invalid: Callable[[], None]):
        self.sys_id = sys_id
        self.ap = ap
        self.frame = frame
        self._snapshot = snapshot
        self._mission_current = mission_current
        self._count_invalid = count_invalid
        self._handlers: dict[int, Callable[[StreamSchedule, tuple, int], Result]] = {
            C.MAV_CMD_REQUEST_MESSAGE: lambda schedule, p, t_us: self._request_message(p[0]),
            **{command: (lambda schedule, p, t_us, msg_id=msg_id: self._request_message(msg_id))
               for command, msg_id in REQUESTS.items()},
            C.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            C.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            C.MAV_CMD_DO_SET_MODE: self._set_mode,
            C.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            C.MAV_CMD_NAV_LAND: lambda schedule, p, t_us: (self.ap.land_now(), None),
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda schedule, p, t_us: (self.ap.return_to_launch(), None),
            C.MAV_CMD_DO_REPOSITION: self._reposition,
            C.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            C.MAV_CMD_MISSION_START: self._mission_start,
        }

    def execute(self, schedule: StreamSchedule, command: int, p: tuple, t_us: int) -> Result:
        """Run one command (its seven parameters p) for the link whose streams are `schedule`."""
        handler = self._handlers.get(command)
        if handler is None:
            return CommandOutcome(UNSUPPORTED, f"command {command} not supported"), None
        return handler(schedule, p, t_us)

    def _invalid(self, reason: str) -> Result:
        self._count_invalid()
        return CommandOutcome(DENIED, reason), None

    def _request_message(self, msg_id: float) -> Result:
        reply = self._one_shot(msg_id)
        if reply is None:
            return self._invalid(f"cannot send message {msg_id!r}")
        return CommandOutcome(ACCEPTED), reply

    def _one_shot(self, msg_id: float):
        """The message MAV_CMD_REQUEST_MESSAGE asks for, or None if we cannot send it."""
        if not math.isfinite(msg_id) or msg_id != int(msg_id):
            return None
        msg_id = int(msg_id)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return streams.autopilot_version(self.sys_id)
        if msg_id == streams.MSG_ID_PROTOCOL_VERSION:
            return streams.protocol_version()
        if msg_id == C.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self._mission_current()
        encoder = streams.STREAMS.get(msg_id)
        return None if encoder is None else encoder(self._snapshot())

    def _set_message_interval(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])) or p[0] not in streams.STREAMS:
            return self._invalid(f"no stream for message {p[0]:g}")
        schedule.set_interval(int(p[0]), p[1], t_us)
        return CommandOutcome(ACCEPTED), None

    def _arm_disarm(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        force = p[1] == FORCE_MAGIC
        if p[0] == 1.0:
            return self.ap.arm(force), None
        if p[0] == 0.0:
            return self.ap.disarm(force), None
        return self._invalid(f"arm value {p[0]:g}")

    def _set_mode(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        if not all(math.isfinite(x) for x in p[:3]):
            return self._invalid("mode not finite")
        if not int(p[0]) & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._invalid("only PX4 custom modes are supported")
        mode = modes.decode_custom_mode(p[1], p[2])
        if mode is None:
            return self._invalid(f"mode {p[1]:g}.{p[2]:g}")
        return self.ap.set_mode(mode), None

    def _takeoff(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        """param7 AMSL (NaN: MIS_TAKEOFF_ALT); the autopilot raises it to MIS_TAKEOFF_ALT. The
        position (params 5, 6) is not used: a multicopter takes off where it is."""
        alt_amsl = p[6]
        if math.isnan(alt_amsl):
            return self.ap.takeoff(None), None
        above_home = alt_amsl - self.frame.home_alt_amsl_m
        if not (math.isfinite(above_home) and above_home <= MAX_ALTITUDE_M):
            return self._invalid(f"takeoff altitude {above_home:g} m above home")
        return self.ap.takeoff(above_home), None

    def _reposition(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        """DO_REPOSITION (QGroundControl's "Go to location", pause, change altitude): param1
        ground speed (< 0 or NaN: unchanged), param4 yaw [deg] (NaN: kept), params 5-7
        latitude, longitude [deg], altitude AMSL (NaN: where the vehicle is)."""
        speed, yaw_deg, lat, lon, alt = p[0], p[3], p[4], p[5], p[6]
        if any(math.isinf(v) for v in (speed, yaw_deg, lat, lon, alt)) or math.isnan(lat) != math.isnan(lon):
            return self._invalid("reposition target")
        north = east = down = None
        if not math.isnan(lat):
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                return self._invalid("reposition latitude/longitude")
            north, east, _ = self.frame.to_local(lat, lon, self.frame.home_alt_amsl_m)
            if math.hypot(north, east) > MAX_DISTANCE_M:
                return self._invalid("reposition too far")
        if not math.isnan(alt):
            if alt - self.frame.home_alt_amsl_m > MAX_ALTITUDE_M:
                return self._invalid("reposition altitude")
            down = self.frame.to_local(self.frame.reference.lat_deg, self.frame.reference.lon_deg, alt)[2]
        yaw = None if math.isnan(yaw_deg) else math.radians(yaw_deg)
        ground_speed = speed if math.isfinite(speed) and speed > 0 else None
        return self.ap.reposition((north, east, down), yaw, ground_speed), None

    def _change_speed(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        """DO_CHANGE_SPEED: param1 speed type (0 air, 1 ground: horizontal here; 2, 3 climb and
        descent: accepted, not used), param2 speed [m/s] (-1: unchanged, -2: the default)."""
        kind, speed = p[0], p[1]
        if not (math.isfinite(kind) and math.isfinite(speed)) or speed > 50.0 or (speed < 0 and speed not in (-1, -2)):
            return self._invalid("speed")
        if kind in (0.0, 1.0) and speed != -1:
            return self.ap.change_speed(None if speed == -2 else speed), None
        return CommandOutcome(ACCEPTED), None

    def _mission_start(self, schedule: StreamSchedule, p: tuple, t_us: int) -> Result:
        """MISSION_START: AUTO.MISSION from item param1 (if finite and in the mission)."""
        if math.isfinite(p[0]) and p[0] == int(p[0]) and 0 < p[0] < len(self.ap.mission):
            self.ap.set_mission_current(int(p[0]))
        return self.ap.set_mode(modes.AUTO_MISSION), None
