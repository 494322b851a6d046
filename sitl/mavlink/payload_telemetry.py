"""What the payload and its cables put on the wire (docs/payload.md).

- The payload as its own MAVLink system (like ArduPilot's slung-payload SITL), so that
  ground tools see it: HEARTBEAT (MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID) at 1 Hz and
  GLOBAL_POSITION_INT at 5 Hz, on a link of its own bound to gcs_bind_base + N and
  sending to the GCS port.
- Per cable, its direction sensor: DEBUG_VECT named "CABLE<k>" (k the cable's index),
  time_usec the sample time, (x, y, z) the unit vector from the attach point towards the
  payload in the vehicle's body frame FRD; sent by that vehicle on its onboard link.
- Per cable, if enabled, a load cell: NAMED_VALUE_FLOAT named "TENSION<k>", the tension [N].
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sitl.dynamics import cables
from sitl.dynamics import quadrotor as quad
from sitl.geo import GeoReference
from sitl.mavlink.link import UdpLink
from sitl.mavlink.rates import Every
from sitl.sensors.cable_sensors import CableSensorSettings, LoadCellSettings, cable_direction_frd, load_cell_n

HEARTBEAT_PERIOD_US = 1_000_000
POSITION_PERIOD_US = 200_000


class PayloadTelemetry:
    def __init__(self, sim, sys_id: int, link: UdpLink, geo: GeoReference, cable_sensor: CableSensorSettings,
                 load_cell: LoadCellSettings, seed: int):
        self.sim = sim
        self.link = link
        self.geo = geo
        self.cable_sensor = cable_sensor
        self.load_cell = load_cell
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        n_cables = len(sim.payload.cables)
        streams = np.random.SeedSequence([seed, 0x636162]).spawn(2 * n_cables)  # "cab": apart from the rest
        self._dir_rng = [np.random.default_rng(s) for s in streams[:n_cables]]
        self._cell_rng = [np.random.default_rng(s) for s in streams[n_cables:]]
        self._heartbeat = Every(HEARTBEAT_PERIOD_US)
        self._position = Every(POSITION_PERIOD_US)
        self._direction = Every(int(round(1e6 / cable_sensor.rate_hz)))
        self._cell = Every(int(round(1e6 / load_cell.rate_hz)))

    def _send(self, msg) -> None:
        self.link.queue(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def send(self, t_us: int, endpoints) -> None:
        """Queue what is due: the payload system's messages (flushed here) and the cable
        sensors' on their vehicles' onboard links (flushed with the vehicles' telemetry; none when
        the vehicles' links are a real autopilot's, `endpoints` empty)."""
        sim = self.sim
        if self._heartbeat.due(t_us):
            self._send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3))
        if self._position.due(t_us):
            n, e, d, vn, ve, vd = sim.Xp.tolist()
            lat, lon = self.geo.to_global(n, e)
            self._send(mavlink.MAVLink_global_position_int_message(
                t_us // 1000, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self.geo.alt_amsl_m - d) * 1000)),
                int(round(-d * 1000)), int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)), 65535))
        self.link.flush()
        if not endpoints:
            return
        if self._direction.due(t_us):
            p = tuple(sim.Xp[cables.PAYLOAD_POS].tolist())
            for k, cable in enumerate(sim.payload.cables):
                x = sim.X[cable.vehicle]
                attach = x[quad.POS] + quad.rotation_matrix(x[quad.QUAT]) @ np.asarray(cable.attach_offset_frd_m)
                u = cable_direction_frd(tuple(x[quad.QUAT].tolist()), tuple(attach.tolist()), p,
                                        self.cable_sensor.noise_rad, self._dir_rng[k])
                endpoints[cable.vehicle].onboard.send(mavlink.MAVLink_debug_vect_message(f"CABLE{k}".encode(), t_us, *u))
        if self.load_cell.enabled and self._cell.due(t_us):
            for k, cable in enumerate(sim.payload.cables):
                value = load_cell_n(float(sim.tensions[k]), self.load_cell.noise_n, self._cell_rng[k])
                endpoints[cable.vehicle].onboard.send(
                    mavlink.MAVLink_named_value_float_message(t_us // 1000, f"TENSION{k}".encode(), value))
