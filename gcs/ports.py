"""Free loopback UDP ports, for starting SITL processes beside whatever else runs here."""

from __future__ import annotations

import socket


def free_port_block(n: int, avoid: frozenset[int] | set[int] = frozenset()) -> int:
    """A base port such that base .. base+n-1 are free for UDP on 127.0.0.1."""
    for _ in range(200):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base = probe.getsockname()[1]
        probe.close()
        if base + n > 65535 or any(p in avoid for p in range(base, base + n)):
            continue
        socks = []
        try:
            for p in range(base, base + n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP port block")


def sitl_port_bases(n: int) -> tuple[int, int, int, int, int, int]:
    """Free, disjoint ports for a SITL of n vehicles: (onboard bind base, onboard remote base,
    GCS bind base, GCS remote port, mocap bind port, mocap remote port)."""
    used: set[int] = set()
    bases = []
    for size in (n, n, n, 1, 1, 1):
        bases.append(free_port_block(size, used))
        used |= set(range(bases[-1], bases[-1] + size))
    return tuple(bases)
