"""The companion's main loop: link in, agents step, setpoints out, the fleet mission, the log.

Each pass: drain every socket; route each topic to its vehicle's agent (mocap
poses by the body's system id); advance every agent's script on its own clock;
answer every vehicle whose telemetry advanced with its current setpoint,
stamped with that telemetry's time (in lockstep this is the answer the SITL
waits for; in real time it is the setpoint stream). When every vehicle still
flying is holding in OFFBOARD, the node starts the mission for all of them at
once. It ends when every vehicle has landed or failed.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Callable

import numpy as np

from flightstack.agent import Agent, Mission, Phase
from flightstack.config import CompanionConfig
from flightstack.control.base import Reference
from flightstack.control.formation_damping import FormationDamping
from flightstack.control.load_sharing import LoadSharing, cable_force_enu
from flightstack.link.mavlink_link import MavlinkLink
from flightstack.missions import (
    make_transport_plan,
    square_references,
    transport_payload_reference,
    transport_references,
)
from flightstack.manipulator_flight import manipulator_references
from flightstack.swing_flight import swing_references, trajectory_start_s
from flightstack.topics import PoseMeasurement, VehicleStatus

MISSION_LEAD_S = 0.5
# one row per vehicle and log period; with a transport mission also one for the payload's
# reference while it is carried (plan and hold; sysid 0, phase "payload", only the ref columns)
VEHICLE_FIELDS = ("t_s", "sysid", "phase", "est_x_m", "est_y_m", "est_z_m", "est_vx_m_s", "est_vy_m_s", "est_vz_m_s",
                  "ref_x_m", "ref_y_m", "ref_z_m", "var_x_m2", "var_y_m2", "var_z_m2", "thrust", "nis",
                  "sp_qw", "sp_qx", "sp_qy", "sp_qz")
# with a swing mission (paper 001) the swing estimate and the uncorrected reference xi_r (ref_*
# is what the controller tracks: xi_D where the correction acts)
SWING_FIELDS = ("theta_x_rad", "theta_y_rad", "dtheta_x_rad_s", "dtheta_y_rad_s",
                "var_theta_x_rad2", "var_theta_y_rad2", "cov_theta_xy_rad2", "xr_x_m", "xr_y_m", "xr_z_m")
# with a manipulator mission (paper 003) the centre-of-gravity estimate (body, z-up) and the grasped mass
MANIPULATOR_FIELDS = ("cog_x_flu_m", "cog_y_flu_m", "cog_z_flu_m", "grasped_kg", "grasped_sigma_kg")
LOG_FIELDS = VEHICLE_FIELDS + SWING_FIELDS + MANIPULATOR_FIELDS
PAYLOAD_ROW_SYSID = 0


class Companion:
    def __init__(self, cfg: CompanionConfig, log_path: Path | None = None, log_rate_hz: float = 50.0,
                 say: Callable[[str], None] = print):
        self.cfg = cfg
        self.say = say
        names = [f"vehicle {i}" for i in range(cfg.n_vehicles)]
        urls = list(cfg.connections)
        if cfg.mocap:
            names.append("mocap")
            urls.append(cfg.mocap)
        self.link = MavlinkLink(urls, names, cfg.sys_id, cfg.comp_id)
        self.mocap_endpoint = cfg.n_vehicles if cfg.mocap else None
        self.agents = [
            Agent(i, cfg, lambda msg, i=i: self.link.send(i, msg), lambda text, i=i: self._say_vehicle(i, text))
            for i in range(cfg.n_vehicles)
        ]
        self.mission_started = False
        self.plan = None
        self._mission_t0 = 0.0
        self._payload_start = None
        self.damping: FormationDamping | None = None
        self.sharing: LoadSharing | None = None
        self._base_refs: list | None = None  # the transport references before the damping's and sharing's shifts
        self._share_offsets = np.zeros((cfg.n_vehicles, 3))
        self._next_formation_s = 0.0
        self.payload_position: np.ndarray | None = None
        if cfg.mission.kind == "transport" and cfg.mission.damping.gamma_theta > 0.0:
            self.damping = FormationDamping(cfg.mission.damping, cfg.mission.payload_mass_kg)
        if cfg.mission.kind == "transport" and cfg.mission.load_sharing_m_per_n > 0.0:
            self.sharing = LoadSharing(cfg.n_vehicles, cfg.mission.load_sharing_m_per_n)
        if cfg.mission.kind == "transport":
            self.plan = make_transport_plan(cfg.mission)
            T = self.plan.tensions_n
            self.say(f"flightstack: transport plan: {self.plan.end_s:.2f} s through {len(cfg.mission.waypoints_m)} "
                     f"waypoints, planned tensions {T.min():.2f} .. {T.max():.2f} N")
        self._log_file = open(log_path, "w", newline="") if log_path else None
        if self._log_file:
            self._log = csv.writer(self._log_file)
            self._log.writerow(LOG_FIELDS)
            self._log_period_ms = int(round(1000.0 / log_rate_hz))
        self._logged_ms = [-1] * cfg.n_vehicles
        self._logged_nis = [0] * cfg.n_vehicles  # NIS values already averaged into the log

    def _say_vehicle(self, i: int, text: str) -> None:
        a = self.agents[i]
        who = f"sysid {a.sys_id}" if a.sys_id is not None else f"vehicle {i}"
        self.say(f"flightstack: {who} t={max(a.now, 0.0):.3f}: {text}")

    @property
    def finished(self) -> bool:
        return all(a.finished for a in self.agents)

    def run(self, should_stop: Callable[[], bool] = lambda: False, timeout_s: float = 1e9) -> int:
        """Fly until every vehicle is done (0) or any failed (1), or stopped (2)."""
        end = time.monotonic() + timeout_s
        while not self.finished:
            if should_stop() or time.monotonic() > end:
                return 2
            self.step(0.05)
        return 0 if all(a.phase == Phase.DONE for a in self.agents) else 1

    def step(self, timeout_s: float) -> None:
        """One pass: route what arrived, then advance and answer each vehicle whose telemetry advanced."""
        received = self.link.poll(timeout_s)
        for r in received:
            if r.endpoint == self.mocap_endpoint:
                if isinstance(r.topic, PoseMeasurement) and r.topic.part == 0:
                    agent = next((a for a in self.agents if a.sys_id == r.topic.sys_id), None)
                    if agent is not None:
                        agent.on_pose(r.topic)
                    elif self.damping is not None and r.topic.sys_id == self.cfg.mission.payload_sys_id:
                        self.payload_position = r.topic.position_enu_m
                continue
            agent = self.agents[r.endpoint]
            if isinstance(r.topic, VehicleStatus) and agent.sys_id is None:
                agent.sys_id = r.src_system
            if agent.sys_id is not None and r.src_system == agent.sys_id:
                agent.on_topic(r.topic)
        stamps = [e.newest_stamp_ms for e in self.link.endpoints[: len(self.agents)]]
        fleet_now = max(stamps) * 1e-3
        for agent, stamp in zip(self.agents, stamps):
            if stamp >= 0:
                agent.advance(stamp * 1e-3, fleet_now)
        self._start_mission_when_ready()
        self._update_formation(fleet_now)
        for agent, stamp in zip(self.agents, stamps):
            if stamp > agent.answered_ms:
                agent.answer(stamp)
                self._write_log(agent, stamp)

    def _start_mission_when_ready(self) -> None:
        if self.mission_started:
            return
        flying = [a for a in self.agents if a.phase != Phase.FAILED]
        if not flying or not all(a.phase == Phase.READY for a in flying):
            return
        m = self.cfg.mission
        t0 = max(a.now for a in flying) + MISSION_LEAD_S
        holds = [a.hold for a in flying]
        if self.plan is not None and len(flying) < len(self.agents):
            self.say("flightstack: a vehicle of the transport failed: the others hold, then land")
            refs, end = [lambda t, h=h: h for h in holds], t0
        elif self.plan is not None:
            for a in flying:
                for name, planned in (("VEH_MASS", m.vehicle_mass_kg), ("VEH_THR_MAX", m.thrust_max_n)):
                    if abs(a.params[name] - planned) > 0.05 * planned:
                        a._log(f"warning: {name} = {a.params[name]:g}, the plan assumed {planned:g}")
            refs, end, self._payload_start = transport_references(self.plan, m, holds, t0)
            if self.damping is not None or self.sharing is not None:
                self._base_refs = refs
                refs = [lambda t, i=i, base=base: self._shifted(i, base(t)) for i, base in enumerate(refs)]
        elif m.kind == "manipulator":
            refs, end, t_traj = manipulator_references(m, holds, t0)
            flying[0].manip.trajectory_t0 = t_traj
            self.say(f"flightstack: manipulator mission: paper's t = 0 at t={t_traj:.3f}, compensation "
                     f"{m.compensation}")
        elif m.kind == "swing":
            refs, end = swing_references(m, holds, t0)
            flying[0].swing.trajectory_t0 = trajectory_start_s(m, t0)
            self.say(f"flightstack: swing mission: paper's t = 0 at t={flying[0].swing.trajectory_t0:.3f}, "
                     f"correction {'on' if m.correction else 'off'} after it")
        else:
            refs, end = square_references(m, holds, t0)
        for a, reference in zip(flying, refs):
            a.mission = Mission(reference, end)
        self._mission_t0 = t0
        self.mission_started = True
        self.say(f"flightstack: mission started for {len(flying)} vehicle(s) at t={t0:.3f}, ends at t={end:.3f}")

    def _carried(self, tau: float) -> bool:
        """Whether the transport's payload is carried tau after the mission's start (approach,
        plan and hold; not the put-down)."""
        m = self.cfg.mission
        return self.plan is not None and 0.0 <= tau <= m.approach_s + self.plan.end_s + m.hold_s

    def _shifted(self, i: int, reference: Reference) -> Reference:
        """Vehicle i's transport reference with the formation's damping and load-sharing shifts."""
        if self.damping is not None:
            reference = self.damping.shift(reference)
        return Reference(reference.position_enu_m + self._share_offsets[i], reference.velocity_enu_m_s,
                         reference.acceleration_enu_m_s2, reference.yaw_rad)

    def _update_formation(self, now_s: float) -> None:
        """The transport formation's shifts, once per control period: paper 001's correction on
        the formation (plan and hold; decaying otherwise) and the internal tensions to the
        plan's (while every vehicle flies the carry; held after it)."""
        if self._base_refs is None or now_s < self._next_formation_s:
            return
        self._next_formation_s = now_s + 1.0 / self.cfg.control_rate_hz - 1e-9
        m, tau = self.cfg.mission, now_s - self._mission_t0
        flying = [(a, ref(a.now).position_enu_m) for a, ref in zip(self.agents, self._base_refs)
                  if a.phase == Phase.MISSION]
        carried = self._carried(tau) and bool(flying)
        r_pd = transport_payload_reference(self.plan, m, tau, self._payload_start)[0] if carried else None
        if self.damping is not None:
            if carried and self.payload_position is not None:
                error = np.mean([a.estimate().position_enu_m - r for a, r in flying], axis=0)
                self.damping.update(now_s, self.payload_position, r_pd + error)
            else:
                self.damping.update(now_s, None, None)
        if self.sharing is not None and carried and len(flying) == len(self.agents):
            q = np.array([(r - r_pd) / np.linalg.norm(r - r_pd) for _, r in flying])
            forces = []
            for a, _ in flying:
                est = a.estimate()
                forces.append(cable_force_enu(a.params["VEH_MASS"], est.q_enu_flu, a.estimator.last_imu.accel_flu_m_s2,
                                              est.accel_bias_flu, a.setpoint.thrust * a.params["VEH_THR_MAX"]))
            delta = self.sharing.update(now_s, np.array(forces), q, self.plan.tensions_at(tau - m.approach_s))
            self._share_offsets = delta[:, None] * q

    def _write_log(self, agent: Agent, stamp_ms: int) -> None:
        if self._log_file is None or agent.sys_id is None:
            return
        if stamp_ms - self._logged_ms[agent.index] < self._log_period_ms:
            return
        est = agent.estimate()
        ref = agent.tracked_reference() if agent.hold is not None else None
        if est is None:
            return
        self._logged_ms[agent.index] = stamp_ms
        p, v = est.position_enu_m, est.velocity_enu_m_s
        r = ref.position_enu_m if ref is not None else (float("nan"),) * 3
        var = np.diag(est.P)[0:3]
        nis = agent.estimator.nis[self._logged_nis[agent.index]:]
        self._logged_nis[agent.index] = len(agent.estimator.nis)
        self._log.writerow([f"{stamp_ms * 1e-3:.3f}", agent.sys_id, agent.phase.value,
                            *(f"{x:.6f}" for x in (*p, *v, *r)), *(f"{x:.3e}" for x in var),
                            f"{agent.setpoint.thrust:.5f}", f"{np.mean(nis):.4f}" if nis else "nan",
                            *(f"{x:.6f}" for x in agent.setpoint.q_enu_flu), *self._swing_columns(agent),
                            *self._manipulator_columns(agent)])
        tau = agent.now - self._mission_t0
        if agent.index == 0 and agent.phase == Phase.MISSION and self._carried(tau):
            r = transport_payload_reference(self.plan, self.cfg.mission, tau, self._payload_start)[0]
            ref_at = LOG_FIELDS.index("ref_x_m")
            self._log.writerow([f"{stamp_ms * 1e-3:.3f}", PAYLOAD_ROW_SYSID, "payload", *("nan",) * (ref_at - 3),
                                *(f"{x:.6f}" for x in r), *("nan",) * (len(LOG_FIELDS) - ref_at - 3)])

    @staticmethod
    def _manipulator_columns(agent: Agent) -> list[str]:
        m = agent.manip
        if m is None or m.joints is None:
            return ["nan"] * len(MANIPULATOR_FIELDS)
        return [f"{x:.6f}" for x in (*m.r_G_flu_m, m.grasped_kg, m.mass.sigma_kg)]

    @staticmethod
    def _swing_columns(agent: Agent) -> list[str]:
        s = agent.swing
        if s is None or not s.ekf.initialised:
            return ["nan"] * len(SWING_FIELDS)
        xr = s.reference_r.position_enu_m if s.reference_r is not None else (float("nan"),) * 3
        P = s.ekf.P
        return [f"{x:.6f}" for x in s.ekf.x] + [f"{x:.4e}" for x in (P[0, 0], P[1, 1], P[0, 1])] + \
            [f"{x:.6f}" for x in xr]

    def close(self) -> None:
        self.link.close()
        if self._log_file:
            self._log_file.close()
            self._log_file = None
