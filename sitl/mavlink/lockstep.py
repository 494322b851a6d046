"""Answers to stamped telemetry: the lockstep companions of one vehicle, and the latency.

A setpoint stamped with a telemetry time answers that telemetry (README, "Lockstep"). In
lockstep, the first answer to the newest stamped telemetry makes its sender a lockstep
peer; the SITL's pacing waits for every peer's answer to the newest stamp
(`sitl.runtime.pacing`). In every pace, the wall time between a stamp leaving and its
answer arriving is the telemetry-to-setpoint latency.
"""

from __future__ import annotations

import time

from sitl.mavlink.link import Address

KEEP_STAMPS = 64  # stamps remembered for the latency, oldest dropped first


class Answers:
    def __init__(self, lockstep: bool):
        self.lockstep = lockstep
        self.peers: dict[Address, int] = {}  # companion -> newest time_boot_ms answered
        self.latency_s: list[float] = []
        self._sent_s: dict[int, float] = {}  # stamp -> wall time it left

    def sent(self, stamp_ms: int) -> None:
        self._sent_s[stamp_ms] = time.time()  # the clock of the kernel's arrival stamps
        if len(self._sent_s) > KEEP_STAMPS:
            self._sent_s.pop(next(iter(self._sent_s)))

    def answered(self, addr: Address, time_boot_ms: int, newest_stamp_ms: int, arrived_s: float) -> None:
        """An answer to the telemetry stamped time_boot_ms, arrived at arrived_s [Unix s]."""
        sent = self._sent_s.pop(time_boot_ms, None)
        if sent is not None:
            self.latency_s.append(arrived_s - sent)
        if not self.lockstep:
            return
        answered = self.peers.get(addr)
        if answered is None:
            if time_boot_ms == newest_stamp_ms:
                self.peers[addr] = time_boot_ms
        elif time_boot_ms > answered:
            self.peers[addr] = time_boot_ms

    def pending(self, newest_stamp_ms: int) -> list[Address]:
        """Lockstep peers that have not yet answered the newest stamped telemetry."""
        return [addr for addr, answered in self.peers.items() if answered < newest_stamp_ms]
