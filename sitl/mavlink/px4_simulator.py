"""PX4's simulator link of one vehicle: the TCP port a real PX4 connects to (module
`simulator_mavlink`: PX4 is the client and connects to 4560 + its instance; a flight
controller in HIL mode speaks the same messages over USB).

This side listens, accepts one PX4, and then (docs/px4.md):

- sends the sensors of every period (`send`, HIL_SENSOR stamped with simulated time, HIL_GPS
  and HIL_STATE_QUATERNION when due), in one write;
- reads PX4's HEARTBEAT (its system id: the vehicle's mocap body), HIL_ACTUATOR_CONTROLS (its outputs, one per HIL_SENSOR once PX4's
  lockstep runs) and MAV_CMD_SET_MESSAGE_INTERVAL for the ground truth.

Lockstep: PX4 sets its clock from HIL_SENSOR.time_usec and answers each with the outputs
computed at that time (HIL_ACTUATOR_CONTROLS.time_usec = the stamp answered). The physics
waits for that answer before it steps (`answered(t_us)`); before PX4's first answer (while it
boots) it runs on without waiting. Every answer is checked against the stamps sent: an answer
to a stamp never sent, a repeated one, or a skipped stamp is counted.

Bad input (frames that fail the checksum, NaN outputs, other messages) is counted and dropped.
"""

from __future__ import annotations

import select
import socket
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.px4_hil import Px4Outputs
from sitl.mavlink.hil_messages import outputs_of

SET_MESSAGE_INTERVAL = 511
WRITE_TIMEOUT_S = 2.0


@dataclass
class LockstepCounts:
    """What the answers of one PX4 looked like against the HIL_SENSOR stamps sent."""

    sensors_sent: int = 0
    answers: int = 0
    repeated: int = 0  # an answer to a stamp already answered
    skipped: int = 0  # stamps sent after lockstep began that PX4 never answered
    unknown: int = 0  # an answer to a stamp never sent
    timeouts: int = 0  # periods the physics stepped without PX4's answer (it did not come in time)
    rejected: int = 0  # malformed frames, NaN outputs
    ignored: dict[int, int] = field(default_factory=dict)  # other message ids, counted


class Px4SimulatorLink:
    def __init__(self, bind: tuple[str, int]):
        self.bind_address = bind
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(bind)
        self.server.listen(1)
        self.server.setblocking(False)
        self.conn: socket.socket | None = None
        self.peer: tuple[str, int] | None = None
        self.closed_at_us: int | None = None
        self.mav = mavlink.MAVLink(None, 1, 0)  # PX4's simulator_mavlink does not check the sender
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.outputs: Px4Outputs | None = None  # the newest accepted outputs
        self.sys_id = 0  # PX4's MAV_SYS_ID, from its HEARTBEAT (0: not heard yet)
        self.truth_interval_us = 0  # HIL_STATE_QUATERNION period PX4 asked for (0: not asked)
        self.counts = LockstepCounts()
        self._last_sent_us = -1
        self._last_answered_us = -1

    @property
    def connected(self) -> bool:
        return self.conn is not None

    @property
    def in_lockstep(self) -> bool:
        """PX4 has answered at least once and is still there."""
        return self.conn is not None and self.outputs is not None

    def fileno(self) -> int:
        return (self.conn or self.server).fileno()

    def accept(self) -> bool:
        try:
            conn, peer = self.server.accept()
        except (BlockingIOError, InterruptedError):
            return False
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        self.conn, self.peer = conn, peer
        return True

    def receive(self, t_us: int) -> None:
        """Handle everything PX4 has sent; a closed connection is noted (its outputs go to zero)."""
        if self.conn is None:
            self.accept()
            return
        while True:
            try:
                data = self.conn.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self._close(t_us)
                return
            before = self._parser.total_receive_errors
            for msg in self._parser.parse_buffer(data) or []:
                self._handle(msg)
            self.counts.rejected += self._parser.total_receive_errors - before

    def _handle(self, msg) -> None:
        kind = msg.get_msgId()
        if kind == mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
            outputs = outputs_of(msg)
            if outputs is None:
                self.counts.rejected += 1
                return
            self._count_answer(outputs.t_us)
            self.outputs = outputs
        elif kind == mavlink.MAVLINK_MSG_ID_COMMAND_LONG and msg.command == SET_MESSAGE_INTERVAL \
                and int(msg.param1) == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            self.truth_interval_us = max(0, int(msg.param2))
        elif kind == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self.sys_id = msg.get_srcSystem()
        else:
            self.counts.ignored[kind] = self.counts.ignored.get(kind, 0) + 1

    def _count_answer(self, stamp_us: int) -> None:
        c = self.counts
        c.answers += 1
        if stamp_us == self._last_answered_us:
            c.repeated += 1
        elif stamp_us > self._last_sent_us:
            c.unknown += 1
        self._last_answered_us = max(self._last_answered_us, stamp_us)

    def answered(self, t_us: int) -> bool:
        """PX4 has answered the HIL_SENSOR stamped t_us (or is not in lockstep)."""
        return not self.in_lockstep or self._last_answered_us >= t_us

    def send(self, t_us: int, messages: list) -> None:
        """This period's messages in one write; the first must be its HIL_SENSOR stamped t_us."""
        if self.conn is None:
            return
        if self.in_lockstep and self._last_answered_us < self._last_sent_us:
            self.counts.skipped += 1  # PX4 did not answer the previous stamp before this one
        if not self._write(b"".join(m.pack(self.mav) for m in messages)):
            self._close(t_us)
            return
        self.counts.sensors_sent += 1
        self._last_sent_us = t_us

    def _write(self, buf: bytes) -> bool:
        """All of buf, waiting up to WRITE_TIMEOUT_S for room (False: PX4 is gone or stuck)."""
        view = memoryview(buf)
        deadline = time.monotonic() + WRITE_TIMEOUT_S
        while view:
            try:
                view = view[self.conn.send(view):]
            except (BlockingIOError, InterruptedError):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or not select.select([], [self.conn], [], remaining)[1]:
                    return False
            except OSError:
                return False
        return True

    def _close(self, t_us: int) -> None:
        if self.conn is not None:
            self.conn.close()
        self.conn = None
        self.closed_at_us = t_us

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        self.server.close()
