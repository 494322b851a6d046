"""What a running scenario is doing, from the vehicles' own MAVLink, shown as one status line.

`FleetStatus` watches the GCS-port traffic (the tlog recorder tells it of every frame): each
PX4 vehicle's HEARTBEAT gives its phase (PX4's custom_mode: main mode << 16, sub mode << 24;
armed from base_mode) and its stamped messages the simulated time. `StatusLine` shows a
line of text: rewritten in place on a terminal, printed as a plain line every `period_s`
otherwise (CI logs), so that long runs never look hung.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, TextIO

from pymavlink.dialects.v20 import common as mavlink

# PX4's main modes and AUTO sub modes (px4_custom_mode.h)
PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 4, 6
PX4_AUTO_TAKEOFF, PX4_AUTO_RTL, PX4_AUTO_LAND = 2, 5, 6
#: a vehicle's phase as the status line names it, in the order a flight goes through them
PHASES = ("preflight", "taking off", "mission", "holding", "landing", "landed")


def vehicle_phase(armed: bool, was_armed: bool, custom_mode: int) -> str:
    """One of PHASES from a PX4 HEARTBEAT (and whether the vehicle was armed before)."""
    if not armed:
        return "landed" if was_armed else "preflight"
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    if main == PX4_MAIN_OFFBOARD:
        return "mission"
    if main == PX4_MAIN_AUTO and sub == PX4_AUTO_TAKEOFF:
        return "taking off"
    if main == PX4_MAIN_AUTO and sub in (PX4_AUTO_LAND, PX4_AUTO_RTL):
        return "landing"
    return "holding"


@dataclass(frozen=True)
class FleetView:
    sim_time_s: float  # the newest simulated time any vehicle stamped
    phases: dict[int, str]  # sysid -> phase
    first_wall_s: dict[str, float]  # phase -> the clock when the first vehicle entered it

    def summary(self) -> str:
        """'mission 3' or 'taking off 1, mission 2': how many vehicles are in each phase."""
        if not self.phases:
            return "no vehicle seen yet"
        counts = [(p, sum(1 for q in self.phases.values() if q == p)) for p in PHASES]
        return ", ".join(f"{p} {n}" for p, n in counts if n)


class FleetStatus:
    """Fed every decoded message from the GCS port (any thread); `view()` reads it."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._lock = threading.Lock()
        self._sim_ms = 0
        self._phases: dict[int, str] = {}
        self._armed_once: set[int] = set()
        self._first: dict[str, float] = {}

    def observe(self, time_boot_ms: int | None, heartbeat: mavlink.MAVLink_heartbeat_message | None) -> None:
        """A frame from the GCS port: its time_boot_ms (None: it has none), and the message
        itself if it is a HEARTBEAT."""
        with self._lock:
            if time_boot_ms is not None:
                self._sim_ms = max(self._sim_ms, time_boot_ms)
            if heartbeat is None or heartbeat.autopilot != mavlink.MAV_AUTOPILOT_PX4:
                return
            sysid = heartbeat.get_srcSystem()
            armed = bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            phase = self._phases[sysid] = vehicle_phase(armed, sysid in self._armed_once, heartbeat.custom_mode)
            self._first.setdefault(phase, self.clock())
            if armed:
                self._armed_once.add(sysid)

    def view(self) -> FleetView:
        with self._lock:
            return FleetView(self._sim_ms * 1e-3, dict(sorted(self._phases.items())), dict(self._first))


class StatusLine:
    """A status line for long work: `show(text)` rewrites it on a terminal and prints it at most
    every period_s elsewhere; `say(text)` prints a line of its own; `close()` ends the line."""

    def __init__(self, stream: TextIO = sys.stdout, period_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic, tty: bool | None = None):
        self.stream = stream
        self.period_s = period_s
        self.clock = clock
        self.tty = stream.isatty() if tty is None else tty
        self._shown = ""
        self._next = clock()

    def show(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r" + text.ljust(len(self._shown)))
            self.stream.flush()
            self._shown = text
            return
        now = self.clock()
        if now >= self._next:
            self.stream.write(text + "\n")
            self.stream.flush()
            self._next = now + self.period_s

    def say(self, text: str) -> None:
        self.close()
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()
        self._shown = ""
