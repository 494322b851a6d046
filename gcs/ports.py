"""Free loopback UDP ports, for starting SITL processes beside whatever else runs here.

A port chosen here is usually bound only later, by a child process (the SITL, the companion,
PX4) that may first spend minutes compiling. Two things could take it in that window:

- another process binding port 0: the kernel hands out ports from the ephemeral range
  (`/proc/sys/net/ipv4/ip_local_port_range`), so ports are chosen below that range;
- another of our own pickers (a second test worker, a second `gcs run`): every port handed out
  stays reserved with a POSIX record lock on one byte of a per-user lock file, the byte at the
  port's number, until this process exits. The kernel drops the locks of a process that dies,
  so a crash leaves nothing stale. Within this process a cursor moves on past every port handed
  out, so two calls never give the same port before the range wraps. The cursor starts at a
  random place, as the kernel's own choice does, so that one run does not take the ports the
  run before it has just given up (a process of that run still closing could send to them).

A port is handed out only if it is unlocked (or locked by this process) and binds right now.
"""

from __future__ import annotations

import fcntl
import os
import secrets
import socket
import tempfile
from pathlib import Path

FIRST_PORT = 20000  # above the MAVLink and PX4 SITL defaults (4560, 14540-14600, 18570+)
LAST_PORT = 65535
EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")


def ephemeral_range(path: Path = EPHEMERAL_RANGE) -> tuple[int, int]:
    """The kernel's range for port-0 binds; Linux's default where the file is absent."""
    try:
        lo, hi = (int(v) for v in path.read_text().split())
    except (OSError, ValueError):
        return 32768, 60999
    return lo, hi


def candidate_ranges(ephemeral: tuple[int, int]) -> list[range]:
    """The ports from FIRST_PORT up that are outside the ephemeral range, largest first."""
    lo, hi = ephemeral
    ranges = [range(FIRST_PORT, min(lo, LAST_PORT + 1)), range(max(hi + 1, FIRST_PORT), LAST_PORT + 1)]
    return sorted((r for r in ranges if len(r) > 0), key=len, reverse=True)


class PortReservations:
    """Blocks of UDP ports on 127.0.0.1 reserved for this process (see the module docstring)."""

    def __init__(self, lock_path: Path, ranges: list[range], start: int | None = None):
        if not ranges:
            raise RuntimeError(f"no UDP ports from {FIRST_PORT} up lie outside the ephemeral range")
        self.ports = [p for r in ranges for p in r]
        self.lock_fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o600)
        self.pid = os.getpid()
        self.cursor = secrets.randbelow(len(self.ports)) if start is None else start

    def block(self, n: int) -> int:
        """A base port such that base .. base+n-1 are free, reserved and not handed out before
        by this process (until the cursor wraps)."""
        for _ in range(len(self.ports)):
            i = self.cursor
            self.cursor = (self.cursor + 1) % len(self.ports)
            base = self.ports[i]
            block = range(base, base + n)
            if i + n > len(self.ports) or self.ports[i + n - 1] != base + n - 1:
                continue
            if self._reserve(block) and _binds(block):
                self.cursor = (i + n) % len(self.ports)
                return base
        raise RuntimeError(f"no free block of {n} UDP ports outside the ephemeral range")

    def _reserve(self, block: range) -> bool:
        """Lock the block's bytes unless another process holds any of them."""
        try:
            fcntl.lockf(self.lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB, len(block), block.start, os.SEEK_SET)
        except OSError:
            return False
        return True


def _binds(block: range) -> bool:
    socks = []
    try:
        for p in block:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind(("127.0.0.1", p))
        return True
    except OSError:
        return False
    finally:
        for s in socks:
            s.close()


_reservations: PortReservations | None = None


def reservations() -> PortReservations:
    """This process's reservations, opened on first use (record locks belong to a process)."""
    global _reservations
    if _reservations is None or _reservations.pid != os.getpid():
        lock = Path(tempfile.gettempdir()) / f"flightbridge-udp-ports-{os.getuid()}.lock"
        _reservations = PortReservations(lock, candidate_ranges(ephemeral_range()))
    return _reservations


def free_port_block(n: int) -> int:
    """A base port such that base .. base+n-1 are free for UDP on 127.0.0.1 and stay reserved
    for this process's children to bind."""
    return reservations().block(n)


def sitl_port_bases(n: int) -> tuple[int, int, int, int, int, int]:
    """Free, disjoint ports for a SITL of n vehicles: (onboard bind base, onboard remote base,
    GCS bind base, GCS remote port, mocap bind port, mocap remote port). The GCS block has one
    port more: a payload's own system binds GCS bind base + n."""
    return tuple(free_port_block(size) for size in (n, n, n + 1, 1, 1, 1))
