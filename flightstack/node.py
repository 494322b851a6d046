"""The companion's main loop: link in, agents step, setpoints out, the fleet mission, the log.

Each vehicle is served as its telemetry arrives, not after every socket is drained: the
motion capture's waiting poses are routed, then the vehicle's datagrams (each topic to its
agent, mocap poses by the body's system id), its script advanced on its own clock, and it is
answered with its current setpoint, stamped with that telemetry's time (in lockstep this is
the answer the SITL waits for; in real time it is the setpoint stream). So vehicle 0's answer
does not wait for the others' processing, and in lockstep the companion works on vehicle 0
while the SITL still encodes vehicle 1. Vehicles nothing came from are advanced at the end of
the pass (their link checks). When every vehicle still
flying is holding in OFFBOARD, the node starts the mission for all of them at
once (a restarted companion resumes it: `Mission.resume`). A coupled fleet is flown as one
(`_fleet_policy`). It ends when every vehicle has landed, failed or been taken over by its
autopilot.

In lockstep the same scenario gives the same run bit for bit, however the datagrams of a
period arrive: the motion capture's poses are taken before each vehicle's telemetry (the
SITL sends them first), and the mission's fleet update runs once every vehicle still flying
has reached the same stamp, after the last answer, so that every answer of period k uses the
fleet state of period k - 1.

Vehicles with clocks of their own (`vehicle_clocks = "per_vehicle"`: real PX4) are put on
the fleet's clock by an offset measured when each is first heard; the fleet update then runs
every pass. Once a second of its clock each vehicle gets a TIMESYNC request (before its
answer); the answers measure the link (`flightstack.timesync`, in the manifest), they do not
steer the flight.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path
from typing import Callable, NamedTuple

from flightstack.agent import Agent, Phase
from flightstack.config import CompanionConfig
from flightstack.link import encode
from flightstack.link.impairment import seeded
from flightstack.link.mavlink_link import MavlinkLink
from flightstack.link.signing import read_key_file
from flightstack.link.spin import Spin
from flightstack.missions import FleetSettings, MissionRegistry, builtin_missions
from flightstack.timesync import TimeSync
from flightstack.topics import PoseMeasurement, Timesync, VehicleStatus

MISSION_LEAD_S = 0.5
PASS_S = 0.05  # the longest pass of `Companion.step` [s of wall time]
TIMESYNC_PERIOD_S = 1.0  # a TIMESYNC request to each vehicle every second of its clock
# one row per vehicle and log period, then the mission's columns; a mission may add rows of
# its own (sysid 0, phase its name, only the ref columns: a reference the mission also tracks)
VEHICLE_FIELDS = ("t_s", "sysid", "phase", "est_x_m", "est_y_m", "est_z_m", "est_vx_m_s", "est_vy_m_s", "est_vz_m_s",
                  "ref_x_m", "ref_y_m", "ref_z_m", "var_x_m2", "var_y_m2", "var_z_m2", "thrust", "nis",
                  "sp_qw", "sp_qx", "sp_qy", "sp_qz")
MISSION_ROW_SYSID = 0


class LogRow(NamedTuple):
    """A vehicle's log row as taken when it was answered (`Companion._write_log`)."""

    stamp_ms: int
    sys_id: int
    phase: str
    est_ref: tuple  # estimated position and velocity, reference position (ENU)
    var: list  # the position's variances
    thrust: float
    nis: float | None  # the mean NIS since the last row (None: no update)
    q: tuple  # the attitude setpoint
    mission_values: list  # the mission's columns, as text
    mission_rows: list  # the mission's extra rows: (name, ENU position)


class Companion:
    def __init__(self, cfg: CompanionConfig, log_path: Path | None = None, log_rate_hz: float = 50.0,
                 say: Callable[[str], None] = print, registry: MissionRegistry | None = None):
        self.cfg = cfg
        self.say = say
        names = [f"vehicle {i}" for i in range(cfg.n_vehicles)]
        urls = list(cfg.connections)
        if cfg.mocap:
            names.append("mocap")
            urls.append(cfg.mocap)
        self.link = MavlinkLink(urls, names, cfg.companion.sys_id, cfg.comp_id)
        for i in range(cfg.n_vehicles):  # [network.impairment] to_companion, as the SITL's links are seeded
            self.link.endpoints[i].inbound = seeded(cfg.impairment_of(i), cfg.impairment_seed, "to_companion", i)
        if cfg.signing_key_file is not None:
            self.link.sign_with(read_key_file(cfg.signing_key_file), cfg.n_vehicles)
        self.mocap_endpoint = cfg.n_vehicles if cfg.mocap else None
        mission_type = (registry or builtin_missions()).get(cfg.mission.kind)
        fleet = FleetSettings(cfg.n_vehicles, cfg.companion.control_rate_hz, cfg.scenario_dir)
        self.mission = mission_type(cfg.mission, fleet, say)
        self.agents = [
            Agent(i, cfg, self.mission, lambda msg, i=i: self.link.send(i, msg), lambda text, i=i: self._say_vehicle(i, text))
            for i in range(cfg.n_vehicles)
        ]
        self.timesync = [TimeSync() for _ in range(cfg.n_vehicles)]
        self._next_timesync_s = [-math.inf] * cfg.n_vehicles  # on each vehicle's clock
        self._own_clocks = cfg.companion.vehicle_clocks == "per_vehicle"
        self._clock_offsets_s: list[float | None] = [None if self._own_clocks else 0.0] * cfg.n_vehicles
        self._clock_ref: int | None = None
        self.mission_started = False
        self._fleet_updated_s = -math.inf  # the fleet clock of the last fleet update (one clock)
        self._fleet_stamps_ms: tuple[int, int] | None = None  # the newest stamp then, and its step from the one before
        self._prepared_ms: int | None = None  # the stamp `_prepare_next_period` last prepared for
        self.mission_t0_s: float | None = None
        self.exit_reason = "not run"
        self.log_fields = VEHICLE_FIELDS + self.mission.log_columns()
        self._log_file = open(log_path, "w", newline="") if log_path else None
        if self._log_file:
            self._log = csv.writer(self._log_file)
            self._log.writerow(self.log_fields)
            self._log_period_ms = int(round(1000.0 / log_rate_hz))
        self._logged_ms = [-1] * cfg.n_vehicles
        self._logged_nis = [0] * cfg.n_vehicles  # NIS values already averaged into the log
        self._rows: list[LogRow] = []  # taken, not yet written (`_flush_log`)
        self._rows_held_max = max(1, int(log_rate_hz)) * cfg.n_vehicles  # a second's rows
        self._spin = Spin()  # the links polled a little before a wait blocks

    def _say_vehicle(self, i: int, text: str) -> None:
        a = self.agents[i]
        who = f"sysid {a.sys_id}" if a.sys_id is not None else f"vehicle {i}"
        self.say(f"flightstack: {who} t={max(a.now, 0.0):.3f}: {text}")

    @property
    def finished(self) -> bool:
        return all(a.finished for a in self.agents)

    def run(self, should_stop: Callable[[], bool] = lambda: False, timeout_s: float = 1e9) -> int:
        """Fly until every vehicle is done (0) or any failed (1), or stopped (2); why in exit_reason."""
        end = time.monotonic() + timeout_s
        while not self.finished:
            if should_stop() or time.monotonic() > end:
                self.exit_reason = "stopped by a signal" if should_stop() else f"timed out after {timeout_s:g} s"
                return 2
            self.step(0.05)
        failed = [a for a in self.agents if a.phase != Phase.DONE]
        stopped = [a for a in self.agents if a.phase == Phase.DONE and a.aborted and not a.fault]
        faults = [a.fault for a in self.agents if a.fault]
        self.exit_reason = "; ".join(
            faults + [a.failure if a.phase == Phase.FAILSAFE else f"vehicle {a.index} failed: {a.failure}"
                      for a in failed]) or "every vehicle landed"
        if stopped:
            self.exit_reason += f"; vehicle(s) {', '.join(str(a.index) for a in stopped)} held and landed"
        return 0 if not (failed or stopped or faults) else 1

    def step(self, timeout_s: float) -> None:
        """One pass: serve each vehicle as its telemetry arrives (route what came, advance its
        script, answer it), then advance the vehicles nothing came from (their link checks).
        The pass ends when nothing more is waiting, when the fleet has finished (so that the
        run ends in the period it finishes, however fast the SITL answers) or after PASS_S of
        wall time (so that `run` checks for a signal)."""
        served: set[int] = set()
        end = time.monotonic() + PASS_S
        if not self.link.ready(0.0):  # nothing to answer: the time for the next period's work, and the log's
            self._prepare_next_period()
            if self._rows:
                self._flush_log()
        elif len(self._rows) >= self._rows_held_max:
            self._flush_log()  # a second's rows held
        ready = self._spin.ready(self.link.ready, timeout_s)
        while ready:
            # the SITL sends a period's poses before its telemetry: with a vehicle's telemetry
            # readable, the poses of that period are too (one socket buffer each)
            if self.mocap_endpoint in ready:
                self._route(self.link.receive(self.mocap_endpoint))
            for i in ready:
                if i != self.mocap_endpoint:
                    self._route(self.link.receive(i))
                    self._serve([i])
                    served.add(i)
            if self.finished or time.monotonic() > end:
                break
            ready = self.link.ready(0.0)
        rest = [i for i in range(len(self.agents)) if i not in served]
        if rest:  # (served all: the fleet's checks have run in the pass)
            self._serve(rest)

    def _route(self, received: list) -> None:
        """Hand each topic to its vehicle's agent (mocap poses by the body's system id)."""
        for r in received:
            if r.endpoint == self.mocap_endpoint:
                if isinstance(r.topic, PoseMeasurement) and r.topic.part == 0:
                    agent = next((a for a in self.agents if a.sys_id == r.topic.sys_id), None)
                    if agent is not None:
                        agent.on_pose(r.topic)
                    else:
                        self.mission.on_body_pose(r.topic)
                continue
            agent = self.agents[r.endpoint]
            if isinstance(r.topic, Timesync):
                if r.topic.tc1_ns != 0 and r.src_system == agent.sys_id:
                    self.timesync[agent.index].answer(r.topic.ts1_ns, r.topic.tc1_ns, time.monotonic_ns())
                continue
            if isinstance(r.topic, VehicleStatus) and agent.sys_id is None:
                agent.sys_id = r.src_system
            if agent.sys_id is not None and r.src_system == agent.sys_id:
                agent.on_topic(r.topic)

    def _serve(self, indices: list[int]) -> None:
        """Advance these vehicles' scripts on their clocks, answer those whose telemetry advanced,
        and run the mission's fleet update once the fleet has completed a period."""
        stamps = [e.newest_stamp_ms for e in self.link.endpoints[: len(self.agents)]]
        clocks = self._fleet_clocks(stamps)
        fleet_now = max(clocks)
        for i in indices:
            if clocks[i] > -math.inf:
                self.agents[i].advance(clocks[i], fleet_now)
        self._start_mission_when_ready()
        for i in indices:
            agent, stamp = self.agents[i], stamps[i]
            if stamp > agent.answered_ms and self._clock_offsets_s[i] is not None:
                self._request_timesync(agent)
                agent.answer(stamp)
                self._write_log(agent, stamp)
        if self._own_clocks:
            if indices:
                self._fleet_policy()
                self.mission.fleet_update(fleet_now, self.agents)
        # (all() from the last vehicle: in lockstep the vehicles are served in order, the last one last)
        elif fleet_now > self._fleet_updated_s and all(a.now == fleet_now for a in reversed(self.agents) if not a.finished):
            self._fleet_updated_s = fleet_now
            newest = max(stamps)
            self._fleet_stamps_ms = (newest, newest - self._fleet_stamps_ms[0] if self._fleet_stamps_ms else 0)
            self._fleet_policy()
            self.mission.fleet_update(fleet_now, self.agents)

    def _prepare_next_period(self) -> None:
        """The mission's work for the next period (`Mission.prepare`), once the fleet has
        completed one, at the time it will come with if the stamps go on in the same steps (in
        lockstep they do; a wrong guess costs the work and nothing else). One shared clock only."""
        if self._fleet_stamps_ms is None or self._fleet_stamps_ms[0] == self._prepared_ms:
            return
        newest, step = self._fleet_stamps_ms
        self._prepared_ms = newest
        if step > 0:
            self.mission.prepare((newest + step) * 1e-3)  # as `_fleet_clocks` gives a stamp

    def _fleet_policy(self) -> None:
        """A coupled fleet (a tethered payload, `Mission.coupled`) takes off only when every vehicle
        of it is ready to, and one vehicle's failure or failsafe stops the mission for all: those
        on the ground stay there, those flying hold, then land (docs/faults.md, "Fault policy")."""
        if not self.mission.coupled:
            return
        down = next((a for a in self.agents if a.phase in (Phase.FAILED, Phase.FAILSAFE) or a.fault), None)
        if down is not None:
            who = f"sysid {down.sys_id}" if down.sys_id is not None else f"vehicle {down.index}"
            for a in self.agents:
                a.abort(f"the fleet is coupled and {who} is out ({down.failure or down.fault})")
        elif all(a.phase == Phase.PREFLIGHT or a.cleared_for_takeoff for a in self.agents):
            for a in self.agents:
                a.cleared_for_takeoff = True
            if all(a.phase == Phase.ARMED or a.cleared_to_climb for a in self.agents):
                for a in self.agents:
                    a.cleared_to_climb = True

    def _request_timesync(self, agent: Agent) -> None:
        """Once a second of the vehicle's clock, a TIMESYNC request (`flightstack.timesync`), sent
        before its answer: on the vehicle's clock, not the wall's, so that in lockstep what goes
        to the SITL, and in what order, is the same every run (an impaired link's draws too)."""
        if agent.sys_id is None or agent.finished or agent.now < self._next_timesync_s[agent.index]:
            return
        self._next_timesync_s[agent.index] = agent.now + TIMESYNC_PERIOD_S
        self.link.send(agent.index, encode.timesync_request(time.monotonic_ns()))

    def _fleet_clocks(self, stamps_ms: list[int]) -> list[float]:
        """Each vehicle's newest stamp on the fleet's clock [s] (-inf: none yet). With one shared
        clock that is the stamp itself; with per-vehicle clocks the first vehicle heard sets the
        fleet's clock, and each other's offset is measured when it is first heard, against that
        vehicle's newest stamp (both arrived within the same pass)."""
        if self._own_clocks:
            ref = self._clock_ref
            if ref is None:
                ref = self._clock_ref = next((i for i, s in enumerate(stamps_ms) if s >= 0), None)
                if ref is not None:
                    self._clock_offsets_s[ref] = 0.0
            for i, s in enumerate(stamps_ms):
                if s >= 0 and self._clock_offsets_s[i] is None:
                    self._clock_offsets_s[i] = (s - stamps_ms[ref]) * 1e-3
                    self.say(f"flightstack: vehicle {i}'s clock is {self._clock_offsets_s[i]:+.3f} s from the fleet's")
        return [s * 1e-3 - off if s >= 0 and off is not None else -math.inf
                for s, off in zip(stamps_ms, self._clock_offsets_s)]

    def _start_mission_when_ready(self) -> None:
        if self.mission_started or not all(a.phase == Phase.READY or a.finished for a in self.agents):
            return
        flying = [a for a in self.agents if not a.finished]
        if not flying:
            return
        now = max(a.now for a in flying)
        taken_over = any(a.taken_over for a in flying)
        if not self.mission.ready_to_go(now):
            return  # the fleet holds until it is ready to go (a payload swinging from the takeoff)
        t0 = now + MISSION_LEAD_S
        end = self.mission.resume(flying, t0) if taken_over else None
        if end is None:
            end = self.mission.start(flying, t0)
        for a in flying:
            a.start_mission()
        self.mission_started, self.mission_t0_s = True, t0
        self.say(f"flightstack: mission started for {len(flying)} vehicle(s) at t={t0:.3f}, ends at t={end:.3f}")

    def _write_log(self, agent: Agent, stamp_ms: int) -> None:
        """Take the vehicle's log row (every log period): its values now, formatted and written
        by `_flush_log` once nothing is waiting on the links, so that the text work of a period
        whose rows are all due at once (every vehicle's stamp is the same) does not delay the
        answers to the vehicles after this one."""
        if self._log_file is None or agent.sys_id is None:
            return
        if stamp_ms - self._logged_ms[agent.index] < self._log_period_ms:
            return
        est = agent.estimate()
        ref = agent.tracked_reference() if agent.hold is not None else None
        if est is None:
            return
        self._logged_ms[agent.index] = stamp_ms
        r = ref.position_enu_m if ref is not None else (float("nan"),) * 3
        nis = agent.estimator.nis[self._logged_nis[agent.index]:]
        self._logged_nis[agent.index] = len(agent.estimator.nis)
        self._rows.append(LogRow(stamp_ms, agent.sys_id, agent.phase.value,
                                 (*est.position_enu_m, *est.velocity_enu_m_s, *r), est.P.diagonal()[0:3].tolist(),
                                 agent.setpoint.thrust, sum(nis) / len(nis) if nis else None,
                                 tuple(agent.setpoint.q_enu_flu), self.mission.log_values(agent.index),
                                 [(name, tuple(r)) for name, r in self.mission.log_rows(agent)]))

    def _flush_log(self) -> None:
        """Write the log rows taken since the last flush."""
        ref_at = self.log_fields.index("ref_x_m")
        for row in self._rows:
            t = f"{row.stamp_ms * 1e-3:.3f}"
            self._log.writerow([t, row.sys_id, row.phase, *(f"{x:.6f}" for x in row.est_ref),
                                *(f"{x:.3e}" for x in row.var), f"{row.thrust:.5f}",
                                f"{row.nis:.4f}" if row.nis is not None else "nan",
                                *(f"{x:.6f}" for x in row.q), *row.mission_values])
            for name, r in row.mission_rows:
                self._log.writerow([t, MISSION_ROW_SYSID, name, *("nan",) * (ref_at - 3),
                                    *(f"{x:.6f}" for x in r), *("nan",) * (len(self.log_fields) - ref_at - 3)])
        self._rows.clear()

    def close(self) -> None:
        self.link.close()
        if self._log_file:
            self._flush_log()
            self._log_file.close()
            self._log_file = None
