"""Polling the links for a short while before a wait blocks on them.

In lockstep the SITL's next telemetry comes ~0.1 ms after the companion's answer, and a process
the kernel wakes for a datagram runs ~40 us after it came (this project's 2-core VMs): polling
for up to `SPIN_S` first reads it at once. A poll that found nothing makes the next waits block
at once, twice as many each time (up to `SPIN_BACKOFF_MAX`) until a poll finds something again:
in real time (4 ms between periods) or on a machine with more busy processes than cores (where
the peer cannot answer while this one spins) it seldom pays. The SITL's lockstep wait does the
same (`sitl.runtime.pacing.Spin`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

SPIN_S = 0.0005  # a wait's polling before it blocks [s of wall time]
SPIN_BACKOFF_MAX = 64  # the most waits that block at once after polls that found nothing


@dataclass
class Spin:
    spin_s: float = SPIN_S
    backoff: int = 1  # waits that block at once after the next poll that finds nothing
    skip: int = 0  # waits left that block at once

    def ready(self, link_ready: Callable[[float], list[int]], timeout_s: float,
              clock: Callable[[], float] = time.monotonic) -> list[int]:
        """link_ready(timeout_s) (the endpoints with something waiting), polled for up to spin_s
        before it is called to block."""
        if timeout_s <= 0.0:
            return link_ready(0.0)
        if self.skip > 0:
            self.skip -= 1
            return link_ready(timeout_s)
        end = clock() + min(self.spin_s, timeout_s)
        while not (ready := link_ready(0.0)):
            if clock() >= end:
                self.skip, self.backoff = self.backoff, min(2 * self.backoff, SPIN_BACKOFF_MAX)
                return link_ready(timeout_s)
        self.backoff = 1
        return ready
