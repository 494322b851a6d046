"""The MAVLink mission protocol of one vehicle: missions, geofence and rally points.

As PX4 v1.16 answers it (measured, `tests/conformance`):

* Upload: MISSION_COUNT -> MISSION_REQUEST_INT for each item in turn (re-sent every
  0.25 s, up to 5 times, then "Operation timeout") -> MISSION_ACK. count 0 is an empty
  upload, ACCEPTED at once. An item whose command this autopilot does not fly, or whose
  frame it does not read, ends the upload with MAV_MISSION_UNSUPPORTED(_FRAME); the
  mission held before stays.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT -> MISSION_ITEM_INT;
  the legacy MISSION_REQUEST gets MISSION_ACK MAV_MISSION_ERROR, as PX4 (which no longer
  sends float items).
* MISSION_CLEAR_ALL -> MISSION_ACK ACCEPTED; MISSION_SET_CURRENT -> MISSION_CURRENT.
* One transfer at a time; a partner that starts another while one runs is told
  MAV_MISSION_DENIED.

Items are kept as uploaded (what a download returns). A mission (type 0) goes to the
autopilot as `MissionItem`s in the vehicle's local frame; fence and rally items are
stored and returned, not enforced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.mission import FLOWN, ItemKind, MissionItem
from sitl.geo import LocalFrame
from sitl.mavlink import streams
from sitl.mavlink.inbound import AUTOPILOT_COMPONENT, Rejected, Rejection

M = mavlink
MISSION, FENCE, RALLY, ALL = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY,
                              M.MAV_MISSION_TYPE_ALL)
RETRY_US = 250_000
MAX_RETRIES = 5
MAX_ITEMS = 500
_AMSL_FRAMES = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
_RELATIVE_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def targets_mission_manager(m, sys_id: int) -> bool:
    """PX4's CHECK_SYSID_COMPID_MISSION: this system, the autopilot, the mission planner or all."""
    return m.target_system in (0, sys_id) and m.target_component in (
        0, AUTOPILOT_COMPONENT, M.MAV_COMP_ID_MISSIONPLANNER)


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    link: object  # the link it came on, where the requests go
    items: list
    requested_us: int
    retries: int = 0


def to_mission_item(m, frame: LocalFrame) -> MissionItem | int:
    """A MISSION_ITEM_INT in the vehicle's local frame, or the MAV_MISSION_RESULT refusing it."""
    if m.command not in FLOWN:
        return M.MAV_MISSION_UNSUPPORTED
    kind = ItemKind(m.command)
    # NaN in params 1-4 means "the default" (MAVSDK sends them so); infinities are refused
    if any(math.isinf(v) for v in (m.param1, m.param2, m.param3, m.param4)):
        return M.MAV_MISSION_INVALID_PARAM1
    hold_s = m.param1 if math.isfinite(m.param1) else 0.0
    accept_m = m.param2 if math.isfinite(m.param2) else 0.0
    if kind == ItemKind.CHANGE_SPEED:
        return MissionItem(kind, speed_m_s=float(m.param2) if math.isfinite(m.param2) else -1.0)
    if kind == ItemKind.RETURN_TO_LAUNCH:
        return MissionItem(kind)
    if m.frame not in _AMSL_FRAMES + _RELATIVE_FRAMES:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    if not math.isfinite(m.z):
        return M.MAV_MISSION_INVALID_PARAM7
    lat, lon = m.x * 1e-7, m.y * 1e-7  # MISSION_ITEM_INT: degE7 whatever the frame (MAVSDK sends frame 3)
    alt_amsl = m.z + (frame.home_alt_amsl_m if m.frame in _RELATIVE_FRAMES else 0.0)
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return M.MAV_MISSION_INVALID_PARAM5_X
    n, e, d = frame.to_local(lat, lon, alt_amsl)
    here = lat == 0.0 and lon == 0.0  # takeoff and land items without a position: where the vehicle is
    position = (None, None, d) if here else (n, e, d)
    if kind == ItemKind.LAND:
        position = (position[0], position[1], None)
    yaw = math.radians(m.param4) if math.isfinite(m.param4) and kind == ItemKind.WAYPOINT else None
    return MissionItem(kind, position, hold_s=max(0.0, hold_s) if kind == ItemKind.WAYPOINT else 0.0,
                       acceptance_m=max(0.0, accept_m) if kind == ItemKind.WAYPOINT else 0.0, yaw_rad=yaw)


class MissionProtocol:
    """send(msg) answers on the link a message came from; reject(Rejected) counts a refusal;
    say(severity, text) sends a STATUSTEXT."""

    def __init__(self, sys_id: int, ap: Autopilot, frame: LocalFrame, reject: Callable[[Rejected], None],
                 say: Callable[[int, str], None]):
        self.sys_id = sys_id
        self.ap = ap
        self.frame = frame
        self._reject = reject
        self._say = say
        self.stored: dict[int, list] = {MISSION: [], FENCE: [], RALLY: []}
        self._upload: _Upload | None = None

    def _for_us(self, m) -> bool:
        if targets_mission_manager(m, self.sys_id):
            return True
        self._reject(Rejected(Rejection.WRONG_TARGET, m.get_type()))
        return False

    @staticmethod
    def _ack(link, m, result: int, mission_type: int) -> None:
        link.send(M.MAVLink_mission_ack_message(m.get_srcSystem(), m.get_srcComponent(), result, mission_type))

    # ------------------------------------------------------------------ upload
    def count(self, link, m, t_us: int) -> None:
        if not self._for_us(m):
            return
        if m.mission_type not in self.stored:
            return self._ack(link, m, M.MAV_MISSION_UNSUPPORTED, m.mission_type)
        partner = (m.get_srcSystem(), m.get_srcComponent())
        if self._upload is not None and self._upload.partner != partner:
            return self._ack(link, m, M.MAV_MISSION_DENIED, m.mission_type)
        if m.count > MAX_ITEMS:
            return self._ack(link, m, M.MAV_MISSION_NO_SPACE, m.mission_type)
        if m.count == 0:
            self._upload = None
            self._store(m.mission_type, [])
            return self._ack(link, m, M.MAV_MISSION_ACCEPTED, m.mission_type)
        self._upload = _Upload(m.mission_type, m.count, partner, link, [], t_us)
        self._request(link)

    def _request(self, link) -> None:
        up = self._upload
        link.send(M.MAVLink_mission_request_int_message(*up.partner, len(up.items), up.mission_type))

    def item_int(self, link, m, t_us: int) -> None:
        if not self._for_us(m):
            return
        up = self._upload
        if up is None or m.mission_type != up.mission_type:
            return self._ack(link, m, M.MAV_MISSION_ERROR, m.mission_type)
        if m.seq != len(up.items):  # a repeat or out of order: ask again for the one expected
            up.requested_us, up.retries = t_us, 0
            return self._request(link)
        up.items.append(m)
        up.requested_us, up.retries = t_us, 0
        if len(up.items) < up.count:
            return self._request(link)
        self._upload = None
        result = self._store(up.mission_type, up.items)
        self._ack(link, m, result, up.mission_type)

    def _store(self, mission_type: int, items: list) -> int:
        """Keep an uploaded list (a mission also goes to the autopilot); the MAV_MISSION_RESULT."""
        if mission_type == MISSION:
            converted = []
            for it in items:
                flown = to_mission_item(it, self.frame)
                if isinstance(flown, int):
                    why = M.enums["MAV_MISSION_RESULT"][flown].name.removeprefix("MAV_MISSION_")
                    self._say(M.MAV_SEVERITY_CRITICAL, f"Mission rejected: item {it.seq} (command {it.command}): {why}")
                    return flown
                converted.append(flown)
            self.ap.load_mission(tuple(converted))
        self.stored[mission_type] = list(items)
        return M.MAV_MISSION_ACCEPTED

    def tick(self, t_us: int) -> None:
        """Re-request an item that has not come (simulated time), and give up after MAX_RETRIES."""
        up = self._upload
        if up is None or t_us - up.requested_us < RETRY_US:
            return
        if up.retries >= MAX_RETRIES:
            self._upload = None
            self._say(M.MAV_SEVERITY_WARNING, "Operation timeout")
            return
        up.retries += 1
        up.requested_us = t_us
        self._request(up.link)

    # ---------------------------------------------------------------- download
    def request_list(self, link, m) -> None:
        if not self._for_us(m):
            return
        if m.mission_type not in self.stored:
            return self._ack(link, m, M.MAV_MISSION_UNSUPPORTED, m.mission_type)
        link.send(M.MAVLink_mission_count_message(m.get_srcSystem(), m.get_srcComponent(),
                                                  len(self.stored[m.mission_type]), m.mission_type))

    def request_int(self, link, m) -> None:
        if not self._for_us(m):
            return
        items = self.stored.get(m.mission_type)
        if items is None or not 0 <= m.seq < len(items):
            self._reject(Rejected(Rejection.INVALID_VALUE, f"mission item {m.seq}"))
            return self._ack(link, m, M.MAV_MISSION_INVALID_SEQUENCE, m.mission_type)
        it = items[m.seq]
        current = int(m.mission_type == MISSION and m.seq == self.ap.mission_seq)
        link.send(M.MAVLink_mission_item_int_message(
            m.get_srcSystem(), m.get_srcComponent(), m.seq, it.frame, it.command, current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, m.mission_type))

    def request_float(self, link, m) -> None:
        """The legacy MISSION_REQUEST: refused, as PX4 v1.16 does."""
        if self._for_us(m):
            self._ack(link, m, M.MAV_MISSION_ERROR, m.mission_type)

    # ------------------------------------------------------------------ others
    def clear_all(self, link, m) -> None:
        if not self._for_us(m):
            return
        for mission_type in (self.stored if m.mission_type == ALL else (m.mission_type,)):
            if mission_type in self.stored:
                self._store(mission_type, [])
        self._ack(link, m, M.MAV_MISSION_ACCEPTED, m.mission_type)

    def set_current(self, link, m) -> None:
        if not self._for_us(m):
            return
        if not self.ap.set_mission_current(m.seq):
            self._reject(Rejected(Rejection.INVALID_VALUE, f"mission item {m.seq}"))
            self._say(M.MAV_SEVERITY_WARNING, f"WPM: MISSION_SET_CURRENT seq {m.seq} out of bounds")
            return
        link.send(self.current())

    def current(self) -> mavlink.MAVLink_message:
        return streams.mission_current(self.ap.mission_seq, len(self.ap.mission))
