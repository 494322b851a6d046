"""A serial MAVLink link (a flight controller's TELEM port, or a pseudo-terminal in tests).

`serial:///dev/ttyUSB0:921600` opens the device raw (8N1, no flow control) at that baud rate.
The same interface as `UdpLink` (`receive`, `queue`, `send_to`, `flush`, `learn`, `fileno`, `close`): a
serial line is a byte stream, so `receive` cuts what arrived into whole MAVLink frames (a
partial frame waits for the rest) and hands each on as if it were a datagram; bytes that are
no frame are handed on as they are, for the decoder to count as malformed.
"""

from __future__ import annotations

import os
import termios
import time
import tty

from pymavlink.dialects.v20 import common as mavlink

SERIAL_PEER = ("serial", 0)


def parse_serial_url(url: str) -> tuple[str, int]:
    """'serial:///dev/ttyUSB0:921600' -> ('/dev/ttyUSB0', 921600)."""
    scheme, sep, rest = url.partition("://")
    path, _, baud = rest.rpartition(":")
    if scheme != "serial" or not sep or not path.startswith("/") or not baud.isdigit():
        raise ValueError(f"{url!r} must look like serial:///dev/ttyUSB0:921600")
    if not hasattr(termios, f"B{baud}"):
        raise ValueError(f"{url!r}: {baud} is not a baud rate this system knows")
    return path, int(baud)


class SerialLink:
    def __init__(self, url: str):
        self.path, self.baud = parse_serial_url(url)
        self.fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        attrs = termios.tcgetattr(self.fd)
        speed = getattr(termios, f"B{self.baud}")
        attrs[4] = attrs[5] = speed  # ispeed, ospeed
        attrs[2] &= ~termios.CRTSCTS
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        self.remote = SERIAL_PEER
        self.peers: list = []
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._queue: list[bytes] = []
        self.send_errors = 0
        self.datagrams_sent = 0  # writes
        self.signer = None  # a `sitl.mavlink.signing.Signer`: every frame written is signed

    def fileno(self) -> int:
        return self.fd

    def learn(self, addr) -> None:
        """A serial line has one peer: nothing to learn."""

    def new_period(self) -> None:
        """A serial line is bounded by its baud rate: no budget to renew."""

    over_budget = 0

    def receive(self) -> list[tuple[bytes, tuple[str, int], float]]:
        """Every whole frame that has arrived, each as its own 'datagram', with the time it was read
        [Unix s] (`UdpLink.receive`'s)."""
        out = []
        while True:
            try:
                data = os.read(self.fd, 4096)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                self.send_errors += 1
                return out
            if not data:
                return out
            for m in self._parser.parse_buffer(data) or []:
                raw = m.data if isinstance(m, mavlink.MAVLink_bad_data) else m.get_msgbuf()
                out.append((bytes(raw), SERIAL_PEER, time.time()))

    def send_to(self, frame: bytes, addr) -> None:
        """The line's one peer is every requester."""
        self.queue(frame)

    def queue(self, frame: bytes) -> None:
        self._queue.append(frame if self.signer is None else self.signer.sign(frame))

    def flush(self) -> None:
        """Write the queued frames; what the line cannot take now is dropped and counted."""
        if not self._queue:
            return
        data = b"".join(self._queue)
        self._queue.clear()
        try:
            written = os.write(self.fd, data)
            self.datagrams_sent += 1
            if written < len(data):
                self.send_errors += 1
        except OSError:
            self.send_errors += 1

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
