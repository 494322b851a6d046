"""A small MAVLink-over-UDP peer for the tests (a ground tool or a scripted companion): our
socket, pymavlink's codec.

`send(msg)` packs and sends to the peer (the address given, or the last one
heard from); `poll(timeout)` returns every message that arrived, in order,
never discarding any (unlike pymavlink's `recv_match`). Malformed frames are
counted in `malformed`.
"""

from __future__ import annotations

import select
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

Address = tuple[str, int]


class MavlinkUdp:
    def __init__(
        self,
        bind: Address | None = None,
        peer: Address | None = None,
        sys_id: int = 255,
        comp_id: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
    ):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind or ("127.0.0.1", 0))
        self.peer = peer
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
        self.mav.robust_parsing = True
        self.malformed = 0
        self._pending: list[mavlink.MAVLink_message] = []  # polled but not yet handed out

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, msg: mavlink.MAVLink_message, to: Address | None = None) -> None:
        dest = to or self.peer
        if dest is None:
            raise RuntimeError("no peer to send to yet")
        self.sock.sendto(msg.pack(self.mav), dest)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes, to: Address | None = None) -> None:
        self.sock.sendto(data, to or self.peer)

    def poll(self, timeout_s: float = 0.0) -> list[mavlink.MAVLink_message]:
        """Every message that arrives within timeout_s (returns as soon as some are there)."""
        out, self._pending = self._pending, []
        ready, _, _ = select.select([self.sock], [], [], 0.0 if out else max(0.0, timeout_s))
        while ready:
            data, addr = self.sock.recvfrom(65535)
            for m in self.mav.parse_buffer(data) or []:
                if isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
                    self.malformed += 1
                    continue
                if self.peer is None:
                    self.peer = addr
                out.append(m)
            ready, _, _ = select.select([self.sock], [], [], 0.0)
        return out

    def collect(self, duration_s: float) -> list[mavlink.MAVLink_message]:
        """Everything that arrives during duration_s."""
        end = time.monotonic() + duration_s
        out = []
        while (left := end - time.monotonic()) > 0:
            out += self.poll(left)
        return out

    def wait_for(self, predicate, timeout_s: float, seen: list | None = None):
        """The first message for which predicate(msg) is true, or None after timeout_s.

        Every message polled meanwhile is appended to `seen` when given.
        """
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            batch = self.poll(left)
            for i, m in enumerate(batch):
                if seen is not None:
                    seen.append(m)
                if predicate(m):
                    self._pending = batch[i + 1 :] + self._pending
                    return m
        return None

    def close(self) -> None:
        self.sock.close()
