"""The physics process's runtime: simulation + one MAVLink endpoint per vehicle + sockets.

`Fleet.step()` is one control period:

1. give the autopilots the current time and handle every datagram waiting,
2. run the autopilots and the physics (`Simulation.step_physics`),
3. send the motion-capture poses that are due, then sample the sensors
   (`Simulation.sample_sensors`) and send each vehicle's onboard telemetry, stamped
   with the new simulated time, each vehicle's sensors read just before it (mocap
   first, so that a lockstep companion has both when it answers the vehicle's
   period, and works on the poses while the sensors run), then every vehicle's
   GCS-link telemetry (the companion works on its first vehicles meanwhile),
4. append to the truth log if one is kept.

Pacing (wall clock, lockstep) is in `sitl.runtime.pacing`; this module only
offers `poll(timeout)` to wait for traffic.
"""

from __future__ import annotations

import csv
import math
import select
import time
from pathlib import Path

import numpy as np

from sitl.dynamics import cables
from sitl.dynamics import quadrotor as quad
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.cascade import CascadeBank
from sitl.autopilot.params import Parameters, default_specs
from sitl.mavlink.arm_telemetry import ArmTelemetry
from sitl.mavlink.cable_arm_telemetry import CableArmTelemetry
from sitl.geo import LocalFrame
from sitl.mavlink.endpoint import VehicleEndpoint
from sitl.mavlink.impairment import Impairment, seeded
from sitl.mavlink.link import UdpLink
from sitl.mavlink.mocap_stream import MocapFrameWriter, covariance
from sitl.mavlink.serial_link import SerialLink
from sitl.mavlink.signing import Signer, read_key_file
from sitl.mavlink.payload_telemetry import PayloadTelemetry
from sitl.mavlink.snapshot import Home, VehicleSnapshot
from sitl.runtime.setup import VehicleSetup
from sitl.runtime.simulation import Simulation
from sitl.scenario import Scenario, check_ports
from sitl.sensors.mocap import BodyId, Mocap, MocapCapture

TRUTH_LOG_FIELDS = ("t_s", "sysid", "x_ned_m", "y_ned_m", "z_ned_m", "vx_ned_m_s", "vy_ned_m_s", "vz_ned_m_s",
                    "qw", "qx", "qy", "qz", "tension_n", "thrust_n", "tau_x_frd_nm", "tau_y_frd_nm", "tau_z_frd_nm",
                    "cog_x_frd_m", "cog_y_frd_m", "cog_z_frd_m", "tau_ext_x_frd_nm",
                    "comp_raw_x_nm", "comp_raw_y_nm", "comp_x_nm", "comp_y_nm")


def arms_truth_log(truth_log: Path) -> Path:
    """Where the cable-driven arms' truth goes, beside the truth log: NAME_arms.csv."""
    return truth_log.with_name(f"{truth_log.stem}_arms.csv")


def arms_truth_fields(n_joints: int) -> tuple[str, ...]:
    """Per vehicle and row: the link and motor angles, the motors' torques, the rod's contact
    force on the pad (NED), the tool point (NED), the rod's centre (NED; nan without one)."""
    per = lambda name: tuple(f"{name}{j + 1}" for j in range(n_joints))  # noqa: E731
    return ("t_s", "sysid", *per("q_rad_"), *per("theta_rad_"), *per("tau_n_m_"), "fc_x_ned_n", "fc_y_ned_n",
            "fc_z_ned_n", "tool_x_ned_m", "tool_y_ned_m", "tool_z_ned_m", "rod_x_ned_m", "rod_y_ned_m", "rod_z_ned_m")


class Fleet:
    def __init__(self, scenario: Scenario, truth_log: Path | None = None, truth_log_rate_hz: float = 50.0):
        check_ports(scenario)
        self.scenario = scenario
        sim_cfg, net = scenario.sim, scenario.network
        self.autopilots = self._make_autopilots()
        setups = [VehicleSetup(ve.model, ve.start_ned_m, math.radians(ve.yaw_deg)) for ve in scenario.vehicles]
        self.sim = Simulation(setups, self.autopilots, sim_cfg.physics_dt_us, sim_cfg.physics_steps_per_tick,
                              scenario.sensors, sim_cfg.seed, scenario.payload, scenario.arm, scenario.disturbances,
                              scenario.aerial_arms, scenario.wind, scenario.faults)
        mocap_seed = np.random.SeedSequence([sim_cfg.seed, 0x6D6F636170])  # "mocap": apart from the vehicles'
        self.mocap = Mocap(scenario.mocap, np.random.default_rng(mocap_seed)) if scenario.mocap.enabled else None
        self._body_ids: list[int] = []  # the vehicles' mocap bodies, for these system ids (`_tracked_bodies`)
        self._bodies: tuple[BodyId, ...] = ()
        m = scenario.mocap
        self._mocap_frames = MocapFrameWriter(covariance(m.position_noise_m ** 2, m.attitude_noise_rad ** 2))
        self.mocap_link: UdpLink | None = None
        self.payload_telemetry: PayloadTelemetry | None = None
        self.arm_telemetry = (ArmTelemetry(self.sim, scenario.arm_telemetry_rate_hz) if scenario.arm else
                              CableArmTelemetry(self.sim.world, scenario.arms_telemetry_rate_hz) if scenario.aerial_arms
                              else None)
        self.homes = [
            Home(*scenario.home.to_global(ve.start_ned_m[0], ve.start_ned_m[1]), scenario.home.alt_amsl_m)
            for ve in scenario.vehicles
        ]
        # epoll itself (Linux), not through `selectors`: ~1 us less a poll, and the lockstep wait polls
        # for each answer
        self._epoll = select.epoll()
        self._link_of_fd: dict[int, tuple] = {}
        self.endpoints: list[VehicleEndpoint] = []
        self._truth_file = self._arms_file = None
        try:
            if self.mocap is not None:
                self.mocap_link = UdpLink((net.bind_host, scenario.mocap.bind_port), (net.remote_host, scenario.mocap.remote_port))
            if scenario.payload is not None:
                link = UdpLink((net.bind_host, net.gcs_bind_base + len(scenario.vehicles)), (net.remote_host, net.gcs_remote_port))
                self.payload_telemetry = PayloadTelemetry(self.sim, scenario.payload_system, link, scenario.home,
                                                          scenario.cable_sensor, scenario.load_cell, sim_cfg.seed)
            self._open_vehicle_links()
            self._impair_links()
            self._sign_links()
        except OSError:
            self.close()
            raise
        if truth_log is not None:
            self._truth_file = open(truth_log, "w", newline="")
            self._truth = csv.writer(self._truth_file)
            self._truth.writerow(TRUTH_LOG_FIELDS)
            self._truth_period_us = int(round(1e6 / truth_log_rate_hz))
            if scenario.aerial_arms is not None:
                self._arms_file = open(arms_truth_log(truth_log), "w", newline="")
                self._arms_truth = csv.writer(self._arms_file)
                self._arms_truth.writerow(arms_truth_fields(scenario.aerial_arms.arm.n_joints))

    def _make_autopilots(self) -> list:
        """This project's autopilot for every vehicle, its parameters from the scenario."""
        scenario, sim_cfg = self.scenario, self.scenario.sim
        autopilots = []
        bank = CascadeBank(len(scenario.vehicles))  # every vehicle's control cascade, one compiled call
        for i, ve in enumerate(scenario.vehicles):
            params = Parameters(default_specs(ve.model, i + 1))
            for name, value in {**scenario.params, **ve.params}.items():
                params.set(name, value)  # validated when the scenario was loaded
            autopilots.append(Autopilot(params, 1.0 / sim_cfg.autopilot_rate_hz, sim_cfg.preflight_s,
                                        cascade=bank.row(i)))
        return autopilots

    def _open_vehicle_links(self) -> None:
        """Each vehicle's MAVLink endpoint: its onboard link (UDP or serial) and its GCS link."""
        scenario, net = self.scenario, self.scenario.network
        lockstep = scenario.pace.mode == "lockstep"
        for i, ap in enumerate(self.autopilots):
            if i < len(net.onboard_serial):  # a serial line instead of the onboard UDP port
                onboard = SerialLink(net.onboard_serial[i])
            else:
                onboard = UdpLink((net.bind_host, net.onboard_bind_base + i),
                                  (net.remote_host, net.onboard_remote_base + i))
            gcs = UdpLink((net.bind_host, net.gcs_bind_base + i), (net.remote_host, net.gcs_remote_port))
            frame = LocalFrame(scenario.home, tuple(self.sim.origins[i]), self.homes[i].alt_amsl_m)
            ep = VehicleEndpoint(i + 1, ap, onboard, gcs, frame, lambda i=i: self.snapshot(i), lockstep,
                                 gcs_phase_us=i * self.sim.tick_us)
            if scenario.arm is not None and scenario.arm.vehicle == i:
                ep.arm = (self.sim.manipulator.n_joints, self.sim.command_arm)
            if scenario.aerial_arms is not None:
                ep.arm_motors = (scenario.aerial_arms.arm.drive.torque_max_n_m,
                                 lambda tau, k=i: self.sim.world.command_torques(k, tau))
            self.endpoints.append(ep)
            for link in ep.links:
                self._epoll.register(link.transport.fileno(), select.EPOLLIN)
                self._link_of_fd[link.transport.fileno()] = (ep, link)

    def _impair_links(self) -> None:
        """[network.impairment]: each direction of each link given, its own seeded draws. The
        companion applies to_companion itself, as it receives."""
        settings = self.scenario.network.impairment
        seed = settings.seed if settings.seed is not None else self.scenario.sim.seed
        self.impairments: dict[str, Impairment] = {}

        def make(direction: str, k: int, vehicle: bool = True) -> Impairment | None:
            imp = seeded(getattr(settings, direction).model(k if vehicle else None), seed, direction, k)
            if imp is not None:
                self.impairments[f"{direction} {k}"] = imp
            return imp

        clock = lambda: self.sim.t_us  # noqa: E731
        for k, ep in enumerate(self.endpoints):
            ep.onboard.inbound = make("from_companion", k)
            gcs = ep.links[1]
            gcs.inbound = make("from_gcs", k)
            if (out := make("to_gcs", k)) is not None:
                gcs.transport.impair(out, clock)
        if self.payload_telemetry is not None and (out := make("to_gcs", len(self.endpoints), False)) is not None:
            self.payload_telemetry.link.impair(out, clock)
        if self.mocap_link is not None and (out := make("mocap", 0, False)) is not None:
            self.mocap_link.impair(out, clock)

    def _sign_links(self) -> None:
        """[security] signing_key_file: every vehicle boots with the key (PX4 with it on its SD
        card), and the mocap stream and the payload's telemetry are signed with it too."""
        if self.scenario.signing_key_file is None:
            return
        key = read_key_file(self.scenario.signing_key_file)
        for ep in self.endpoints:
            ep.set_signing(key)
        others = [self.mocap_link, self.payload_telemetry.link if self.payload_telemetry else None]
        for k, link in enumerate(others):
            if link is not None:
                link.signer = Signer(key, 2 + k, time.time)

    def impairment_counts(self) -> dict[str, dict[str, int]]:
        """What each impaired link did (the manifest's `impairment`)."""
        return {name: dict(imp.counts) for name, imp in self.impairments.items()}

    @property
    def t_us(self) -> int:
        return self.sim.t_us

    def snapshot(self, i: int) -> VehicleSnapshot:
        """Vehicle i as its telemetry reports it (the autopilot's estimate, local frame at its start point)."""
        model = self.scenario.vehicles[i].model
        return VehicleSnapshot(
            self.sim.t_us, self.sim.estimates[i], self.sim.imu_samples[i], self.autopilots[i],
            self.sim.batteries[i], model.battery_cells, model.battery_capacity_mah, self.homes[i],
            self.scenario.home, self.sim.origins[i], self.endpoints[i].link_errors(),
        )

    def poll(self, timeout_s: float) -> int:
        """Handle every datagram that arrives within timeout_s (0: only those waiting)."""
        handled = 0
        for fd, _ in self._epoll.poll(max(0.0, timeout_s)):
            ep, link = self._link_of_fd[fd]
            for data, addr, arrived_s in link.transport.receive():
                ep.handle(link, data, addr, self.sim.t_us, arrived_s)
                handled += 1
        return handled

    def release(self) -> None:
        """Act on what the impaired inbound links have delivered by now."""
        for ep in self.endpoints:
            ep.release(self.sim.t_us)

    def step(self) -> None:
        self.sim.sync_clocks()
        for ep in self.endpoints:
            for link in ep.links:
                link.transport.new_period()
        self.poll(0.0)
        self.release()
        self.sim.step_physics()
        t = self.sim.t_us
        if self.mocap is not None:
            bodies, truth = self._tracked_bodies() if self.mocap.capture_due(t) else ((), None)
            self._send_mocap(self.mocap.update(t, bodies, truth))
        self.sim.sample_sensors()
        if self.payload_telemetry is not None:
            self.payload_telemetry.send(t, self.endpoints)
        if self.arm_telemetry is not None:
            self.arm_telemetry.send(t, self.endpoints)
        for i in range(len(self.sim.vehicles)):  # each vehicle's sensors read just before its telemetry
            self.sim.read_sensors(i)
            self._send_vehicle_telemetry(i, t)
        for ep in self.endpoints:  # then the GCS links': a lockstep companion has its vehicles' by then
            ep.send_gcs_periodic(t)
        if self._truth_file is not None and t % self._truth_period_us == 0:
            self._log_truth(t)

    def _send_vehicle_telemetry(self, i: int, t_us: int) -> None:
        """Vehicle i's periodic telemetry on its onboard link, its sensors read for this period."""
        self.endpoints[i].send_periodic(t_us)

    def vehicle_sys_ids(self) -> list[int]:
        """Each vehicle's MAVLink system id (its mocap body's too)."""
        return [i + 1 for i in range(len(self.scenario.vehicles))]

    def _tracked_bodies(self) -> tuple[tuple[BodyId, ...], np.ndarray]:
        """The bodies the mocap sees now (not a vehicle whose mocap has dropped out: [[faults]]),
        each body's true position and attitude (`Mocap.update`'s truth)."""
        sim = self.sim
        ids = self.vehicle_sys_ids()
        if ids != self._body_ids:
            self._body_ids, self._bodies = ids, tuple(BodyId(i) for i in ids)
        seen = [i for i in range(len(sim.X)) if not sim.fault_active("mocap", i)] if sim.faults else None
        X = sim.X if seen is None else sim.X[seen]
        truth = np.concatenate((X[:, quad.POS], X[:, quad.QUAT]), axis=1)
        bodies = self._bodies if seen is None else tuple(self._bodies[i] for i in seen)
        if sim.payload is not None and not sim.fault_active("mocap", -1):
            payload = np.concatenate((sim.Xp[cables.PAYLOAD_POS], (1.0, 0.0, 0.0, 0.0)))
            return (*bodies, BodyId(self.scenario.payload_system)), np.vstack((truth, payload))
        return bodies, truth

    def _send_mocap(self, captures: list[MocapCapture]) -> None:
        """One ATT_POS_MOCAP per body and capture, from the body's system id and component (docs/mocap.md)."""
        for c in captures:
            for frame in self._mocap_frames.frames(c.capture_us, c.bodies, c.poses):
                self.mocap_link.queue(frame)
        self.mocap_link.flush()  # (with nothing queued: what an impaired link holds may be due)

    def _log_truth(self, t_us: int) -> None:
        """One row per vehicle (tension: the sum over its cables; the rotors' collective thrust
        and body torques; with an arm, the system's centre of gravity in the body frame, the
        external roll torque and the autopilot's CoG compensation before and after Q(s)) and one
        for the payload (tension: the ground's normal force on it)."""
        sim, t = self.sim, f"{t_us * 1e-6:.6f}"
        tension = [0.0] * len(sim.X)
        if sim.payload is not None:
            for k, cable in enumerate(sim.payload.cables):
                tension[cable.vehicle] += float(sim.tensions[k])
        ids = self.vehicle_sys_ids()
        for i, x in enumerate(sim.X.tolist()):
            wrench = quad.rotor_wrench(sim.X[i, quad.ROTORS], sim.P[i])
            arm = [""] * 8
            if sim.arm is not None and sim.arm.vehicle == i:
                R = quad.rotation_matrix(sim.X[i, quad.QUAT])
                r_G = R.T @ (sim.manipulator.centre_of_mass_ned(sim.arm_q) - sim.X[i, quad.POS])
                comp = self.autopilots[i].compensation_nm
                arm = [*(repr(float(c)) for c in (*r_G, sim.Tau_ext[i, 0], *comp))]
            self._truth.writerow([t, ids[i], *(repr(v) for v in x[0:10]), repr(tension[i]),
                                  *(repr(float(v)) for v in wrench), *arm])
        if sim.payload is not None:
            self._truth.writerow([t, self.scenario.payload_system, *(repr(v) for v in sim.Xp.tolist()),
                                  "1.0", "0.0", "0.0", "0.0", repr(float(sim.tensions[-1])), *[""] * 12])
        if self._arms_file is not None:
            world = sim.world
            rod = world.rod_pose()
            rod_xyz = rod[0].tolist() if rod is not None else [math.nan] * 3
            for k in range(world.n):
                j = world.joints(k)
                values = (*j.q_rad, *j.theta_rad, *world.motor_torque[k], *world.pad_contact_force_n(k),
                          *world.tool_ned(k), *rod_xyz)
                self._arms_truth.writerow([t, ids[k], *(repr(float(v)) for v in values)])

    def beacon(self, gcs: bool) -> None:
        """Repeat the current stamped telemetry without advancing time (lockstep, waiting to be
        joined); gcs: the GCS links' HEARTBEAT too."""
        for ep in self.endpoints:
            ep.send_beacon(gcs)

    def close(self) -> None:
        self._epoll.close()
        for ep in self.endpoints:
            for link in ep.links:
                link.transport.close()
        self.endpoints = []
        if self.mocap_link is not None:
            self.mocap_link.close()
            self.mocap_link = None
        if self.payload_telemetry is not None:
            self.payload_telemetry.link.close()
            self.payload_telemetry = None
        if self._truth_file is not None:
            self._truth_file.close()
            self._truth_file = None
        if self._arms_file is not None:
            self._arms_file.close()
            self._arms_file = None

