"""A UDP MAVLink link of one vehicle: a bound socket, a default peer, learned peers.

Like PX4's UDP links: bound to a local port, sending to a configured remote
port (14540+i or 14550) and also to every address that has sent us valid
MAVLink (a GCS that connected with `udpout:` to our port). Frames queued during
a control period go out batched, several frames per datagram (MAVLink over UDP
allows it; MAVSDK, QGC and pymavlink parse them), which saves a system call per
message. Send errors are counted, never raised. A link given an outbound
`Impairment` (`[network.impairment]`) hands it every datagram and sends what it
releases, on the simulated clock, at each flush. A link given a `Signer` (MAVLink 2 signing)
signs every frame it sends. Each datagram read comes with the time the kernel received it
(`SO_TIMESTAMPNS`, Unix time; where the system has no such stamp, the time it is read): the
telemetry-to-setpoint latency is measured to the answer's arrival, not to when the SITL, busy
with the rest of its period, got round to reading it.
"""

from __future__ import annotations

import socket
import struct
import time
from typing import Callable

from sitl.mavlink.impairment import Impairment
from sitl.mavlink.signing import Signer

#: Keep datagrams within a typical Ethernet MTU even on loopback.
MAX_DATAGRAM_BYTES = 1400
MAX_LEARNED_PEERS = 8
#: Datagrams handled per control period from peers other than the link's remote (a flood from
#: anyone else is read and dropped, counted, beyond this: it cannot stall simulated time)
MAX_DATAGRAMS_PER_PERIOD = 64
MAX_READS_PER_CALL = 1024  # and no more than this read per call (the rest waits in the socket)

Address = tuple[str, int]
SO_TIMESTAMPNS = 35  # Linux's <asm/socket.h> (SCM_TIMESTAMPNS alike); Python's socket module does not name it
TIMESPEC = struct.Struct("@qq")  # struct timespec: tv_sec, tv_nsec


class UdpLink:
    def __init__(self, bind: Address, remote: Address):
        self.bind_address = bind
        self.remote = remote
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind(bind)
        except OSError as exc:  # name the port: "Address already in use" alone does not
            self.sock.close()
            raise OSError(exc.errno, f"{bind[0]}:{bind[1]}: {exc.strerror}") from None
        self.sock.setblocking(False)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            pass  # no kernel stamps here: a datagram's arrival is when it was read
        self.over_budget = 0  # datagrams dropped unread: beyond MAX_DATAGRAMS_PER_PERIOD
        self._budget = MAX_DATAGRAMS_PER_PERIOD
        self.peers: list[Address] = []
        self._queue: list[bytes] = []
        self.send_errors = 0
        self.datagrams_sent = 0
        self.outbound: Impairment[tuple[bytes, Address]] | None = None
        self._clock_us: Callable[[], int] = lambda: 0
        self.signer: Signer | None = None

    def impair(self, outbound: Impairment, clock_us: Callable[[], int]) -> None:
        """From now on every datagram goes through outbound, timed by clock_us (simulated time)."""
        self.outbound, self._clock_us = outbound, clock_us

    def fileno(self) -> int:
        return self.sock.fileno()

    def learn(self, addr: Address) -> None:
        """Remember a peer that sent valid MAVLink, so that it gets our telemetry too."""
        if addr != self.remote and addr not in self.peers:
            if len(self.peers) >= MAX_LEARNED_PEERS:
                self.peers.pop(0)
            self.peers.append(addr)

    def new_period(self) -> None:
        """A control period begins: its budget of datagrams from other peers than the remote."""
        self._budget = MAX_DATAGRAMS_PER_PERIOD

    def receive(self) -> list[tuple[bytes, Address, float]]:
        """The datagrams waiting on the socket, each with its arrival [Unix s]: all from the remote
        (the companion, the ground station the link sends to), from anyone else this period's
        budget, the rest dropped and counted (`over_budget`)."""
        out = []
        for _ in range(MAX_READS_PER_CALL):
            try:
                data, ancillary, _, addr = self.sock.recvmsg(65535, 64)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                # e.g. ECONNREFUSED reported for an earlier send: not data, keep reading
                self.send_errors += 1
                continue
            if addr != self.remote:
                if self._budget <= 0:
                    self.over_budget += 1
                    continue
                self._budget -= 1
            out.append((data, addr, self._arrival(ancillary)))
        return out

    @staticmethod
    def _arrival(ancillary: list) -> float:
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                sec, nsec = TIMESPEC.unpack_from(data)
                return sec + nsec * 1e-9
        return time.time()

    def send_to(self, frame: bytes, addr: Address) -> None:
        """One frame to one peer only, now (an answer meant for its requester)."""
        if self.signer is not None:
            frame = self.signer.sign(frame)
        if self.outbound is not None:
            self.outbound.offer((frame, addr), len(frame), self._clock_us())
            self._release()
            return
        self._sendto(frame, addr)

    def _sendto(self, data: bytes, addr: Address) -> None:
        try:
            self.sock.sendto(data, addr)
            self.datagrams_sent += 1
        except OSError:
            self.send_errors += 1

    def _release(self) -> None:
        for data, addr in self.outbound.due(self._clock_us()):
            self._sendto(data, addr)

    def queue(self, frame: bytes) -> None:
        self._queue.append(frame if self.signer is None else self.signer.sign(frame))

    def flush(self) -> None:
        """Send the queued frames, batched into datagrams, to the remote and learned peers (and
        what the impairment releases by now)."""
        if not self._queue:
            if self.outbound is not None:
                self._release()
            return
        datagrams, current, size = [], [], 0
        for frame in self._queue:
            if size + len(frame) > MAX_DATAGRAM_BYTES and current:
                datagrams.append(b"".join(current))
                current, size = [], 0
            current.append(frame)
            size += len(frame)
        datagrams.append(b"".join(current))
        self._queue.clear()
        for dest in (self.remote, *self.peers):
            for d in datagrams:
                if self.outbound is None:
                    self._sendto(d, dest)
                else:
                    self.outbound.offer((d, dest), len(d), self._clock_us())
        if self.outbound is not None:
            self._release()

    def close(self) -> None:
        self.sock.close()
