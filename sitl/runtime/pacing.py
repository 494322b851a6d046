"""How simulated time relates to wall time: real time, speed-up, lockstep, unpaced.

Real time / speed-up K: period k ends at wall time start + k T / K. While
waiting, incoming datagrams are handled as they arrive. If the process falls
more than `MAX_LAG_S` behind, the schedule restarts from now instead of
bursting to catch up.

Lockstep (README, "Lockstep"): every period's telemetry on the onboard link
carries a stamp (SYSTEM_TIME when no stamped stream is due); the next period starts
only when every lockstep companion has answered the newest stamped telemetry
it was sent: a SET_ATTITUDE_TARGET or
SET_POSITION_TARGET_LOCAL_NED whose time_boot_ms equals that telemetry's
time_boot_ms. A companion joins by sending such a setpoint and leaves when it
misses `lockstep_timeout_s` of wall time (announced by STATUSTEXT). While not
every vehicle has a lockstep companion, `lockstep_idle` decides: "wait"
freezes simulated time and repeats the current stamped telemetry on the
onboard links every `BEACON_PERIOD_S` (a HEARTBEAT on the GCS links every
`GCS_BEACON_EVERY`th time) so that companions can join at once (runs are then
deterministic from t = 0); "run" advances at the `speedup` pace, waiting for those that
have joined. Once time has started, "wait" needs only one vehicle in lockstep:
a companion that left one vehicle (it gave up on it) does not freeze the
others; with none left time freezes again until a companion joins (a restarted one).

While it waits for the answers, a lockstep SITL polls its links for up to `SPIN_S` before it
blocks (`Spin`): an answer that comes soon is read at once, instead of ~40 us after it arrived,
when the kernel has woken the process. A poll that found nothing makes the next waits block at once, twice
as many each time (up to `SPIN_BACKOFF_MAX`) until a poll finds something again, so that a
machine with more busy processes than cores (where the peer cannot answer while this one
spins) loses little to it.

Unpaced: as fast as the machine can, handling traffic between periods.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.runtime.fleet import Fleet
from sitl.scenario import PaceSettings

MAX_LAG_S = 0.25
BEACON_PERIOD_S = 0.01  # a joining companion waits for the next one: its start-up counts in a run's wall time
GCS_BEACON_EVERY = 10  # a ground station sees the waiting vehicles' HEARTBEAT every 0.1 s, as before
#: the longest single wait for traffic: a signal (which only sets should_stop, and after which
#: the interrupted wait resumes, PEP 475) is acted on within it, whatever lockstep_timeout_s is
STOP_CHECK_S = 0.05
SPIN_S = 0.0005  # a lockstep wait's polling before it blocks [s of wall time]
SPIN_BACKOFF_MAX = 64  # the most waits that block at once after polls that found nothing


@dataclass
class Spin:
    """Polling for traffic for a short while before blocking on it (see the module's docstring)."""

    spin_s: float = SPIN_S
    backoff: int = 1  # waits that block at once after the next poll that finds nothing
    skip: int = 0  # waits left that block at once

    def poll(self, fleet: Fleet, clock: Callable[[], float]) -> bool:
        """Handle what arrives within spin_s, polling; False if nothing did (or this wait skips it)."""
        if self.skip > 0:
            self.skip -= 1
            return False
        end = clock() + self.spin_s
        while True:
            if fleet.poll(0.0):
                self.backoff = 1
                return True
            if clock() >= end:
                self.skip, self.backoff = self.backoff, min(2 * self.backoff, SPIN_BACKOFF_MAX)
                return False


def run(
    fleet: Fleet,
    pace: PaceSettings,
    duration_s: float,
    should_stop: Callable[[], bool],
    clock: Callable[[], float] = time.perf_counter,
) -> None:
    """Step the fleet until duration_s of simulated time (0: forever) or should_stop()."""
    tick_s = fleet.sim.tick_us * 1e-6
    lockstep = pace.mode == "lockstep"
    factor = pace.speedup if lockstep else pace.wall_factor
    end_us = int(duration_s * 1e6) if duration_s > 0 else None
    wall0, sim0 = clock(), fleet.t_us
    sim0_us = fleet.t_us  # before it: every vehicle must join ("wait")
    next_beacon, beacons = wall0, 0
    spin = Spin()
    while not should_stop() and (end_us is None or fleet.t_us < end_us):
        joined = [bool(ep.answers.peers) for ep in fleet.endpoints] if lockstep else []
        everyone = pace.lockstep_idle == "wait" and fleet.t_us == sim0_us
        if lockstep and (all(joined) if everyone else any(joined)):
            fleet.step()
            _wait_for_lockstep(fleet, pace.lockstep_timeout_s, clock, should_stop, spin)
            wall0, sim0 = clock(), fleet.t_us
            continue
        if lockstep and pace.lockstep_idle == "wait":
            now = clock()
            if now >= next_beacon:
                fleet.beacon(gcs=beacons % GCS_BEACON_EVERY == 0)
                next_beacon, beacons = now + BEACON_PERIOD_S, beacons + 1
            fleet.poll(max(0.0, min(next_beacon - now, tick_s)))
            wall0, sim0 = clock(), fleet.t_us
            continue
        fleet.step()
        if factor is None:
            continue
        deadline = wall0 + (fleet.t_us - sim0) * 1e-6 / factor
        now = clock()
        if now - deadline > MAX_LAG_S:
            wall0, sim0 = now, fleet.t_us
            continue
        while now < deadline and not should_stop():
            fleet.poll(min(deadline - now, tick_s))
            now = clock()


def _wait_for_lockstep(fleet: Fleet, timeout_s: float, clock, should_stop, spin: Spin) -> None:
    """Wait for every lockstep companion's answer; a vehicle whose companions have all answered
    runs its autopilot (commander and cascade) for the next period at once (`Simulation.tick`),
    while the others' companions are still working: the two processes then overlap instead of
    taking turns."""
    start = clock()
    while not should_stop():
        pending = []
        for i, ep in enumerate(fleet.endpoints):
            if fleet.sim.ticked(i):  # answered: it stays so until the next period (the stamp is fixed)
                ep.release(fleet.t_us)  # what its impaired link delivers meanwhile, acted on at once
                continue
            waiting = ep.lockstep_pending()
            if waiting:
                pending += [(ep, addr) for addr in waiting]
            elif ep.answers.peers:
                ep.release(fleet.t_us)  # an impaired link's setpoints due now, before the autopilot runs
                fleet.sim.tick(i, cascade_now=True)
        if not pending:
            return
        remaining = start + timeout_s - clock()
        if remaining <= 0.0:
            for ep, addr in pending:
                del ep.answers.peers[addr]
                ep.ap.messages.append(
                    (mavlink.MAV_SEVERITY_WARNING, f"Lockstep: {addr[0]}:{addr[1]} did not answer in {timeout_s:g} s, left lockstep")
                )
            return
        if not spin.poll(fleet, clock):
            fleet.poll(min(remaining, STOP_CHECK_S))
