"""One vehicle's MAVLink presence: its two links, the protocols it answers, its streams.

Inbound: every datagram is decoded (`DatagramDecoder`), every message validated
(`inbound`), counted when rejected, and only then handed to the autopilot, the
parameter table or the stream schedule. Outbound: periodic streams by schedule,
replies (COMMAND_ACK, PARAM_VALUE, TIMESYNC, MISSION_COUNT), STATUSTEXT.

Commands are in `sitl.mavlink.commands`, the parameter protocol in
`sitl.mavlink.param_protocol`, the mission protocol in `sitl.mavlink.mission_protocol`,
FTP in `sitl.mavlink.ftp`, MAVLink 2 signing in `sitl.mavlink.signing` (a vehicle with a key
signs what it sends and refuses what is not signed with it, before anything else looks at it;
SETUP_SIGNING on the onboard link sets or clears the key while disarmed), the answers to stamped telemetry (lockstep peers,
latency) in `sitl.mavlink.lockstep`; the newest stamp sent on each link is here.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections import Counter
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.params import Parameters
from sitl.geo import LocalFrame
from sitl.mavlink import compiled_streams, ftp, inbound, streams, wire
from sitl.mavlink.commands import UNSUPPORTED, Commands
from sitl.mavlink.decoder import DatagramDecoder
from sitl.mavlink.impairment import Impairment
from sitl.mavlink.inbound import Rejected, Rejection
from sitl.mavlink.link import Address, UdpLink
from sitl.mavlink.lockstep import Answers
from sitl.mavlink.mission_protocol import MissionProtocol
from sitl.mavlink.param_protocol import ParameterProtocol
from sitl.mavlink.rates import LinkKind, StreamSchedule
from sitl.mavlink.serial_link import SerialLink
from sitl.mavlink.signing import Signer, SigningKey, Verifier
from sitl.mavlink.snapshot import LinkErrors, VehicleSnapshot

NO_LINK_ERRORS = LinkErrors()

Transport = UdpLink | SerialLink  # what a vehicle's onboard link runs on
STAMPED_SETPOINTS = (mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED)
STATUSTEXT_CHUNK = 50
SYS_STATUS_COUNTER_MAX = 65535  # SYS_STATUS errors_comm / errors_count1-4 are uint16


class VehicleLink:
    """A link with its schedule, decoder and MAVLink sequence counter."""

    def __init__(self, kind: LinkKind, transport: Transport, sys_id: int, phase_us: int = 0):
        self.kind = kind
        self.transport = transport
        self.schedule = StreamSchedule(kind, phase_us)
        self.decoder = DatagramDecoder()
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=inbound.AUTOPILOT_COMPONENT)
        self.last_stamp_ms = -1  # newest time_boot_ms of stamped telemetry sent
        self.arrived_s = 0.0  # when the datagram being handled arrived [Unix s] (`VehicleEndpoint.handle`)
        # what the network does to what arrives ([network.impairment]): (messages, sender), held
        self.inbound: Impairment[tuple[list, Address]] | None = None

    def _frame(self, msg: mavlink.MAVLink_message) -> bytes:
        mav = self.mav
        frame = wire.pack(msg, mav.seq, mav.srcSystem, mav.srcComponent)
        mav.seq = (mav.seq + 1) % 256
        return frame

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.transport.queue(self._frame(msg))

    def send_to(self, addr: Address, msg: mavlink.MAVLink_message) -> None:
        """To the peer at addr only (the link's other peers do not see it)."""
        self.transport.send_to(self._frame(msg), addr)


def _mission(handler_name: str, timed: bool = False) -> Callable:
    """A dispatch-table entry that hands a mission-protocol message to `MissionProtocol`."""
    def handle(ep, link, m, addr, t_us):
        handler = getattr(ep.mission_protocol, handler_name)
        handler(link, m, t_us) if timed else handler(link, m)
    return handle


def _send_plan(due: tuple[int, ...]) -> tuple[tuple, bool]:
    """How `VehicleEndpoint._send_due` sends these streams, in this order: the parts (a stream
    id: its Python encoder; a tuple of slots: compiled streams due one after another, encoded in
    one call), and whether any carries a stamp."""
    parts: list = []
    for mid in due:
        slot = compiled_streams.SLOT.get(mid)
        if slot is None:
            parts.append(mid)
        elif parts and type(parts[-1]) is tuple:
            parts[-1] += (slot,)
        else:
            parts.append((slot,))
    return tuple(parts), any(mid in streams.STAMPED for mid in due)


class VehicleEndpoint:
    def __init__(
        self,
        sys_id: int,
        autopilot: Autopilot,
        onboard: Transport,
        gcs: UdpLink,
        frame: LocalFrame,
        snapshot_fn: Callable[[], VehicleSnapshot],
        lockstep: bool = False,
        gcs_phase_us: int = 0,
    ):
        """gcs_phase_us: when the GCS link's streams start (`Fleet`: each vehicle one control
        period after the one before, as PX4 instances booted apart are out of phase; in phase,
        every vehicle's 50 Hz streams fell in the same period, a burst that delayed the answers
        read after it)."""
        self.sys_id = sys_id
        self._snapshot_fn = snapshot_fn
        self.ap = autopilot
        self.params: Parameters = autopilot.params
        self.links = (VehicleLink(LinkKind.ONBOARD, onboard, sys_id),
                      VehicleLink(LinkKind.GCS, gcs, sys_id, gcs_phase_us))
        self.onboard = self.links[0]
        self.lockstep = lockstep
        self.answers = Answers(lockstep)
        self.errors = Counter()  # by Rejection value, plus "malformed"
        self.ignored = Counter()  # valid messages this autopilot does not act on, by name
        self._text_id = 0
        self._beacon_mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=inbound.AUTOPILOT_COMPONENT)
        self.param_protocol = ParameterProtocol(sys_id, self.params, self._reject, self._statustext)
        self.mission_protocol = MissionProtocol(sys_id, autopilot, frame, self._reject, self._statustext)
        self.commands = Commands(sys_id, autopilot, frame, snapshot_fn, self.mission_protocol.current,
                                 lambda: self.errors.update((Rejection.INVALID_VALUE.value,)))
        self.verifier: Verifier | None = None  # MAVLink 2 signing: None while the vehicle has no key
        self.signing = Counter()  # accepted, and refused by why (`Verifier`), over the run
        self._saturation_said = False  # the STATUSTEXT that SYS_STATUS's error counters saturate
        self.arm: tuple[int, Callable[[tuple[float, ...]], None]] | None = None  # (joints, command) if it has one
        # a cable-driven arm's motors: (their torque limits, command), if it has one
        self.arm_motors: tuple[tuple[float, ...], Callable[[tuple[float, ...]], None]] | None = None
        self._snapshot: VehicleSnapshot | None = None  # this period's, while its telemetry is sent
        self._row_of: VehicleSnapshot | None = None  # the snapshot `_row` is of
        self._row = None  # what the compiled encoders read of it (`compiled_streams.snapshot_row`)
        self._frames = compiled_streams.FrameWriter()
        self._plans: dict[tuple[int, ...], tuple[tuple, bool]] = {}  # `_send_plan`'s, by the streams due
        self._for_gcs: list[mavlink.MAVLink_message] = []  # sent on the onboard link, due on the GCS link

    # ----------------------------------------------------------------- inbound
    def link_errors(self) -> LinkErrors:
        e = self.errors
        if not e:  # nothing rejected (every period of a clean run asks)
            return NO_LINK_ERRORS
        return LinkErrors(e["malformed"], e["wrong_target"], e["invalid_value"], e["unsupported"])

    def set_signing(self, key: SigningKey | None, wall_s: Callable[[], float] = time.time) -> None:
        """Sign what this vehicle sends (link id: the link's index) and refuse what is not
        signed with key; None: signing off (PX4: no key on the SD card)."""
        self.verifier = None if key is None else Verifier(key)
        for k, lk in enumerate(self.links):
            lk.transport.signer = None if key is None else Signer(key, k, wall_s)

    def _signed(self, m) -> bool:
        why = self.verifier.refusal(m)
        self.signing["accepted" if why is None else why] += 1
        return why is None

    def handle(self, link: VehicleLink, data: bytes, addr: Address, t_us: int, arrived_s: float | None = None) -> None:
        """A datagram that arrived on link at arrived_s [Unix s] (None: now)."""
        link.arrived_s = time.time() if arrived_s is None else arrived_s
        msgs, malformed, unknown = link.decoder.decode(data, views=self.verifier is None)
        if malformed or unknown:  # a clean run's Counter stays empty (`link_errors`, every period)
            self.errors["malformed"] += malformed
            self.errors["unsupported"] += unknown
        if self.verifier is not None:
            msgs = [m for m in msgs if self._signed(m)]
        if msgs:
            link.transport.learn(addr)
        if link.inbound is None:
            self._dispatch_all(link, msgs, addr, t_us)
            return
        if link is self.onboard:  # lockstep: an answer joins the clocks when it arrives, whatever the network
            for m in msgs:
                if m.get_msgId() in STAMPED_SETPOINTS and m.target_system == self.sys_id:
                    self._answered(link, addr, m.time_boot_ms)
        link.inbound.offer((msgs, addr), len(data), t_us)

    def release(self, t_us: int) -> None:
        """Act on what the impaired links have delivered by t_us (`[network.impairment]`)."""
        for link in self.links:
            if link.inbound is not None:
                for msgs, addr in link.inbound.due(t_us):
                    self._dispatch_all(link, msgs, addr, t_us)

    def _dispatch_all(self, link: VehicleLink, msgs: list, addr: Address, t_us: int) -> None:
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
        if self.arm_motors is not None:
            torques = inbound.set_actuator_torque_target(m, self.sys_id, self.arm_motors[0])
            if isinstance(torques, Rejected):
                return self._reject(torques)
            return self.arm_motors[1](torques)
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
            self.links[1].transport.queue(m.get_msgbuf())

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
        """A setpoint stamped with a telemetry time (on the onboard link): `sitl.mavlink.lockstep`."""
        if link is self.onboard:
            self.answers.answered(addr, time_boot_ms, link.last_stamp_ms, link.arrived_s)

    def lockstep_pending(self) -> list[Address]:
        """Lockstep companions that have not yet answered the newest stamped telemetry."""
        return self.answers.pending(self.onboard.last_stamp_ms)

    def _on_command(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "command"))
        if m.get_msgId() == mavlink.MAVLINK_MSG_ID_COMMAND_INT:
            p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        else:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._run_command(link, m, m.command, p, t_us)

    def _run_command(self, link, m, command: int, p: tuple, t_us: int) -> None:
        outcome, reply = self.commands.execute(link.schedule, command, p, t_us)
        if outcome.result == UNSUPPORTED:
            self.errors["unsupported"] += 1
        link.send(mavlink.MAVLink_command_ack_message(command, outcome.result, 0, 0, m.get_srcSystem(), m.get_srcComponent()))
        if reply is not None:
            link.send(reply)

    # --------------------------------------------------------------- others
    def _on_timesync(self, link, m, addr, t_us):
        if m.tc1 == 0:
            link.send(mavlink.MAVLink_timesync_message(t_us * 1000, m.ts1))

    def _on_ping(self, link, m, addr, t_us):
        if m.target_system == 0 and m.target_component == 0:  # a request: answer as PX4 does
            link.send(mavlink.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))

    def _on_set_mode(self, link, m, addr, t_us):
        """The legacy SET_MODE (QGroundControl's PX4 plugin): as DO_SET_MODE, and PX4 answers it
        with a COMMAND_ACK for MAV_CMD_DO_SET_MODE."""
        if m.target_system != self.sys_id:
            return self._reject(Rejected(Rejection.WRONG_TARGET, "set mode"))
        main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
        self._run_command(link, m, mavlink.MAV_CMD_DO_SET_MODE, (float(m.base_mode), float(main), float(sub),
                                                                 0.0, 0.0, 0.0, 0.0), t_us)

    def _on_manual_control(self, link, m, addr, t_us):
        sticks = inbound.manual_control(m, self.sys_id)
        if isinstance(sticks, Rejected):
            return self._reject(sticks)
        self.ap.manual_control(sticks)

    def _on_file_transfer(self, link, m, addr, t_us):
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "ftp"))
        reply = ftp.answer(bytes(m.payload))
        if reply is None:
            return self._reject(Rejected(Rejection.INVALID_VALUE, "ftp payload"))
        link.send(ftp.reply_message(m, reply))


    def _on_setup_signing(self, link, m, addr, t_us):
        """SETUP_SIGNING: the key (and initial timestamp) this vehicle signs and checks with from
        now on, all zero to stop signing. As PX4: refused while armed, and taken on the onboard
        link only (the companion's wire: PX4 takes it on USB only); with a key already set it has
        passed the signature check like any message, so only the key's holder changes it."""
        if not inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return self._reject(Rejected(Rejection.WRONG_TARGET, "setup signing"))
        if link is not self.onboard or self.ap.armed:
            self.signing["setup_refused"] += 1
            why = "while armed" if self.ap.armed else "on the GCS link"
            return self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Signing: key change refused {why}")
        key = SigningKey(bytes(m.secret_key), m.initial_timestamp)
        self.set_signing(None if key.blank else key)
        self.signing["setup"] += 1
        self._statustext(mavlink.MAV_SEVERITY_INFO, "Signing: off" if key.blank else "Signing: on")

    _HANDLERS: dict[int, Callable] = {
        mavlink.MAVLINK_MSG_ID_SETUP_SIGNING: _on_setup_signing,
        mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: _on_set_attitude_target,
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: _on_set_position_target,
        mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _on_set_actuator_control_target,
        mavlink.MAVLINK_MSG_ID_DEBUG_VECT: _on_debug_vect,
        mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: _on_named_value_float,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG: _on_command,
        mavlink.MAVLINK_MSG_ID_COMMAND_INT: _on_command,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: lambda ep, link, m, addr, t_us: ep.param_protocol.request_list(link, m,
                                                                                                              addr),
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: lambda ep, link, m, addr, t_us: ep.param_protocol.request_read(link, m),
        mavlink.MAVLINK_MSG_ID_PARAM_SET: lambda ep, link, m, addr, t_us: ep.param_protocol.set(ep.links, m),
        mavlink.MAVLINK_MSG_ID_TIMESYNC: _on_timesync,
        mavlink.MAVLINK_MSG_ID_PING: _on_ping,
        mavlink.MAVLINK_MSG_ID_SET_MODE: _on_set_mode,
        mavlink.MAVLINK_MSG_ID_MANUAL_CONTROL: _on_manual_control,
        mavlink.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _on_file_transfer,
        mavlink.MAVLINK_MSG_ID_MISSION_COUNT: _mission("count", timed=True),
        mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT: _mission("item_int", timed=True),
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: _mission("request_list"),
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: _mission("request_int"),
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: _mission("request_float"),
        mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: _mission("clear_all"),
        mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT: _mission("set_current"),
        mavlink.MAVLINK_MSG_ID_MISSION_ACK: lambda ep, link, m, addr, t_us: None,  # the end of a download
    }

    # ---------------------------------------------------------------- outbound
    def _statustext(self, severity: int, text: str) -> None:
        for m in self._statustext_messages(severity, text):
            for lk in self.links:
                lk.send(m)

    def _statustext_messages(self, severity: int, text: str) -> list[mavlink.MAVLink_message]:
        raw = text.encode("utf-8", "replace")
        chunks = [raw[i : i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)] or [b""]
        text_id = 0
        if len(chunks) > 1:  # MAVLink 2 chunked STATUSTEXT: a shared non-zero id
            self._text_id = self._text_id % 65535 + 1
            text_id = self._text_id
        return [mavlink.MAVLink_statustext_message(severity, chunk, text_id, seq) for seq, chunk in enumerate(chunks)]

    def send_beacon(self, gcs: bool) -> None:
        """HEARTBEAT plus stamped ATTITUDE and LOCAL_POSITION_NED on the onboard link, and with
        gcs a HEARTBEAT on the GCS link.

        Sent while lockstep waits for a companion, so that one can join by
        answering the stamp; simulated time does not move meanwhile.
        """
        snapshot = self._snapshot_fn()
        self.onboard.send(streams.heartbeat(snapshot))
        if gcs:
            # from a sequence counter of its own, so that the regular stream (and a lockstep
            # run's .tlog) is the same however long the wait lasted
            self.links[1].transport.queue(streams.heartbeat(snapshot).pack(self._beacon_mav))
            self._beacon_mav.seq = (self._beacon_mav.seq + 1) % 256
        self.onboard.send(streams.attitude(snapshot))
        self.onboard.send(streams.local_position_ned(snapshot))
        self.onboard.last_stamp_ms = snapshot.time_boot_ms
        self._flush()

    def send_periodic(self, t_us: int) -> None:
        """The onboard link's part of the period, sent at once (a lockstep companion waits for it):
        the autopilot's STATUSTEXTs, then what is due on it (`rates.send_rank`'s order: the stamped
        messages last). The GCS link's part waits for `send_gcs_periodic` (the fleet sends it once
        every vehicle's onboard telemetry is out)."""
        self.mission_protocol.tick(t_us)
        self.param_protocol.tick(t_us)
        if not self._saturation_said and self.link_errors().total > SYS_STATUS_COUNTER_MAX:
            self._saturation_said = True  # said once: SYS_STATUS's uint16 error counters stop here
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Rejected messages passed {SYS_STATUS_COUNTER_MAX}: "
                             "SYS_STATUS counters saturate, the run manifest has the full counts")
        onboard = self.onboard
        self._snapshot = None
        self._for_gcs = self._autopilot_messages()
        for m in self._for_gcs:
            onboard.send(m)
        self._send_due(onboard, t_us)
        if self.lockstep and onboard.last_stamp_ms != t_us // 1000:
            # every period carries a stamp on the onboard link, so every period is answered
            # (and waited for) whatever streams the companion has chosen
            onboard.send(streams.system_time(t_us))
            onboard.last_stamp_ms = t_us // 1000
        onboard.transport.flush()
        if onboard.last_stamp_ms == t_us // 1000:
            self.answers.sent(onboard.last_stamp_ms)

    def send_gcs_periodic(self, t_us: int) -> None:
        """The GCS link's part of the period `send_periodic` began: the same STATUSTEXTs, then
        the same snapshot's streams."""
        gcs = self.links[1]
        for m in self._for_gcs:
            gcs.send(m)
        self._send_due(gcs, t_us)
        self._for_gcs, self._snapshot = [], None
        gcs.transport.flush()

    def _send_due(self, lk: VehicleLink, t_us: int) -> None:
        """The streams due on lk, encoded from this period's snapshot (taken once, when first needed)."""
        due = lk.schedule.due(t_us)
        if not due:
            return
        if self._snapshot is None:
            self._snapshot = self._snapshot_fn()
        s = self._snapshot
        key = tuple(due)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = _send_plan(key)
        parts, stamped = plan
        for part in parts:
            if type(part) is int:
                lk.send(streams.STREAMS[part](s))
            else:
                self._send_compiled(lk, s, part)
        if stamped:
            lk.last_stamp_ms = s.time_boot_ms

    def _send_compiled(self, lk: VehicleLink, s: VehicleSnapshot, slots: tuple[int, ...]) -> None:
        """These high-rate streams, encoded in compiled code (`sitl.mavlink.compiled_streams`:
        the frames `VehicleLink.send` gives for `streams`' messages, byte for byte)."""
        if self._row_of is not s:
            self._row, self._row_of = compiled_streams.snapshot_row(s, self._row), s
        mav = lk.mav
        for frame in self._frames.frames(self._row, slots, mav.seq, mav.srcSystem, mav.srcComponent):
            lk.transport.queue(frame)
        mav.seq = (mav.seq + len(slots)) % 256

    def _autopilot_messages(self) -> list[mavlink.MAVLink_message]:
        """The autopilot's queued STATUSTEXTs and MISSION_ITEM_REACHEDs, taken: for every link."""
        if not self.ap.messages and not self.ap.reached:
            return []
        msgs = [m for severity, text in self.ap.messages for m in self._statustext_messages(severity, text)]
        msgs += [mavlink.MAVLink_mission_item_reached_message(seq) for seq in self.ap.reached]
        self.ap.messages.clear()
        self.ap.reached.clear()
        return msgs

    def _flush(self) -> None:
        """Send the autopilot's queued STATUSTEXTs, then everything queued on both links."""
        for m in self._autopilot_messages():
            for lk in self.links:
                lk.send(m)
        for lk in self.links:
            lk.transport.flush()
