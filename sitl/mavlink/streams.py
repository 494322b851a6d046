"""One encoder per outgoing telemetry message: VehicleSnapshot -> MAVLink message.

Field conventions follow PX4's `mavlink/streams/*.hpp`: local NED in metres,
GLOBAL_POSITION_INT in degE7 / mm / cm/s, HIGHRES_IMU specific force in FRD,
ODOMETRY velocity in the body frame, every message stamped with simulated time.
"""

from __future__ import annotations

import math
import struct
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.modes import base_mode
from sitl.autopilot.autopilot import BATTERY_CRITICAL, BATTERY_EMERGENCY, BATTERY_LOW, BATTERY_OK
from sitl.mavlink.snapshot import VehicleSnapshot
from sitl.rotation import q_rotate_inv

_S = mavlink
#: SYS_STATUS sensor bits as PX4 v1.16 SIH sends them (measured): present 0x0300402f,
#: enabled the same plus the RC receiver (enabled, never present without RC), health 0x1320c83f
#: once the estimator has converged.
SENSORS_PRESENT = (
    _S.MAV_SYS_STATUS_SENSOR_3D_GYRO | _S.MAV_SYS_STATUS_SENSOR_3D_ACCEL | _S.MAV_SYS_STATUS_SENSOR_3D_MAG
    | _S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | _S.MAV_SYS_STATUS_SENSOR_GPS
    | _S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | _S.MAV_SYS_STATUS_LOGGING | _S.MAV_SYS_STATUS_SENSOR_BATTERY
)
SENSORS_ENABLED = SENSORS_PRESENT | _S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
SENSORS_HEALTHY = (
    SENSORS_PRESENT | _S.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | _S.MAV_SYS_STATUS_AHRS | _S.MAV_SYS_STATUS_PREARM_CHECK
)
#: Unhealthy until the estimator is ready (PX4 reports these after EKF convergence).
NEEDS_CONVERGENCE = _S.MAV_SYS_STATUS_SENSOR_GPS | _S.MAV_SYS_STATUS_AHRS | _S.MAV_SYS_STATUS_PREARM_CHECK

#: AUTOPILOT_VERSION.capabilities, PX4 v1.16's 0xe8ff: MISSION_FLOAT, PARAM_FLOAT, MISSION_INT,
#: COMMAND_INT, PARAM_ENCODE_BYTEWISE, FTP, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED,
#: FLIGHT_TERMINATION, MAVLINK2, MISSION_FENCE, MISSION_RALLY.
CAPABILITIES = (
    _S.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | _S.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | _S.MAV_PROTOCOL_CAPABILITY_MISSION_INT | _S.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | _S.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE | _S.MAV_PROTOCOL_CAPABILITY_FTP
    | _S.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | _S.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | _S.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION | _S.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | _S.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | _S.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
#: PX4's version encoding: major << 24 | minor << 16 | patch << 8 | type (255 = release).
FLIGHT_SW_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 255
MAVLINK_VERSION = 3
NAN = float("nan")

Encoder = Callable[[VehicleSnapshot], mavlink.MAVLink_message]


def heartbeat(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        base_mode(s.mode, s.armed, s.offboard_attitude),
        s.mode.custom_mode,
        s.system_status,
        MAVLINK_VERSION,
    )


def _clamp(x: float, lo: int, hi: int) -> int:
    """A value into its integer field's range (a heavy load or a fault's drain must not overflow it)."""
    return max(lo, min(hi, int(x)))


def sys_status(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    health = SENSORS_HEALTHY if s.ready else SENSORS_HEALTHY & ~NEEDS_CONVERGENCE
    present, enabled = SENSORS_PRESENT, SENSORS_ENABLED
    if s.motor_failed:  # PX4: the failure detector's motor failure, its motors_escs health component
        present, enabled = present | _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, enabled | _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        health &= ~_S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    if s.battery_level >= BATTERY_CRITICAL:
        health &= ~_S.MAV_SYS_STATUS_SENSOR_BATTERY
    e = s.errors
    return mavlink.MAVLink_sys_status_message(
        present, enabled, health,
        150,  # load, per mille
        _clamp(s.battery.voltage_v * 1000.0, 0, 65534),  # uint16 mV (UINT16_MAX: unknown)
        _clamp(s.battery.current_a * 100.0, 0, 32767),  # int16 cA
        int(round(s.battery.remaining * 100.0)),
        0,  # drop_rate_comm
        min(e.total, 65535),  # errors_comm: all rejected inbound messages
        min(e.wrong_target, 65535),  # errors_count1
        min(e.invalid_value, 65535),  # errors_count2
        min(e.malformed, 65535),  # errors_count3
        min(e.unsupported, 65535),  # errors_count4
    )


def extended_sys_state(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, s.landed_state)


def attitude(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    r, p, y = s.euler_rad
    wx, wy, wz = s.est.rates_frd_rad_s
    return mavlink.MAVLink_attitude_message(s.time_boot_ms, r, p, y, wx, wy, wz)


def attitude_quaternion(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    w, x, y, z = s.est.q
    wx, wy, wz = s.est.rates_frd_rad_s
    return mavlink.MAVLink_attitude_quaternion_message(s.time_boot_ms, w, x, y, z, wx, wy, wz, (0.0, 0.0, 0.0, 0.0))


HIGHRES_IMU_FIELDS = 0x1BFF  # acc, gyro, mag, abs pressure, pressure alt, temperature updated


def highres_imu(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    ax, ay, az = s.imu.accel_frd_m_s2
    gx, gy, gz = s.imu.gyro_frd_rad_s
    mx, my, mz = s.mag_frd_gauss
    return mavlink.MAVLink_highres_imu_message(
        s.imu.t_us, ax, ay, az, gx, gy, gz, mx, my, mz,
        s.pressure_hpa, 0.0, s.alt_amsl_m, s.temperature_c,
        HIGHRES_IMU_FIELDS,
        0,
    )


def global_position_int(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    vn, ve, vd = s.est.velocity_ned_m_s
    heading_cdeg = int(round(math.degrees(s.euler_rad[2]) * 100.0)) % 36000
    return mavlink.MAVLink_global_position_int_message(
        s.time_boot_ms,
        int(round(s.lat_deg * 1e7)),
        int(round(s.lon_deg * 1e7)),
        int(round(s.alt_amsl_m * 1000.0)),
        int(round(s.relative_alt_m * 1000.0)),
        int(round(vn * 100.0)),
        int(round(ve * 100.0)),
        int(round(vd * 100.0)),
        heading_cdeg,
    )


def gps_raw_int(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    """A 3D fix at the estimated position, with the accuracies PX4 SIH's simulated GPS reports."""
    vn, ve, _ = s.est.velocity_ned_m_s
    ground = math.hypot(vn, ve)
    cog_cdeg = int(round(math.degrees(math.atan2(ve, vn)) * 100.0)) % 36000
    alt_mm = int(round(s.alt_amsl_m * 1000.0))
    if not s.gnss_fix:  # the receiver has lost it ([[faults]] kind gnss): no fix, no satellites
        return mavlink.MAVLink_gps_raw_int_message(s.t_us, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 65535, 65535,
                                                   65535, 65535, 0, 0, 0, 0, 0, 0, 0)
    return mavlink.MAVLink_gps_raw_int_message(
        s.t_us, mavlink.GPS_FIX_TYPE_3D_FIX, int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7)), alt_mm,
        70, 110, int(round(ground * 100.0)), cog_cdeg, 10, alt_mm, 900, 1780, 400, 0, 0,
    )


ESTIMATOR_OK = 0x3FF  # PX4 SIH's ESTIMATOR_STATUS.flags once converged (attitude .. predicted position)


def estimator_status(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    flags = ESTIMATOR_OK if s.ready else 0
    if not s.position_valid:  # PX4: horizontal position (relative and absolute) no longer valid
        flags &= ~(mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS | mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
                   | mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS)
    return mavlink.MAVLink_estimator_status_message(
        s.t_us, flags, 0.03, 0.03, 0.01, 0.06, 0.0, NAN, 0.29, 0.29,
    )


def scaled_pressure(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_scaled_pressure_message(s.time_boot_ms, s.pressure_hpa, 0.0,
                                                   int(round(s.temperature_c * 100.0)), 0)


def vibration(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    """No vibration in the simulated airframe: zero levels, no clipping."""
    return mavlink.MAVLink_vibration_message(s.t_us, 0.0, 0.0, 0.0, 0, 0, 0)


PWM_DISARMED, PWM_MIN, PWM_MAX = 900, 1000, 2000


def servo_output_raw(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    """The rotor commands as PWM (rotor speed / VEH_W_MAX over 1000..2000 us), 900 disarmed."""
    out = s.motor_outputs
    pwm = [PWM_DISARMED] * 4 if out is None else [int(round(PWM_MIN + (PWM_MAX - PWM_MIN) * u)) for u in out]
    return mavlink.MAVLink_servo_output_raw_message(s.t_us & 0xFFFFFFFF, 0, *pwm[:4], *([0] * 12))


NO_MISSION_TOTAL = 65535


def mission_current(seq: int, total: int) -> mavlink.MAVLink_message:
    """MISSION_CURRENT as PX4 v1.16 sends it (measured): the current item, the count (65535
    before any mission), mission_state and mission_mode left 0 (unknown)."""
    return mavlink.MAVLink_mission_current_message(seq, total or NO_MISSION_TOTAL, 0, 0)


def local_position_ned(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    x, y, z = s.est.position_ned_m
    vx, vy, vz = s.est.velocity_ned_m_s
    return mavlink.MAVLink_local_position_ned_message(s.time_boot_ms, x, y, z, vx, vy, vz)


def odometry(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    x, y, z = s.est.position_ned_m
    vb = q_rotate_inv(s.est.q, s.est.velocity_ned_m_s)
    wx, wy, wz = s.est.rates_frd_rad_s
    unknown = [NAN] + [0.0] * 20  # first element NaN: covariance unknown (MAVLink convention)
    return mavlink.MAVLink_odometry_message(
        s.t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
        x, y, z, s.est.q, vb[0], vb[1], vb[2], wx, wy, wz,
        unknown, unknown, 0, mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100,
    )


def altitude(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    local = -s.est.position_ned_m[2]
    return mavlink.MAVLink_altitude_message(
        s.t_us, s.alt_amsl_m, s.alt_amsl_m, local, s.relative_alt_m, NAN, local,
    )


def attitude_target(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    t = s.attitude_target
    return mavlink.MAVLink_attitude_target_message(s.time_boot_ms, 0, t.q, *t.body_rates_rad_s, t.thrust)


def position_target_local_ned(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    sp = s.position_target
    pos = sp.position_ned if sp and sp.position_ned else (None, None, None)
    vel = sp.velocity_ned if sp and sp.velocity_ned else None
    acc = sp.acceleration_ned if sp and sp.acceleration_ned else None
    mask = 0
    if any(p is None for p in pos):
        mask |= 0b111
    if vel is None:
        mask |= 0b111000
    if acc is None:
        mask |= 0b111000000
    px, py, pz = (NAN if p is None else p for p in pos)
    vx, vy, vz = vel or (NAN, NAN, NAN)
    ax, ay, az = acc or (NAN, NAN, NAN)
    yaw = sp.yaw if sp else NAN
    yaw_rate = sp.yawspeed if sp else NAN
    return mavlink.MAVLink_position_target_local_ned_message(
        s.time_boot_ms, mavlink.MAV_FRAME_LOCAL_NED, mask, px, py, pz, vx, vy, vz, ax, ay, az, yaw, yaw_rate
    )


def vfr_hud(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    vn, ve, vd = s.est.velocity_ned_m_s
    heading = int(round(math.degrees(s.euler_rad[2]))) % 360
    throttle = int(round(100.0 * s.attitude_target.thrust))
    ground = math.hypot(vn, ve)
    return mavlink.MAVLink_vfr_hud_message(ground, ground, heading, throttle, s.alt_amsl_m, -vd)


#: the battery failsafe's level (BAT_*_THR) as BATTERY_STATUS says it
CHARGE_STATES = {BATTERY_OK: mavlink.MAV_BATTERY_CHARGE_STATE_OK, BATTERY_LOW: mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
                 BATTERY_CRITICAL: mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL,
                 BATTERY_EMERGENCY: mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY}


def battery_status(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    b = s.battery
    cell_mv = _clamp(b.voltage_v / s.battery_cells * 1000.0, 0, 65534)
    voltages = [cell_mv if i < s.battery_cells else 65535 for i in range(10)]
    remaining_s = int(b.remaining * s.battery_capacity_mah / 1000.0 / max(b.current_a, 0.1) * 3600.0)
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO,
        2500,  # temperature cdegC
        voltages,
        _clamp(b.current_a * 100.0, 0, 32767),
        _clamp(b.consumed_mah, 0, 2**31 - 1),
        -1,
        int(round(b.remaining * 100.0)),
        remaining_s,
        CHARGE_STATES[s.battery_level],
    )


def home_position(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    h = s.home
    return mavlink.MAVLink_home_position_message(
        int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(round(h.alt_amsl_m * 1000.0)),
        *h.local_ned_m, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, s.t_us,
    )


def timesync_request(s: VehicleSnapshot) -> mavlink.MAVLink_message:
    """A TIMESYNC request (tc1 = 0) carrying our simulated time in ns, as PX4 sends them."""
    return mavlink.MAVLink_timesync_message(0, s.t_us * 1000)


def system_time(t_us: int) -> mavlink.MAVLink_message:
    """SYSTEM_TIME: no wall clock here (time_unix_usec 0, as PX4 without GPS time), time_boot_ms simulated."""
    return mavlink.MAVLink_system_time_message(0, t_us // 1000)


def autopilot_version(sys_id: int) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0,
        b"mavbrdg\x00", bytes(8), bytes(8),
        0, 0, 0x4D42_0000 + sys_id,  # uid: unique per vehicle
    )


MSG_ID_PROTOCOL_VERSION = 300


class ProtocolVersionMessage(mavlink.MAVLink_message):
    """PROTOCOL_VERSION (#300): in the MAVLink spec, missing from pymavlink 2.4.50's dialects.

    Built on pymavlink's message class; CRC extra 217 computed from the message
    definition the way pymavlink's generator does (checked against TIMESYNC's 34).
    """

    id = MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int, spec_hash: bytes, library_hash: bytes):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field, self._instance_offset = None, -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = spec_hash, library_hash

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.version, self.min_version, self.max_version, self.spec_version_hash, self.library_version_hash
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def protocol_version() -> mavlink.MAVLink_message:
    """MAVLink 2 only: version 200, minimum 100, maximum 200."""
    return ProtocolVersionMessage(200, 100, 200, bytes(8), bytes(8))


#: Every periodic stream, by message id.
STREAMS: dict[int, Encoder] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: odometry,
    mavlink.MAVLINK_MSG_ID_ALTITUDE: altitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: timesync_request,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    mavlink.MAVLINK_MSG_ID_VIBRATION: vibration,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: lambda s: mission_current(s.mission_seq, s.mission_total),
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: lambda s: system_time(s.t_us),
}

#: Messages whose time field the lockstep handshake keys on (they carry time_boot_ms or time_usec).
STAMPED = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
        mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_ODOMETRY,
        mavlink.MAVLINK_MSG_ID_ALTITUDE,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET,
        mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
    }
)
