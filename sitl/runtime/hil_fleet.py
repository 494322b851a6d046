"""The physics process with real PX4 autopilots in the loop (`sitl run --autopilot px4-hil`).

Each vehicle's autopilot seat is held by a PX4 process (SITL with PX4_SIM_MODEL=none_iris, or a
flight controller in HIL mode) on PX4's simulator interface (`sitl.mavlink.px4_simulator`, TCP
`px4_sim_port_base` + i). The physics, payload, cables, mocap and the sensors' noise models are
this project's; PX4 flies the vehicle from the sensors it is sent, and talks to the companion
and ground stations on its own MAVLink links (this process serves none: PX4 does).

`step()` is one control period, in lockstep with every PX4 that runs:

1. wait until each PX4 in lockstep has answered the HIL_SENSOR of the current time
   (`answer_timeout_s` of wall time at most: then it steps on and counts a timeout);
2. run the physics with PX4's newest outputs (`Px4HilAutopilot`);
3. send mocap and payload telemetry as `Fleet` does, then each PX4 its sensors stamped with
   the new time: HIL_SENSOR every period (IMU; magnetometer and barometer at their rates),
   HIL_GPS at the receiver's rate, HIL_STATE_QUATERNION at the rate PX4 asked for;
4. the truth log.

Until every PX4 has connected, time does not advance (PX4's clock starts with the first
HIL_SENSOR). A PX4 that disconnects leaves its vehicle with its motors stopped, as a flight
controller that died; the run goes on and says so.
"""

from __future__ import annotations

import math
import selectors
import time
from typing import Callable

import numpy as np

from sitl.autopilot.px4_hil import Px4HilAutopilot, Px4Outputs, px4_sys_ids
from sitl.dynamics import quadrotor as quad
from sitl.mavlink import hil_messages as hil
from sitl.mavlink.rates import Every
from sitl.mavlink.px4_simulator import Px4SimulatorLink
from sitl.runtime.fleet import Fleet
from sitl.sensors.barometer import barometer_pa, pressure_altitude_m, temperature_c
from sitl.sensors.gnss import Gnss
from sitl.sensors.magnetometer import magnetometer_frd_gauss
from sitl.vehicle_model import GRAVITY_M_S2

ANSWER_TIMEOUT_S = 2.0
WAIT_POLL_S = 0.05  # the longest wait before the stop flag is looked at again


class Px4HilFleet(Fleet):
    def __init__(self, scenario, truth_log=None, truth_log_rate_hz: float = 50.0, say=print,
                 answer_timeout_s: float = ANSWER_TIMEOUT_S, should_stop: Callable[[], bool] = lambda: False):
        self.say = say  # what happens to the PX4 links, as it happens
        self.answer_timeout_s = answer_timeout_s
        self.should_stop = should_stop  # looked at while it waits for PX4's answers (a signal's flag)
        super().__init__(scenario, truth_log, truth_log_rate_hz)

    def _make_autopilots(self) -> list:
        return [Px4HilAutopilot(ve.model) for ve in self.scenario.vehicles]

    def _open_vehicle_links(self) -> None:
        s = self.scenario
        net, sensors, tick_us = s.network, s.sensors, self.sim.tick_us
        self.px4_links: list[Px4SimulatorLink] = []  # kept as they open, so that close() closes each
        self.selector = selectors.DefaultSelector()  # PX4's TCP links: a server, then its connection
        for i in range(len(s.vehicles)):
            self.px4_links.append(Px4SimulatorLink((net.bind_host, net.px4_sim_port_base + i)))
            self.selector.register(self.px4_links[i].server, selectors.EVENT_READ, i)
        streams = [q.spawn(3) for q in np.random.SeedSequence([s.sim.seed, 0x68696C]).spawn(len(s.vehicles))]  # "hil"
        self._mag_rng = [np.random.default_rng(q[0]) for q in streams]
        self._baro_rng = [np.random.default_rng(q[1]) for q in streams]
        self.gnss = [Gnss(sensors.gnss, np.random.default_rng(q[2])) for q in streams]
        n = len(s.vehicles)
        self._mag_due = [Every(_period_us(sensors.mag.rate_hz, tick_us)) for _ in range(n)]
        self._baro_due = [Every(_period_us(sensors.baro.rate_hz, tick_us)) for _ in range(n)]
        self._gnss_due = [Every(_period_us(sensors.gnss.rate_hz, tick_us)) for _ in range(n)]
        self._accel_lp = np.tile((0.0, 0.0, -GRAVITY_M_S2), (n, 1))
        self._accel_alpha = 1.0 - math.exp(-2.0 * math.pi * sensors.hil.accel_lowpass_hz * tick_us * 1e-6)

    @property
    def all_connected(self) -> bool:
        return all(link.connected or link.closed_at_us is not None for link in self.px4_links)

    def poll(self, timeout_s: float) -> int:
        handled = 0
        for key, _ in self.selector.select(max(0.0, timeout_s)):
            i = key.data
            link = self.px4_links[i]
            was_connected = link.connected
            link.receive(self.sim.t_us)
            if link.connected and not was_connected:
                self.selector.unregister(link.server)
                self.selector.register(link.conn, selectors.EVENT_READ, i)
                self.say(f"vehicle {i}: PX4 connected from {link.peer[0]}:{link.peer[1]} "
                         f"(TCP {link.bind_address[1]})")
            elif was_connected and not link.connected:
                self.selector.unregister(key.fileobj)
                self.say(f"vehicle {i}: PX4 disconnected at t = {self.sim.t_us * 1e-6:.3f} s: its motors stop")
            if not link.connected:  # a flight controller that died: its motors stop
                self.autopilots[i].outputs = Px4Outputs(self.sim.t_us, False, (0.0,) * 4)
            elif link.outputs is not None:
                self.autopilots[i].outputs = link.outputs
            handled += 1
        return handled

    def step(self) -> None:
        if not self.all_connected:  # PX4's clock starts with the first HIL_SENSOR: wait for all
            self.poll(WAIT_POLL_S)
            return
        self._await_answers()
        super().step()

    def _await_answers(self) -> None:
        t = self.sim.t_us
        deadline = time.monotonic() + self.answer_timeout_s
        while not self.should_stop():
            self.poll(0.0)
            waiting = [link for link in self.px4_links if not link.answered(t)]
            if not waiting:
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                for link in waiting:
                    link.counts.timeouts += 1
                return
            self.poll(min(remaining, WAIT_POLL_S))

    def _send_vehicle_telemetry(self, i: int, t_us: int) -> None:
        sim, s, link = self.sim, self.scenario, self.px4_links[i]
        if not link.connected:
            return
        x = sim.X[i]
        q = tuple(x[quad.QUAT].tolist())
        imu = sim.imu_samples[i]
        alt = s.home.alt_amsl_m - float(x[2])
        mag = magnetometer_frd_gauss(q, s.sensors.mag, self._mag_rng[i]) if self._mag_due[i].due(t_us) else None
        baro = None
        if self._baro_due[i].due(t_us):
            p = barometer_pa(alt, s.sensors.baro, self._baro_rng[i])
            baro = (p, pressure_altitude_m(p), temperature_c(alt))
        messages = [hil.hil_sensor(t_us, self._accelerometer(i, imu.accel_frd_m_s2), imu.gyro_frd_rad_s, mag, baro)]
        if self._gnss_due[i].due(t_us):
            g = s.sensors.gnss
            fix = self.gnss[i].fix(tuple(x[0:3].tolist()), tuple(x[3:6].tolist()), 1.0 / g.rate_hz)
            lat, lon = s.home.to_global(fix.position_ned_m[0], fix.position_ned_m[1])
            messages.append(hil.hil_gps(t_us, lat, lon, s.home.alt_amsl_m - fix.position_ned_m[2],
                                        fix.velocity_ned_m_s, g.eph_m, g.epv_m, g.satellites))
        if link.truth_interval_us and t_us % _period_us(1e6 / link.truth_interval_us, sim.tick_us) == 0:
            lat, lon = s.home.to_global(float(x[0]), float(x[1]))
            messages.append(hil.hil_state_quaternion(t_us, q, tuple(x[quad.RATES].tolist()), lat, lon, alt,
                                                     tuple(x[3:6].tolist()), sim.specific_force_frd[i]))
        link.send(t_us, messages)

    def vehicle_sys_ids(self) -> list[int]:
        """PX4's own (MAV_SYS_ID, from its HEARTBEAT on the simulator link; until heard, what PX4
        SITL gives the instance on that port)."""
        expected = px4_sys_ids(self.scenario.network.px4_sim_port_base, len(self.px4_links))
        return [link.sys_id or expected[i] for i, link in enumerate(self.px4_links)]

    def _accelerometer(self, i: int, accel_frd):
        """The IMU's specific force through the accelerometer's low-pass and within its range
        ([sensors.hil]): this physics' ground contact is inelastic, so a touchdown at PX4's
        landing speed (0.7 m/s) is one 4 ms period of 19 g, beyond PX4's 16 g range; measured,
        PX4's estimator then drifts 2.7 m below the ground and never detects the landing. A real
        vehicle's landing gear spreads that shock over tens of milliseconds."""
        h = self.scenario.sensors.hil
        a = self._accel_alpha * np.asarray(accel_frd) + (1.0 - self._accel_alpha) * self._accel_lp[i]
        self._accel_lp[i] = a
        return tuple(np.clip(a, -h.accel_range_m_s2, h.accel_range_m_s2).tolist())

    def close(self) -> None:
        for link in getattr(self, "px4_links", ()):
            link.close()
        if hasattr(self, "selector"):
            self.selector.close()
        super().close()


def _period_us(rate_hz: float, tick_us: int) -> int:
    """A sensor's period in whole control periods (it is sampled with the physics)."""
    return max(1, int(round(1e6 / rate_hz / tick_us))) * tick_us
