"""Recording the GCS-port traffic as a MAVLink telemetry log (.tlog).

A .tlog is a sequence of records: an 8-byte big-endian timestamp in
microseconds since the Unix epoch followed by one raw MAVLink frame (what MAVProxy
and QGC write, and what pymavlink's `mavlogdump.py` reads). The recorder binds the
port the vehicles' GCS links send to and keeps every frame. With `stamp = "sim"`
(lockstep runs) each frame is stamped with the run's start (`start_unix_us`: the
wall clock when the run began, or a fixed instant for runs that must be
byte-identical) plus its vehicle's newest simulated time, and the records are
ordered by (time, system id, arrival) before writing, so that the same run gives
the same file; a frame repeating one already recorded at the same simulated time
(the heartbeats a lockstep SITL repeats while it waits for its companion) is kept
once. With `stamp = "wall"` it is the usual Unix time of arrival (the kernel's receive stamp,
`SO_TIMESTAMPNS`, where the system gives one: not when the recorder got round to reading it) and
every frame is kept. An `observer` (the progress line) is told each frame's `time_boot_ms` and given
every HEARTBEAT decoded.

Frames are split and stamped without a pymavlink object each (`gcs.frames`; anything irregular
goes through pymavlink's robust parser). With sim stamps the arrival time does not matter, so
the recorder drains its socket every `SIM_DRAIN_S` instead of at every datagram: in lockstep it
shares the machine's cores with the SITL and the companion, and a wake-up per datagram cost
them ~20 % of their speed (docs/performance.md). Whatever is left in the socket when it stops
is recorded too.
With `peers` (real PX4's GCS links, which stream to the first client they hear) the
recorder sends each a ground station's HEARTBEAT once a second from its own port.
"""

from __future__ import annotations

import select
import socket
import struct
import threading
import time
from pathlib import Path
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from gcs.frames import Frame, split

SIM_DRAIN_S = 0.05  # with sim stamps, how often the socket is drained [s of wall time]
SO_TIMESTAMPNS = 35  # Linux's <asm/socket.h> (SCM_TIMESTAMPNS alike); Python's socket module does not name it
TIMESPEC = struct.Struct("@qq")  # struct timespec: tv_sec, tv_nsec


class Observer(Protocol):
    def observe(self, time_boot_ms: int | None, heartbeat: mavlink.MAVLink_heartbeat_message | None) -> None: ...


class TlogRecorder:
    def __init__(self, port: int, stamp: str = "wall", host: str = "127.0.0.1", start_unix_us: int = 0,
                 observer: Observer | None = None,
                 peers: tuple[tuple[str, int], ...] = ()):
        if stamp not in ("wall", "sim"):
            raise ValueError("stamp must be 'wall' or 'sim'")
        self.stamp = stamp
        self.start_unix_us = start_unix_us
        self.observer = observer
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind((host, port))
        self.sock.setblocking(False)  # it waits in select; a drain reads until the socket is empty
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            pass  # no kernel stamps here: a frame's wall stamp is when it was read
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._records: list[tuple[int, int, int, bytes]] = []  # (time us, sysid, arrival, frame)
        self._sim_us: dict[int, int] = {}
        self._seen: set[tuple] = set()  # (time, sysid, compid, msgid, payload) in sim mode
        self.malformed = 0
        self.peers = peers
        self._beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0,
                                                       mavlink.MAV_STATE_ACTIVE).pack(
            mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER))
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="tlog", daemon=True)

    def start(self) -> "TlogRecorder":
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            self._record_until_stopped()
        except BaseException as exc:  # handed to stop(): a recorder that died must not pass for an empty log
            self._error = exc

    def _record_until_stopped(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            if self.peers and time.monotonic() - last_beat > 1.0:
                for peer in self.peers:
                    self.sock.sendto(self._beat, peer)
                last_beat = time.monotonic()
            ready, _, _ = select.select([self.sock], [], [], 0.1)
            if ready:
                self._drain()
                if self.stamp == "sim":
                    self._stop.wait(SIM_DRAIN_S)
        self._drain()

    def _drain(self) -> None:
        """Record every datagram waiting in the socket."""
        try:
            while True:
                data, ancillary, _, _ = self.sock.recvmsg(65535, 64)
                self._record(data, self._arrival_us(ancillary))
        except BlockingIOError:
            pass

    @staticmethod
    def _arrival_us(ancillary: list) -> int:
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                sec, nsec = TIMESPEC.unpack_from(data)
                return sec * 1_000_000 + nsec // 1000
        return int(time.time() * 1e6)

    def _record(self, data: bytes, arrival_us: int) -> None:
        frames = split(data)
        for f in frames if frames is not None else self._parse(data):
            if self.observer is not None:
                beat = self._parser.decode(bytearray(f.frame)) if f.msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT else None
                self.observer.observe(f.time_boot_ms, beat)
            if self.stamp == "sim":
                t_us = f.time_usec if f.time_boot_ms is None else f.time_boot_ms * 1000
                if t_us is not None:
                    self._sim_us[f.sys_id] = max(self._sim_us.get(f.sys_id, 0), t_us)
                t = self.start_unix_us + self._sim_us.get(f.sys_id, 0)
                key = (t, f.sys_id, f.comp_id, f.msg_id, f.payload)
                if key in self._seen:
                    continue
                self._seen.add(key)
            else:
                t = arrival_us
            self._records.append((t, f.sys_id, len(self._records), f.frame))

    def _parse(self, data: bytes) -> list[Frame]:
        """What pymavlink's robust parser finds in an irregular datagram (the rest counted as
        malformed), as frames."""
        p = self._parser
        p.buf, p.buf_index, p.expected_length = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2
        frames = []
        for m in p.parse_buffer(data) or []:
            if isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
                self.malformed += 1
                continue
            frame = bytes(m.get_msgbuf())
            split_one = split(frame)  # a MAVLink 2 frame: the same fields as a regular datagram's
            boot = getattr(m, "time_boot_ms", None)
            frames += split_one if split_one is not None else [Frame(
                m.get_srcSystem(), m.get_srcComponent(), m.get_msgId(), bytes(m.get_payload()), boot,
                getattr(m, "time_usec", None) if boot is None else None, frame)]
        return frames

    def stop(self, path: Path) -> int:
        """Stop recording and write the .tlog; returns the number of frames."""
        self._stop.set()
        self._thread.join(5.0)
        self.sock.close()
        if self._error is not None:
            raise RuntimeError(f"the tlog recorder failed: {self._error!r}") from self._error
        records = sorted(self._records) if self.stamp == "sim" else self._records
        with open(path, "wb") as f:
            for t, _, _, frame in records:
                f.write(struct.pack(">Q", t))
                f.write(frame)
        return len(records)
