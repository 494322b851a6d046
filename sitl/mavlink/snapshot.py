"""What one vehicle looks like at one instant: the input of every telemetry encoder.

Built once per control period per vehicle when some stream is due; encoders
read it and never touch the simulation. Derived values (Euler angles,
latitude/longitude, magnetometer, pressure, ...) are computed on first use, so
a period that only sends HIGHRES_IMU pays for nothing else. Frames: local NED
(origin at the vehicle's start point, like PX4's EKF origin), body FRD.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl import environment
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.inputs import Estimate
from sitl.dynamics.battery import BatteryState
from sitl.geo import GeoReference
from sitl.rotation import Vec3, q_rotate_inv, q_to_euler
from sitl.sensors.imu import ImuSample


class lazy:  # noqa: N801 - a decorator, named like functools.cached_property
    """`functools.cached_property` without the lock Python 3.11's takes at every first access (a
    snapshot lives in one thread, a period): computed on first use, then an instance attribute."""

    def __init__(self, fn):
        self.fn, self.name = fn, fn.__name__

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


@dataclass(frozen=True)
class LinkErrors:
    """Rejected inbound messages, by reason (reported in SYS_STATUS)."""

    malformed: int = 0
    wrong_target: int = 0
    invalid_value: int = 0
    unsupported: int = 0

    @property
    def total(self) -> int:
        return self.malformed + self.wrong_target + self.invalid_value + self.unsupported


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    local_ned_m: Vec3 = (0.0, 0.0, 0.0)


class VehicleSnapshot:
    def __init__(
        self,
        t_us: int,
        est: Estimate,
        imu: ImuSample,
        autopilot: Autopilot,
        battery: BatteryState,
        battery_cells: int,
        battery_capacity_mah: float,
        home: Home,
        geo: GeoReference,
        origin_ned_m: Vec3,
        errors: LinkErrors,
    ):
        self.t_us = t_us
        self.est = est
        self.imu = imu  # the latest sample, noisy (HIGHRES_IMU)
        self.battery = battery
        self.battery_cells = battery_cells
        self.battery_capacity_mah = battery_capacity_mah
        self.home = home
        self.errors = errors
        self.geo = geo
        self.origin_ned_m = origin_ned_m  # the vehicle's start point from the geo reference
        self.armed = autopilot.armed
        self.ready = autopilot.ready
        self.mode = autopilot.mode
        self.attitude_target = autopilot.attitude_target
        self.position_target = autopilot.position_target
        self.offboard_attitude = autopilot.offboard_attitude
        self.motor_outputs = autopilot.motor_outputs
        self.mission_seq = autopilot.mission_seq
        self.motor_failed = autopilot.motor_failed
        self.battery_level = autopilot.battery_level
        self.gnss_fix = autopilot.gnss_fix
        self.position_valid = autopilot.position_valid
        self.mission_total = len(autopilot.mission)
        self._ap = autopilot

    @property
    def time_boot_ms(self) -> int:
        return self.t_us // 1000

    @lazy
    def system_status(self) -> int:
        return self._ap.system_status

    @lazy
    def landed_state(self) -> int:
        return self._ap.landed_state

    @lazy
    def euler_rad(self) -> Vec3:
        return q_to_euler(self.est.q)  # roll, pitch, yaw

    @lazy
    def _lat_lon(self) -> tuple[float, float]:
        n, e, _ = self.est.position_ned_m
        return self.geo.to_global(n + self.origin_ned_m[0], e + self.origin_ned_m[1])

    @property
    def lat_deg(self) -> float:
        return self._lat_lon[0]

    @property
    def lon_deg(self) -> float:
        return self._lat_lon[1]

    @lazy
    def alt_amsl_m(self) -> float:
        return self.geo.alt_amsl_m - self.est.position_ned_m[2]

    @property
    def relative_alt_m(self) -> float:
        return self.alt_amsl_m - self.home.alt_amsl_m

    @lazy
    def mag_frd_gauss(self) -> Vec3:
        return q_rotate_inv(self.est.q, environment.MAG_FIELD_NED_GAUSS)

    @lazy
    def pressure_hpa(self) -> float:
        return environment.pressure_pa(self.alt_amsl_m) / 100.0

    @lazy
    def temperature_c(self) -> float:
        return environment.temperature_c(self.alt_amsl_m)
