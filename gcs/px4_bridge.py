"""Real PX4 SIH instances seen as the project's SITL shows its vehicles: motion capture and truth.

PX4 SIH streams its true state on its display link (`px4-rc.mavlink`: UDP 19450+i -> 19410+i,
HIL_STATE_QUATERNION and HIL_ACTUATOR_CONTROLS). The bridge binds 19410+i for each instance,
asks HIL_STATE_QUATERNION at the motion-capture rate, and for every state
- sends ATT_POS_MOCAP from the vehicle's system id, component 25 (docs/mocap.md), world NED
  (its latitude/longitude about the world's reference, altitude above it), with the
  scenario's mocap noise as covariance, to the companion's mocap port;
- keeps a truth row (t_s, sysid, world NED position and velocity, attitude) for truth.csv.
Both are stamped with that vehicle's own clock: PX4 v1.16 sends HIL_STATE_QUATERNION with
time_usec 0, so the stamp is the newest HIL_ACTUATOR_CONTROLS time (its boot time, the clock
of its IMU; 200 Hz, so up to 5 ms off). Latitude/longitude come in 1e-7 degrees (1.1 cm
north, 0.75 cm east): the stream is quantised to that. So the covariance it sends says at
least POSITION_SIGMA_M, whatever the scenario's mocap noise.

The same link sets and reads parameters (`set_param`, `read_param`) before a flight. Sockets
and threads only: no flight logic here.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

EARTH_RADIUS_M = 6371000.0  # PX4's
DISPLAY_LOCAL_BASE = 19450
DISPLAY_REMOTE_BASE = 19410
MOCAP_COMPONENT = 25  # MAV_COMP_ID_USER1: part 0 of a body
#: 1e-7 degree steps (sigma 3.2 mm north) and a stamp up to 5 ms off (up to 7 mm at 1.5 m/s)
POSITION_SIGMA_M = 0.005
TRUTH_FIELDS = ("t_s", "sysid", "x_ned_m", "y_ned_m", "z_ned_m", "vx_ned_m_s", "vy_ned_m_s", "vz_ned_m_s",
                "qw", "qx", "qy", "qz")


@dataclass(frozen=True)
class WorldReference:
    """The world's origin (PX4 SIH's home without PX4_HOME_*: SIH_LOC_LAT0/LON0/H0)."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 489.4

    def to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """Latitude, longitude [deg] of a point of the world (small offsets: equirectangular)."""
        return (self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M),
                self.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg)))))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        return (math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M,
                math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg)),
                self.alt_m - alt_m)


class Px4Bridge:
    """One display link per PX4 instance; `start()` runs the bridge in a thread until `stop()`."""

    def __init__(self, instances: list[int], world: WorldReference, mocap_to: tuple[str, int] | None,
                 rate_hz: float, position_noise_m: float, attitude_noise_rad: float):
        self.world = world
        self.sys_ids = [i + 1 for i in instances]
        self.socks = []
        for i in instances:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
            s.bind(("127.0.0.1", DISPLAY_REMOTE_BASE + i))
            s.connect(("127.0.0.1", DISPLAY_LOCAL_BASE + i))
            self.socks.append(s)
        self.mocap_to = mocap_to
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rate_hz = rate_hz
        self._cov = [0.0] * 21
        position_var = max(position_noise_m, POSITION_SIGMA_M) ** 2
        for k, var in zip((0, 6, 11, 15, 18, 20), (position_var,) * 3 + (attitude_noise_rad**2,) * 3):
            self._cov[k] = var
        self._parsers = [mavlink.MAVLink(None) for _ in instances]
        self._senders = [mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)
                         for _ in instances]
        self._mocap_mav = [mavlink.MAVLink(None, srcSystem=sid, srcComponent=MOCAP_COMPONENT) for sid in self.sys_ids]
        self._clock_us = [0] * len(instances)
        self.truth: list[tuple] = []
        self.params: list[dict[str, float]] = [{} for _ in instances]
        self.param_types: list[dict[str, int]] = [{} for _ in instances]  # MAV_PARAM_TYPE by name
        self._streaming = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="px4-bridge", daemon=True)

    # ------------------------------------------------------------ set-up, before the flight
    def _send(self, k: int, msg) -> None:
        self.socks[k].send(msg.pack(self._senders[k]))

    def _pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self._read(min(left, 0.05))

    def read_param(self, k: int, name: str, tries: int = 10) -> float:
        for _ in range(tries):
            self._send(k, mavlink.MAVLink_param_request_read_message(self.sys_ids[k], 1, name.encode(), -1))
            self._pump(0.3)
            if name in self.params[k]:
                return self.params[k][name]
        raise RuntimeError(f"PX4 instance {self.sys_ids[k] - 1}: parameter {name}: no answer")

    def set_param(self, k: int, name: str, value: float, integer: bool, tries: int = 10) -> None:
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if integer else float(value)
        kind = mavlink.MAV_PARAM_TYPE_INT32 if integer else mavlink.MAV_PARAM_TYPE_REAL32
        for _ in range(tries):
            self.params[k].pop(name, None)
            self._send(k, mavlink.MAVLink_param_set_message(self.sys_ids[k], 1, name.encode(), wire, kind))
            self._pump(0.3)
            if name in self.params[k]:
                if not math.isclose(self.params[k][name], value, rel_tol=1e-6, abs_tol=1e-9):
                    raise RuntimeError(f"PX4 instance {self.sys_ids[k] - 1}: {name} = {value:g} refused "
                                       f"(it is {self.params[k][name]:g})")
                return
        raise RuntimeError(f"PX4 instance {self.sys_ids[k] - 1}: parameter {name}: no answer")

    def start(self) -> "Px4Bridge":
        for k, sid in enumerate(self.sys_ids):
            self._send(k, mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                           0, 0, 0, mavlink.MAV_STATE_ACTIVE))
            self._send(k, mavlink.MAVLink_command_long_message(
                sid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                1e6 / self.rate_hz, 0, 0, 0, 0, 0))
        self._streaming = True
        self._thread.start()
        return self

    def stop(self) -> list[tuple]:
        """Stop; the truth rows (TRUTH_FIELDS) in arrival order."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        for s in (*self.socks, self._out):
            s.close()
        with self._lock:
            return list(self.truth)

    # ------------------------------------------------------------------ the stream
    def _run(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            if time.monotonic() - last_beat > 1.0:  # so that PX4 keeps this link's client
                for k in range(len(self.socks)):
                    self._send(k, mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                                   0, 0, 0, mavlink.MAV_STATE_ACTIVE))
                last_beat = time.monotonic()
            self._read(0.1)

    def _read(self, timeout_s: float) -> None:
        ready, _, _ = select.select(self.socks, [], [], timeout_s)
        for s in ready:
            k = self.socks.index(s)
            try:
                data = s.recv(65535)
            except OSError:  # PX4 not up yet (ICMP port unreachable)
                continue
            for m in self._parsers[k].parse_buffer(data) or []:
                self._on_message(k, m)

    def _on_message(self, k: int, m) -> None:
        kind = m.get_type()
        if kind == "HIL_ACTUATOR_CONTROLS":
            self._clock_us[k] = max(self._clock_us[k], m.time_usec)
        elif kind == "PARAM_VALUE":
            value = m.param_value
            if m.param_type == mavlink.MAV_PARAM_TYPE_INT32:
                value = struct.unpack("<i", struct.pack("<f", value))[0]
            self.params[k][m.param_id] = float(value)
            self.param_types[k][m.param_id] = m.param_type
        elif kind == "HIL_STATE_QUATERNION" and self._streaming and self._clock_us[k] > 0:
            self._on_state(k, m)

    def _on_state(self, k: int, m) -> None:
        x, y, z = self.world.to_ned(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
        q = [float(c) for c in m.attitude_quaternion]
        if q[0] < 0.0:
            q = [-c for c in q]
        t_us = self._clock_us[k]
        with self._lock:
            self.truth.append((t_us * 1e-6, self.sys_ids[k], x, y, z, m.vx * 0.01, m.vy * 0.01, m.vz * 0.01, *q))
        if self.mocap_to is not None:
            msg = mavlink.MAVLink_att_pos_mocap_message(t_us, q, x, y, z, self._cov)
            self._out.sendto(msg.pack(self._mocap_mav[k]), self.mocap_to)
