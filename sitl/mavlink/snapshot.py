"""What one vehicle looks like at one instant: the input of every telemetry encoder.

Built once per control period per vehicle when some stream is due; encoders
read it and never touch the simulation. Frames: local NED (origin at the
vehicle's start point, like PX4's EKF origin), body FRD.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.autopilot.autopilot import AttitudeTarget
from sitl.autopilot.inputs import Estimate
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.position_control import PositionSetpoint
from sitl.dynamics.battery import BatteryState
from sitl.rotation import Vec3
from sitl.sensors.imu import ImuSample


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


@dataclass(frozen=True)
class VehicleSnapshot:
    t_us: int
    est: Estimate
    euler_rad: Vec3  # roll, pitch, yaw
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    home: Home
    imu: ImuSample  # the latest sample, noisy (HIGHRES_IMU)
    mag_frd_gauss: Vec3
    pressure_hpa: float
    temperature_c: float
    armed: bool
    ready: bool
    mode: FlightMode
    system_status: int
    landed_state: int
    attitude_target: AttitudeTarget
    position_target: PositionSetpoint | None
    battery: BatteryState
    battery_cells: int
    battery_capacity_mah: float
    errors: LinkErrors

    @property
    def time_boot_ms(self) -> int:
        return self.t_us // 1000

    @property
    def relative_alt_m(self) -> float:
        return self.alt_amsl_m - self.home.alt_amsl_m
