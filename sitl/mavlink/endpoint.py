"""One vehicle's MAVLink presence: its two links, the protocols it answers, its streams.

Inbound: every datagram is decoded (`DatagramDecoder`), every message validated
(`inbound`), counted when rejected, and only then handed to the autopilot, the
parameter table or the stream schedule. Outbound: periodic streams by schedule,
replies (COMMAND_ACK, PARAM_VALUE, TIMESYNC, MISSION_COUNT), STATUSTEXT.

Lockstep bookkeeping also lives here (see `sitl.runtime.pacing`): the newest
time stamp sent on the onboard link, and per companion the newest stamp its
setpoints have answered.
"""

from __future__ import annotations

import math
import struct
import sys
import time
import traceback
from collections import Counter
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot import modes
from sitl.autopilot.autopilot import ACCEPTED, DENIED, Autopilot, CommandOutcome
from sitl.autopilot.params import Parameters, ParamType
from sitl.mavlink import inbound, streams
from sitl.mavlink.decoder import DatagramDecoder
from sitl.mavlink.inbound import Rejected, Rejection
from sitl.mavlink.link import Address, UdpLink
from sitl.mavlink.rates import LinkKind, StreamSchedule
from sitl.mavlink.snapshot import LinkErrors, VehicleSnapshot

UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196
STATUSTEXT_CHUNK = 50
MIN_TAKEOFF_M, MAX_TAKEOFF_M = 0.5, 1000.0  # NAV_TAKEOFF altitude above home

_INT_PARAM_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_UINT32, mavlink.MAV_PARAM_TYPE_INT32,
}


def int_to_bytewise_float(value: int) -> float:
    """PX4's bytewise parameter encoding: the int32's bytes read as a float32."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def bytewise_float_to_int(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


class VehicleLink:
    """A link with its schedule, decoder and MAVLink sequence counter."""

    def __init__(self, kind: LinkKind, udp: UdpLink, sys_id: int):
        self.kind = kind
        self.udp = udp
        self.schedule = StreamSchedule(kind)
        self.decoder = DatagramDecoder()
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=inbound.AUTOPILOT_COMPONENT)
        self.last_stamp_ms = -1  # newest time_boot_ms of stamped telemetry sent

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.udp.queue(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256


class VehicleEndpoint:
    def __init__(
        self,
        sys_id: int,
        autopilot: Autopilot,
        onboard: UdpLink,
        gcs: UdpLink,
        home_alt_amsl_m: float,
        snapshot_fn: Callable[[], VehicleSnapshot],
        lockstep: bool = False,
    ):
        self.sys_id = sys_id
        self._snapshot_fn = snapshot_fn
        self.ap = autopilot
        self.params: Parameters = autopilot.params
        self.links = (VehicleLink(LinkKind.ONBOARD, onboard, sys_id), VehicleLink(LinkKind.GCS, gcs, sys_id))
        self.onboard = self.links[0]
        self.home_alt_amsl_m = home_alt_amsl_m
        self.lockstep = lockstep
        self.lockstep_peers: dict[Address, int] = {}  # companion -> newest time_boot_ms answered
        self.errors = Counter()  # by Rejection value, plus "malformed"
        self.ignored = Counter()  # valid messages this autopilot does not act on, by name
        self._text_id = 0
        self._beacon_mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=inbound.AUTOPILOT_COMPONENT)
        # telemetry -> setpoint latency: wall time each stamp left, and the answers' delays
        self._stamp_sent_s: dict[int, float] = {}
        self.answer_latency_s: list[float] = []
        self.arm: tuple[int, Callable[[tuple[float, ...]], None]] | None = None  # (joints, command) if it has one

    # ----------------------------------------------------------------- inbound
    def link_errors(self) -> LinkErrors:
        e = self.errors
        return LinkErrors(e["malformed"], e["wrong_target"], e["invalid_value"], e["unsupported"])

    def handle(self, link: VehicleLink, data: bytes, addr: Address, t_us: int) -> None:
        msgs, malformed, unknown = link.decoder.decode(data)
        self.errors["malformed"] += malformed
        self.errors["unsupported"] += unknown
        if msgs:
            link.udp.learn(addr)
        for m in msgs:
            try:
                self._dispatch(link, m, addr, t_us)
            except Exception:  # noqa: BLE001 - a bug here must not take the vehicle down
                self.errors["internal"] += 1
                if self.errors["internal"] <= 3:
                    traceback.print_exc(file=sys.stderr)

    def _reject(self, r: Rejected) -> None:
        self.errors[r.why.value] += 1

    def _dispatch(self, link: VehicleLink, m, addr: Address, t_us: int) -> None:
        mid = m.get_msgId()
        if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return
        handler = self._HANDLERS.get(mid)
        if handler is None:
            self.ignored[m.get_type()] += 1
            return
        handler(self, link, m, addr, t_us)

    def _on_set_attitude_target(self, link, m, addr, t_us):
        sp = inbound.set_attitude_target(m, self.sys_id)
        if isinstance(sp, Rejected):
            return self._reject(sp)
        self.ap.offboard_setpoint(sp)
        self._answered(link, addr, m.time_boot_ms)

    def _on_set_actuator_control_target(self, link, m, addr, t_us):
        if self.arm is None:
            self.ignored[m.get_type()] += 1
            return
        joints = inbound.set_actuator_control_target(m, self.sys_id, self.arm[0])
        if isinstance(joints, Rejected):
            return self._reject(joints)
        self.arm[1](joints)

    def _forward_to_gcs(self, link, m) -> None:
        """A companion's DEBUG_VECT / NAMED_VALUE_FLOAT on to the ground station, unchanged (its
        own system id), as PX4 forwards between its MAVLink instances (MAV_x_FORWARD)."""
        if link is self.onboard:
            self.links[1].udp.queue(m.get_msgbuf())

    def _on_debug_vect(self, link, m, addr, t_us):
        r = inbound.cog_vector(m)
        if isinstance(r, Rejected):
            return self._reject(r)
        if r is not None:
            self.ap.set_cog(r, t_us)
        self._forward_to_gcs(link, m)

    def _on_named_value_float(self, link, m, addr, t_us):
        if math.isfinite(m.value):
            self._forward_to_gcs(link, m)
        else:
            self.errors["invalid_value"] += 1

    def _on_set_position_target(self, link, m, addr, t_us):
        sp = inbound.set_position_target_local_ned(m, self.sys_id, self.ap.yaw_rad)
        if isinstance(sp, Rejected):
            return self._reject(sp)
        self.ap.offboard_setpoint(sp)
        self._answered(link, addr, m.time_boot_ms)

    def _answered(self, link: VehicleLink, addr: Address, time_boot_ms: int) -> None:
        """A setpoint stamped with a telemetry time: measure the answer's latency; in lockstep,
        one stamped with the newest telemetry time makes its sender a lockstep peer."""
        if link is not self.onboard:
            return
        sent = self._stamp_sent_s.pop(time_boot_ms, None)
        if sent is not None:
            self.answer_latency_s.append(time.perf_counter() - sent)
        if not self.lockstep:
            return
        answered = self.lockstep_peers.get(addr)
        if answered is None:
            if time_boot_ms == link.last_stamp_ms:
                self.lockstep_peers[addr] = time_boot_ms
        elif time_boot_ms > answered:
            self.lockstep_peers[addr] = time_boot_ms

    def lockstep_pending(self) -> list[Address]:
        """Lockstep companions that have not yet answered the newest stamped telemetry."""
        stamp = self.onboard.last_stamp_ms
        return [addr for addr, answered in self.lockstep_peers.items() if answered < stamp]

    def _on_command(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "command"))
        if m.get_msgId() == mavlink.MAVLINK_MSG_ID_COMMAND_INT:
            p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        else:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        outcome, reply = self._execute(link, m.command, p, t_us)
        if outcome.result == UNSUPPORTED:
            self.errors["unsupported"] += 1
        link.send(mavlink.MAVLink_command_ack_message(m.command, outcome.result, 0, 0, m.get_srcSystem(), m.get_srcComponent()))
        if reply is not None:
            link.send(reply)

    def _execute(self, link: VehicleLink, command: int, p: tuple, t_us: int) -> tuple[CommandOutcome, object]:
        """Run one command; returns its outcome and an optional message to send after the ACK."""
        C = mavlink
        if command in (C.MAV_CMD_REQUEST_MESSAGE, C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                       C.MAV_CMD_REQUEST_PROTOCOL_VERSION, C.MAV_CMD_GET_HOME_POSITION):
            msg_id = {
                C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                C.MAV_CMD_REQUEST_PROTOCOL_VERSION: streams.MSG_ID_PROTOCOL_VERSION,
                C.MAV_CMD_GET_HOME_POSITION: C.MAVLINK_MSG_ID_HOME_POSITION,
            }.get(command, p[0])
            reply = self._one_shot(msg_id)
            if reply is None:
                return self._invalid(f"cannot send message {p[0]!r}"), None
            return CommandOutcome(ACCEPTED), reply
        # unused parameters may be NaN (MAVSDK sends them so); each command checks what it reads
        if command == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])) or p[0] not in streams.STREAMS:
                return self._invalid(f"no stream for message {p[0]:g}"), None
            link.schedule.set_interval(int(p[0]), p[1], t_us)
            return CommandOutcome(ACCEPTED), None
        if command == C.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == FORCE_MAGIC
            if p[0] == 1.0:
                return self.ap.arm(force), None
            if p[0] == 0.0:
                return self.ap.disarm(force), None
            return self._invalid(f"arm value {p[0]:g}"), None
        if command == C.MAV_CMD_DO_SET_MODE:
            if not all(math.isfinite(x) for x in p[:3]):
                return self._invalid("mode not finite"), None
            if not int(p[0]) & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return self._invalid("only PX4 custom modes are supported"), None
            mode = modes.decode_custom_mode(p[1], p[2])
            if mode is None:
                return self._invalid(f"mode {p[1]:g}.{p[2]:g}"), None
            return self.ap.set_mode(mode), None
        if command == C.MAV_CMD_NAV_TAKEOFF:
            alt_amsl = p[6]
            if math.isnan(alt_amsl):
                return self.ap.takeoff(None), None
            above_home = alt_amsl - self.home_alt_amsl_m
            if not MIN_TAKEOFF_M <= above_home <= MAX_TAKEOFF_M:  # also false for inf
                return self._invalid(f"takeoff altitude {above_home:g} m above home"), None
            return self.ap.takeoff(above_home), None
        if command == C.MAV_CMD_NAV_LAND:
            return self.ap.land_now(), None
        if command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.ap.return_to_launch(), None
        return CommandOutcome(UNSUPPORTED, f"command {command} not supported"), None

    def _invalid(self, reason: str) -> CommandOutcome:
        self.errors[Rejection.INVALID_VALUE.value] += 1
        return CommandOutcome(DENIED, reason)

    def _one_shot(self, msg_id: float):
        """The message MAV_CMD_REQUEST_MESSAGE asks for, or None if we cannot send it."""
        if not math.isfinite(msg_id) or msg_id != int(msg_id):
            return None
        msg_id = int(msg_id)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return streams.autopilot_version(self.sys_id)
        if msg_id == streams.MSG_ID_PROTOCOL_VERSION:
            return streams.protocol_version()
        encoder = streams.STREAMS.get(msg_id)
        return None if encoder is None else encoder(self._snapshot_fn())

    # ---------------------------------------------------------------- params
    def _param_value(self, name: str) -> mavlink.MAVLink_message:
        spec = self.params.spec(name)
        value = self.params[name]
        wire = int_to_bytewise_float(value) if spec.kind == ParamType.INT32 else float(value)
        return mavlink.MAVLink_param_value_message(
            name.encode(), wire, int(spec.kind), len(self.params), self.params.index(name)
        )

    def _on_param_request_list(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "param list"))
        for name in self.params.names:
            link.send(self._param_value(name))

    def _on_param_request_read(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "param read"))
        if m.param_index >= 0:
            if m.param_index >= len(self.params):
                return self._reject(Rejected(Rejection.INVALID_VALUE, "param index"))
            name = self.params.names[m.param_index]
        else:
            name = _param_name(m.param_id)
            if self.params.spec(name) is None:
                return self._reject(Rejected(Rejection.INVALID_VALUE, f"unknown param {name}"))
        link.send(self._param_value(name))

    def _on_param_set(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "param set"))
        name = _param_name(m.param_id)
        if self.params.spec(name) is None:
            self._reject(Rejected(Rejection.INVALID_VALUE, f"unknown param {name}"))
            return self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Unknown parameter {name}")
        value = bytewise_float_to_int(m.param_value) if m.param_type in _INT_PARAM_TYPES else m.param_value
        refusal = self.params.set(name, value)
        if refusal is not None:
            self._reject(Rejected(Rejection.INVALID_VALUE, refusal))
            self._statustext(mavlink.MAV_SEVERITY_WARNING, refusal)
        # PX4 answers with the (possibly unchanged) value on every link
        for lk in self.links:
            lk.send(self._param_value(name))

    # --------------------------------------------------------------- others
    def _on_timesync(self, link, m, addr, t_us):
        if m.tc1 == 0:
            link.send(mavlink.MAVLink_timesync_message(t_us * 1000, m.ts1))

    def _on_ping(self, link, m, addr, t_us):
        if m.target_system == 0 and m.target_component == 0:  # a request: answer as PX4 does
            link.send(mavlink.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))

    def _on_mission_request_list(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "mission"))
        link.send(mavlink.MAVLink_mission_count_message(m.get_srcSystem(), m.get_srcComponent(), 0, m.mission_type))

    _HANDLERS: dict[int, Callable] = {
        mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: _on_set_attitude_target,
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: _on_set_position_target,
        mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _on_set_actuator_control_target,
        mavlink.MAVLINK_MSG_ID_DEBUG_VECT: _on_debug_vect,
        mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: _on_named_value_float,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG: _on_command,
        mavlink.MAVLINK_MSG_ID_COMMAND_INT: _on_command,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _on_param_request_list,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _on_param_request_read,
        mavlink.MAVLINK_MSG_ID_PARAM_SET: _on_param_set,
        mavlink.MAVLINK_MSG_ID_TIMESYNC: _on_timesync,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: _on_mission_request_list,
        mavlink.MAVLINK_MSG_ID_PING: _on_ping,
    }

    # ---------------------------------------------------------------- outbound
    def _statustext(self, severity: int, text: str) -> None:
        raw = text.encode("utf-8", "replace")
        chunks = [raw[i : i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)] or [b""]
        text_id = 0
        if len(chunks) > 1:  # MAVLink 2 chunked STATUSTEXT: a shared non-zero id
            self._text_id = self._text_id % 65535 + 1
            text_id = self._text_id
        for seq, chunk in enumerate(chunks):
            for lk in self.links:
                lk.send(mavlink.MAVLink_statustext_message(severity, chunk, text_id, seq))

    def send_beacon(self) -> None:
        """HEARTBEAT on both links plus stamped ATTITUDE and LOCAL_POSITION_NED on the onboard link.

        Sent while lockstep waits for a companion, so that one can join by
        answering the stamp; simulated time does not move meanwhile.
        """
        snapshot = self._snapshot_fn()
        self.onboard.send(streams.heartbeat(snapshot))
        # on the GCS link from a sequence counter of its own, so that the regular stream (and a
        # lockstep run's .tlog) is the same however long the wait lasted
        gcs = self.links[1]
        gcs.udp.queue(streams.heartbeat(snapshot).pack(self._beacon_mav))
        self._beacon_mav.seq = (self._beacon_mav.seq + 1) % 256
        self.onboard.send(streams.attitude(snapshot))
        self.onboard.send(streams.local_position_ned(snapshot))
        self.onboard.last_stamp_ms = snapshot.time_boot_ms
        self._flush()

    def send_periodic(self, t_us: int) -> None:
        """Send what is due this period, the autopilot's STATUSTEXTs, and flush both links."""
        snapshot = None
        for lk in self.links:
            due = lk.schedule.due(t_us)
            if not due:
                continue
            if snapshot is None:
                snapshot = self._snapshot_fn()
            for mid in due:
                lk.send(streams.STREAMS[mid](snapshot))
                if mid in streams.STAMPED:
                    lk.last_stamp_ms = snapshot.time_boot_ms
        if self.lockstep and self.onboard.last_stamp_ms != t_us // 1000:
            # every period carries a stamp on the onboard link, so every period is answered
            # (and waited for) whatever streams the companion has chosen
            self.onboard.send(streams.system_time(t_us))
            self.onboard.last_stamp_ms = t_us // 1000
        self._flush()
        stamp = self.onboard.last_stamp_ms
        if stamp == t_us // 1000:
            self._stamp_sent_s[stamp] = time.perf_counter()
            if len(self._stamp_sent_s) > 64:
                self._stamp_sent_s.pop(next(iter(self._stamp_sent_s)))

    def _flush(self) -> None:
        """Send the autopilot's queued STATUSTEXTs, then everything queued on both links."""
        for severity, text in self.ap.messages:
            self._statustext(severity, text)
        self.ap.messages.clear()
        for lk in self.links:
            lk.udp.flush()


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]
