"""Sockets and codec of the companion: one UDP endpoint per vehicle plus the mocap stream.

Connections are given as `udpin://HOST:PORT` (bind there and answer whoever
sends: a PX4's API link, or the SITL), `udpout://HOST:PORT` (send there
first) or `serial:///dev/ttyUSB0:921600` (a flight controller's TELEM port, raw 8N1
at that baud rate: a byte stream, parsed across reads). `ready(timeout)` says which
endpoints have data, `receive(i)` drains one and returns what arrived as `Received` items,
in arrival order, with the topic already decoded and converted (`poll` drains them all); nothing that arrives is dropped without being counted in
`counters` (by endpoint and reason). An endpoint given an inbound `Impairment`
(`impair`: `[network.impairment] to_companion`) takes each datagram's stamp and sender when
it arrives and hands its messages to the model, timed by the endpoint's stamps; `receive`
returns what the model has delivered.

Given a signing key (`sign_with`: MAVLink 2 signing, `flightstack.link.signing`) the link signs
all it sends (link id: the endpoint's index) and refuses, counted, every message not signed
with the key before anything else looks at it (its stamp, its sender). A vehicle whose
heartbeat comes unsigned has no key yet: the link gives it the key with SETUP_SIGNING, at
most once a second, on the vehicle's own link (the companion's wire to its autopilot, the
link PX4 takes SETUP_SIGNING on), and only where that link's peer is configured (serial,
udpout): on udpin the peer is whoever spoke first, and the key travels in clear.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import time
import tty
from collections import Counter
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import decode, wire
from flightstack.link.impairment import Impairment
from flightstack.link.signing import Signer, SigningKey, Verifier
from flightstack.topics import Topic

Address = tuple[str, int]


def parse_url(url: str) -> tuple[str, Address]:
    """'udpin://127.0.0.1:14540' -> ('udpin', ('127.0.0.1', 14540)); 'serial:///dev/ttyUSB0:921600'
    -> ('serial', ('/dev/ttyUSB0', 921600))."""
    scheme, sep, rest = url.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme == "serial" and host.startswith("/") and port.isdigit() and hasattr(termios, f"B{port}"):
        return scheme, (host, int(port))
    if not sep or scheme not in ("udpin", "udpout") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"connection {url!r} must look like udpin://HOST:PORT, udpout://HOST:PORT or "
                         "serial:///dev/PATH:BAUD")
    return scheme, (host, int(port))


class Received(NamedTuple):  # a tuple: built for every message that arrives
    endpoint: int  # index of the endpoint it came in on
    src_system: int
    src_component: int
    topic: Topic
    stamp_ms: int | None  # telemetry time stamp (lockstep), when the message has one


class SerialPort:
    """A tty opened raw (8N1, no flow control) at a baud rate, non-blocking; `fileno` for select."""

    def __init__(self, path: str, baud: int):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        attrs = termios.tcgetattr(self.fd)
        attrs[4] = attrs[5] = getattr(termios, f"B{baud}")
        attrs[2] &= ~termios.CRTSCTS
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def fileno(self) -> int:
        return self.fd

    def recvfrom(self, size: int) -> tuple[bytes, Address]:
        data = os.read(self.fd, size)
        if not data:
            raise BlockingIOError
        return data, SERIAL_PEER

    def sendto(self, data: bytes, _peer) -> None:
        if os.write(self.fd, data) < len(data):
            raise OSError("serial line full")

    def close(self) -> None:
        os.close(self.fd)


SERIAL_PEER = ("serial", 0)
SETUP_SIGNING_PERIOD_S = 1.0


class Endpoint:
    def __init__(self, name: str, url: str):
        self.name = name
        scheme, addr = parse_url(url)
        self.stream = scheme == "serial"  # bytes, not datagrams: frames may span reads
        # a byte stream opened while the autopilot is talking starts inside a frame: what comes
        # before the first whole frame is the joining, not a malformed frame
        self.joined = not self.stream
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.newest_stamp_ms = -1  # newest stamped telemetry from this endpoint
        self.inbound: Impairment[tuple[list, Address]] | None = None  # what the network does to what arrives
        self.signer: Signer | None = None
        self.configured_peer = scheme != "udpin"  # the key may be given to this peer (SETUP_SIGNING)
        self.signed_seen = False  # a message signed with our key has come (signing on)
        self.setup_sent_s = -SETUP_SIGNING_PERIOD_S
        if self.stream:
            self.sock = SerialPort(*addr)
            self.peer: Address | None = SERIAL_PEER
            return
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        if scheme == "udpin":
            self.sock.bind(addr)
            self.peer: Address | None = None
        else:
            self.sock.bind(("0.0.0.0" if addr[0] not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
            self.peer = addr
        self.sock.setblocking(False)

    def close(self) -> None:
        self.sock.close()


class MavlinkLink:
    def __init__(self, urls: list[str], names: list[str], sys_id: int, comp_id: int):
        self.endpoints = [Endpoint(n, u) for n, u in zip(names, urls, strict=True)]
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
        self.counters: Counter[str] = Counter()
        # epoll itself (Linux), not through `selectors`: a poll of the fleet's sockets in ~0.8 us
        # with nothing waiting, against ~1.7 us (and ~5 us for select()), called every pass and
        # while the companion polls for the next telemetry
        self._epoll = select.epoll()
        self._endpoint_of_fd = {}
        for i, e in enumerate(self.endpoints):
            self._epoll.register(e.sock.fileno(), select.EPOLLIN)
            self._endpoint_of_fd[e.sock.fileno()] = i
        self.key: SigningKey | None = None
        self.verifier: Verifier | None = None
        self._wall_s = time.time

    def sign_with(self, key: SigningKey, vehicles: int) -> None:
        """Sign what every endpoint sends, refuse what is not signed with key, and give the
        first `vehicles` endpoints' autopilots the key if they have none."""
        self.key, self.verifier, self._vehicles = key, Verifier(key), vehicles
        for i, ep in enumerate(self.endpoints):
            ep.signer = Signer(key, i, self._wall_s)

    def send(self, endpoint: int, msg: mavlink.MAVLink_message) -> bool:
        """Send to the endpoint's peer; False (counted) if no peer is known yet or the send failed."""
        ep = self.endpoints[endpoint]
        if ep.peer is None:
            self.counters[f"{ep.name}: not sent, no peer yet"] += 1
            return False
        mav = self.mav
        data = wire.pack(msg, mav.seq, mav.srcSystem, mav.srcComponent)
        self.mav.seq = (self.mav.seq + 1) % 256
        if ep.signer is not None:
            data = ep.signer.sign(data)
        try:
            ep.sock.sendto(data, ep.peer)
        except OSError:
            self.counters[f"{ep.name}: send error"] += 1
            return False
        return True

    def poll(self, timeout_s: float) -> list[Received]:
        """Everything that has arrived (waiting up to timeout_s for the first datagram)."""
        out: list[Received] = []
        ready = self.ready(timeout_s)
        while ready:
            for i in ready:
                out += self.receive(i)
            ready = self.ready(0.0)
        return out

    def ready(self, timeout_s: float) -> list[int]:
        """The endpoints with something waiting, in index order (waiting up to timeout_s)."""
        events = self._epoll.poll(max(0.0, timeout_s))
        if len(events) < 2:  # the usual case: nothing to sort
            return [self._endpoint_of_fd[fd] for fd, _ in events]
        return sorted(self._endpoint_of_fd[fd] for fd, _ in events)

    def receive(self, i: int) -> list[Received]:
        """Everything waiting on endpoint i, decoded, in arrival order."""
        out: list[Received] = []
        s = self.endpoints[i].sock
        while True:
            try:
                data, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                self.counters[f"{self.endpoints[i].name}: receive error"] += 1
                return out
            self._datagram(i, data, addr, out)

    def _datagram(self, i: int, data: bytes, addr: Address, out: list[Received]) -> None:
        ep = self.endpoints[i]
        # without signing (whose checks need pymavlink's objects) text-free frames come as views
        msgs = None if ep.stream else wire.read_datagram(data, views=self.verifier is None)
        if msgs is None:  # not a plain run of MAVLink 2 frames (or a byte stream): pymavlink's robust parser
            msgs = self._parse(ep, data)
        if self.verifier is not None:
            msgs = [m for m in msgs if self._signed(i, m)]
        if ep.inbound is None:
            self._messages(i, msgs, addr, out)
            return
        for m in msgs:  # the stamp (lockstep) and the sender are seen on arrival, whatever the network does
            if not isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
                ep.peer = ep.peer or addr
                stamp = decode.stamp_ms(m)
                if stamp is not None and stamp > ep.newest_stamp_ms and m.get_msgId() != mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP:
                    ep.newest_stamp_ms = stamp
        ep.inbound.offer((msgs, addr), len(data), ep.newest_stamp_ms * 1000)
        for held, sender in ep.inbound.due(ep.newest_stamp_ms * 1000):
            self._messages(i, held, sender, out)

    def _signed(self, i: int, m) -> bool:
        """Whether m is signed with our key (malformed and unknown frames pass, to be counted as
        such); an unsigned autopilot heartbeat on a vehicle's link is answered with the key."""
        if isinstance(m, (mavlink.MAVLink_bad_data, mavlink.MAVLink_unknown)):
            return True
        ep = self.endpoints[i]
        why = self.verifier.refusal(m)
        if why is None:
            ep.signed_seen = True
            return True
        self.counters[f"{ep.name}: refused {why} {m.get_type()}"] += 1
        if (why == "unsigned" and i < self._vehicles and ep.configured_peer and not ep.signed_seen
                and m.get_msgId() == mavlink.MAVLINK_MSG_ID_HEARTBEAT
                and m.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1):
            self._give_key(i, m.get_srcSystem())
        return False

    def _give_key(self, i: int, sys_id: int) -> None:
        """SETUP_SIGNING to a vehicle without our key (at most once per SETUP_SIGNING_PERIOD_S)."""
        ep, now = self.endpoints[i], self._wall_s()
        if now - ep.setup_sent_s < SETUP_SIGNING_PERIOD_S:
            return
        ep.setup_sent_s = now
        if self.send(i, mavlink.MAVLink_setup_signing_message(sys_id, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                                               list(self.key.secret), ep.signer.timestamp + 1)):
            self.counters[f"{ep.name}: SETUP_SIGNING sent"] += 1

    def _messages(self, i: int, msgs: list, addr: Address, out: list[Received]) -> None:
        ep = self.endpoints[i]
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_unknown):  # well formed, of a dialect beyond common (PX4's EVENT, ...)
                self.counters[f"{ep.name}: ignored message id {m.get_msgId()}"] += 1
                continue
            if isinstance(m, mavlink.MAVLink_bad_data):
                if ep.joined:
                    self.counters[f"{ep.name}: malformed"] += 1
                else:
                    self.counters[f"{ep.name}: bytes before the first frame"] += len(m.data)
                continue
            ep.joined = True
            if ep.peer is None:
                ep.peer = addr
            decoder = decode.DECODERS.get(m.get_msgId())
            stamp = decode.stamp_ms(m)
            if stamp is not None and stamp > ep.newest_stamp_ms and m.get_msgId() != mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP:
                ep.newest_stamp_ms = stamp
            if decoder is None:
                self.counters[f"{ep.name}: ignored {m.get_type()}"] += 1
                continue
            topic = decoder(m)
            if isinstance(topic, decode.Rejected):
                self.counters[f"{ep.name}: rejected {m.get_type()} ({topic.reason})"] += 1
                continue
            out.append(Received(i, m.get_srcSystem(), m.get_srcComponent(), topic, stamp))

    def _parse(self, ep: Endpoint, data: bytes) -> list[mavlink.MAVLink_message]:
        p = ep.parser
        if not ep.stream:  # a datagram holds whole frames: start afresh
            p.buf, p.buf_index, p.expected_length, p.have_prefix_error = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2, False
        try:
            msgs = p.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - anything the codec raises is a malformed datagram
            self.counters[f"{ep.name}: malformed"] += 1
            return []
        if p.buf_len() > 0 and not ep.stream:
            self.counters[f"{ep.name}: malformed"] += 1
        return msgs

    def close(self) -> None:
        self._epoll.close()
        for e in self.endpoints:
            e.close()
