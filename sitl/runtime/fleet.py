"""The physics process's runtime: simulation + one MAVLink endpoint per vehicle + sockets.

`Fleet.step()` is one control period:

1. give the autopilots the current time and handle every datagram waiting,
2. run the autopilots and the physics (`Simulation.step`),
3. send what is due, stamped with the new simulated time.

Pacing (wall clock, lockstep) is in `sitl.runtime.pacing`; this module only
offers `poll(timeout)` to wait for traffic.
"""

from __future__ import annotations

import math
import selectors

from sitl import environment
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.params import Parameters, default_specs
from sitl.mavlink.endpoint import VehicleEndpoint
from sitl.mavlink.link import UdpLink
from sitl.mavlink.snapshot import Home, VehicleSnapshot
from sitl.rotation import q_rotate_inv, q_to_euler
from sitl.runtime.simulation import Simulation, VehicleSetup
from sitl.scenario import Scenario, check_ports


class Fleet:
    def __init__(self, scenario: Scenario):
        check_ports(scenario)
        self.scenario = scenario
        sim_cfg, net = scenario.sim, scenario.network
        dt_s = 1.0 / sim_cfg.autopilot_rate_hz
        self.autopilots: list[Autopilot] = []
        setups = []
        for i, ve in enumerate(scenario.vehicles):
            params = Parameters(default_specs(ve.model, i + 1))
            for name, value in {**scenario.params, **ve.params}.items():
                params.set(name, value)  # validated when the scenario was loaded
            self.autopilots.append(Autopilot(params, dt_s, sim_cfg.preflight_s))
            setups.append(VehicleSetup(ve.model, ve.start_ned_m, math.radians(ve.yaw_deg)))
        self.sim = Simulation(setups, self.autopilots, sim_cfg.physics_dt_us, sim_cfg.physics_steps_per_tick)
        self.homes = [
            Home(*scenario.home.to_global(ve.start_ned_m[0], ve.start_ned_m[1]), scenario.home.alt_amsl_m)
            for ve in scenario.vehicles
        ]
        self.selector = selectors.DefaultSelector()
        self.endpoints: list[VehicleEndpoint] = []
        lockstep = scenario.pace.mode == "lockstep"
        try:
            for i, ap in enumerate(self.autopilots):
                onboard = UdpLink((net.bind_host, net.onboard_bind_base + i), (net.remote_host, net.onboard_remote_base + i))
                gcs = UdpLink((net.bind_host, net.gcs_bind_base + i), (net.remote_host, net.gcs_remote_port))
                ep = VehicleEndpoint(
                    i + 1, ap, onboard, gcs, scenario.home.alt_amsl_m, lambda i=i: self.snapshot(i), lockstep
                )
                self.endpoints.append(ep)
                for link in ep.links:
                    self.selector.register(link.udp.sock, selectors.EVENT_READ, (ep, link))
        except OSError:
            self.close()
            raise

    @property
    def t_us(self) -> int:
        return self.sim.t_us

    def snapshot(self, i: int) -> VehicleSnapshot:
        """Vehicle i as its telemetry reports it (local frame at its start point)."""
        est = self.sim.estimate(i)
        ap = self.autopilots[i]
        x = self.sim.X[i]
        north, east, down = float(x[0]), float(x[1]), float(x[2])
        lat, lon = self.scenario.home.to_global(north, east)
        alt = self.scenario.home.alt_amsl_m - down
        ve = self.scenario.vehicles[i]
        return VehicleSnapshot(
            t_us=self.sim.t_us,
            est=est,
            euler_rad=q_to_euler(est.q),
            lat_deg=lat,
            lon_deg=lon,
            alt_amsl_m=alt,
            home=self.homes[i],
            specific_force_frd_m_s2=self.sim.specific_force_frd[i],
            mag_frd_gauss=q_rotate_inv(est.q, environment.MAG_FIELD_NED_GAUSS),
            pressure_hpa=environment.pressure_pa(alt) / 100.0,
            temperature_c=environment.temperature_c(alt),
            armed=ap.armed,
            ready=ap.ready,
            mode=ap.mode,
            system_status=ap.system_status,
            landed_state=ap.landed_state,
            attitude_target=ap.attitude_target,
            position_target=ap.position_target,
            battery=self.sim.batteries[i],
            battery_cells=ve.model.battery_cells,
            battery_capacity_mah=ve.model.battery_capacity_mah,
            errors=self.endpoints[i].link_errors(),
        )

    def poll(self, timeout_s: float) -> int:
        """Handle every datagram that arrives within timeout_s (0: only those waiting)."""
        handled = 0
        for key, _ in self.selector.select(max(0.0, timeout_s)):
            ep, link = key.data
            for data, addr in link.udp.receive():
                ep.handle(link, data, addr, self.sim.t_us)
                handled += 1
        return handled

    def step(self) -> None:
        self.sim.sync_clocks()
        self.poll(0.0)
        self.sim.step()
        t = self.sim.t_us
        for ep in self.endpoints:
            ep.send_periodic(t)

    def beacon(self) -> None:
        """Repeat the current stamped telemetry without advancing time (lockstep, waiting to be joined)."""
        for ep in self.endpoints:
            ep.send_beacon()

    def close(self) -> None:
        self.selector.close()
        for ep in self.endpoints:
            for link in ep.links:
                link.udp.close()
        self.endpoints = []

