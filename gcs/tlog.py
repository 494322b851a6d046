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
once. With `stamp = "wall"` it is the usual Unix time of arrival and every frame
is kept. An `observer` sees every decoded frame as it arrives (the progress line).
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
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink


class TlogRecorder:
    def __init__(self, port: int, stamp: str = "wall", host: str = "127.0.0.1", start_unix_us: int = 0,
                 observer: Callable[[mavlink.MAVLink_message], None] | None = None,
                 peers: tuple[tuple[str, int], ...] = ()):
        if stamp not in ("wall", "sim"):
            raise ValueError("stamp must be 'wall' or 'sim'")
        self.stamp = stamp
        self.start_unix_us = start_unix_us
        self.observer = observer
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind((host, port))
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
        self._thread = threading.Thread(target=self._run, name="tlog", daemon=True)

    def start(self) -> "TlogRecorder":
        self._thread.start()
        return self

    def _run(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            if self.peers and time.monotonic() - last_beat > 1.0:
                for peer in self.peers:
                    self.sock.sendto(self._beat, peer)
                last_beat = time.monotonic()
            ready, _, _ = select.select([self.sock], [], [], 0.1)
            while ready:
                data, _ = self.sock.recvfrom(65535)
                self._record(data)
                ready, _, _ = select.select([self.sock], [], [], 0.0)

    def _record(self, data: bytes) -> None:
        p = self._parser
        p.buf, p.buf_index, p.expected_length = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2
        for m in p.parse_buffer(data) or []:
            if isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
                self.malformed += 1
                continue
            if self.observer is not None:
                self.observer(m)
            sysid = m.get_srcSystem()
            if self.stamp == "sim":
                t_ms = getattr(m, "time_boot_ms", None)
                t_us = getattr(m, "time_usec", None) if t_ms is None else t_ms * 1000
                if t_us is not None:
                    self._sim_us[sysid] = max(self._sim_us.get(sysid, 0), t_us)
                t = self.start_unix_us + self._sim_us.get(sysid, 0)
                key = (t, sysid, m.get_srcComponent(), m.get_msgId(), bytes(m.get_payload()))
                if key in self._seen:
                    continue
                self._seen.add(key)
            else:
                t = int(time.time() * 1e6)
            self._records.append((t, sysid, len(self._records), bytes(m.get_msgbuf())))

    def stop(self, path: Path) -> int:
        """Stop recording and write the .tlog; returns the number of frames."""
        self._stop.set()
        self._thread.join(5.0)
        self.sock.close()
        records = sorted(self._records) if self.stamp == "sim" else self._records
        with open(path, "wb") as f:
            for t, _, _, frame in records:
                f.write(struct.pack(">Q", t))
                f.write(frame)
        return len(records)
