"""The messages of PX4's simulator interface (docs/px4.md), one encoder per message, and the
decoder of PX4's outputs.

HIL_SENSOR carries the IMU every period and the magnetometer and barometer when they are due
(`fields_updated`: PX4's simulator_mavlink reads accel bits 0-2, gyro 3-5, mag 6-8, and the
barometer only when abs_pressure, pressure_alt and temperature, bits 9, 11, 12, come
together); its `time_usec` sets PX4's clock (lockstep). Units as MAVLink defines them: m/s^2,
rad/s, gauss, hPa, m, degC; body FRD. HIL_GPS: degE7, mm above mean sea level, cm, cm/s.
HIL_STATE_QUATERNION: PX4's ground truth (it asks for it with MAV_CMD_SET_MESSAGE_INTERVAL).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.px4_hil import ARMED_FLAG, N_ROTORS, Px4Outputs
from sitl.rotation import Quat, Vec3

ACCEL_GYRO_FIELDS = 0x3F
MAG_FIELDS = 0x1C0
BARO_FIELDS = 0x200 | 0x800 | 0x1000  # abs_pressure, pressure_alt, temperature
G_PER_M_S2 = 1000.0 / 9.80665  # mG


def hil_sensor(t_us: int, accel_frd: Vec3, gyro_frd: Vec3, mag_frd_gauss: Vec3 | None,
               baro: tuple[float, float, float] | None) -> mavlink.MAVLink_hil_sensor_message:
    """baro: (pressure [Pa], pressure altitude [m], temperature [degC]) when due."""
    fields = ACCEL_GYRO_FIELDS
    mag = mag_frd_gauss or (0.0, 0.0, 0.0)
    if mag_frd_gauss is not None:
        fields |= MAG_FIELDS
    p_pa, alt_m, temp_c = baro or (0.0, 0.0, 0.0)
    if baro is not None:
        fields |= BARO_FIELDS
    return mavlink.MAVLink_hil_sensor_message(
        t_us, *accel_frd, *gyro_frd, *mag, p_pa / 100.0, 0.0, alt_m, temp_c, fields, 0)


def hil_gps(t_us: int, lat_deg: float, lon_deg: float, alt_amsl_m: float, velocity_ned_m_s: Vec3,
            eph_m: float, epv_m: float, satellites: int) -> mavlink.MAVLink_hil_gps_message:
    vn, ve, vd = velocity_ned_m_s
    speed = math.hypot(vn, ve)
    cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000 if speed > 0.05 else 65535
    return mavlink.MAVLink_hil_gps_message(
        t_us, 3, int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), int(round(alt_amsl_m * 1000.0)),
        min(65535, int(round(eph_m * 100.0))), min(65535, int(round(epv_m * 100.0))),
        min(65535, int(round(speed * 100.0))), _cm(vn), _cm(ve), _cm(vd), cog, satellites, 0, 0)


def hil_state_quaternion(t_us: int, q: Quat, rates_frd: Vec3, lat_deg: float, lon_deg: float, alt_amsl_m: float,
                         velocity_ned_m_s: Vec3, accel_frd: Vec3) -> mavlink.MAVLink_hil_state_quaternion_message:
    speed = min(65535, int(round(math.sqrt(sum(v * v for v in velocity_ned_m_s)) * 100.0)))
    return mavlink.MAVLink_hil_state_quaternion_message(
        t_us, q, *rates_frd, int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), int(round(alt_amsl_m * 1000.0)),
        *(_cm(v) for v in velocity_ned_m_s), speed, speed,
        *(max(-32768, min(32767, int(round(a * G_PER_M_S2)))) for a in accel_frd))


def _cm(v_m_s: float) -> int:
    return max(-32768, min(32767, int(round(v_m_s * 100.0))))


def outputs_of(msg) -> Px4Outputs | None:
    """PX4's HIL_ACTUATOR_CONTROLS as outputs, or None when a motor's value is not a finite
    number (rejected: the physics keeps the previous outputs)."""
    motors = tuple(float(u) for u in msg.controls[:N_ROTORS])
    if not all(math.isfinite(u) for u in motors):
        return None
    return Px4Outputs(int(msg.time_usec), bool(msg.mode & ARMED_FLAG), motors)
