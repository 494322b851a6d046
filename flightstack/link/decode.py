"""MAVLink message -> topic (z-up frames), or a rejection. One function per message.

Every numeric field the topic carries is checked finite (and in range where a
range is meaningful); a message that fails is rejected with a reason, never
passed on.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import frames
from flightstack.topics import (
    AutopilotOdometry,
    AutopilotPosition,
    AutopilotThrust,
    CableDirection,
    JointAngles,
    JointState,
    CommandAck,
    Health,
    ImuSample,
    LandedState,
    ParamValue,
    PoseMeasurement,
    StatusText,
    WristWrench,
    Timesync,
    Topic,
    VehicleStatus,
)

MOCAP_COMPONENT_BASE = 25  # MAV_COMP_ID_USER1: part 0 of a body (docs/mocap.md)
MAX_ACCEL_M_S2 = 2000.0
MAX_RATE_RAD_S = 100.0
MAX_POSITION_M = 1.0e5


@dataclass(frozen=True)
class Rejected:
    reason: str


def _finite(*values) -> bool:
    return all(map(math.isfinite, values))


def heartbeat(m) -> Topic | Rejected:
    if m.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
        return Rejected("heartbeat not from an autopilot")
    custom = m.custom_mode
    return VehicleStatus(
        armed=bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        main_mode=(custom >> 16) & 0xFF,
        sub_mode=(custom >> 24) & 0xFF,
        system_status=m.system_status,
    )


def highres_imu(m) -> Topic | Rejected:
    ax, ay, az, gx, gy, gz = m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro
    if (not _finite(ax, ay, az, gx, gy, gz) or max(abs(ax), abs(ay), abs(az)) > MAX_ACCEL_M_S2
            or max(abs(gx), abs(gy), abs(gz)) > MAX_RATE_RAD_S):
        return Rejected("IMU values not finite or out of range")
    # FRD -> FLU (`frames.frd_to_flu`), written out: every IMU sample of every vehicle comes here
    return ImuSample(m.time_usec * 1e-6, np.array((ax, -ay, -az)), np.array((gx, -gy, -gz)))


def _pose(m, what: str) -> tuple[np.ndarray, np.ndarray] | Rejected:
    """A pose message's position (ENU) and unit attitude (FLU -> ENU), checked."""
    p, q = (m.x, m.y, m.z), m.q
    if not _finite(*p, *q) or max(map(abs, p)) > MAX_POSITION_M:
        return Rejected(f"{what} not finite or out of range")
    qw, qx, qy, qz = q
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if abs(n - 1.0) > 0.05:
        return Rejected(f"{what} quaternion norm {n:.3g}")
    return frames.ned_to_enu(p), frames.q_ned_frd_to_enu_flu((qw / n, qx / n, qy / n, qz / n))


def att_pos_mocap(m) -> Topic | Rejected:
    pose = _pose(m, "mocap pose")
    if isinstance(pose, Rejected):
        return pose
    part = m.get_srcComponent() - MOCAP_COMPONENT_BASE
    if part < 0:
        return Rejected(f"mocap frame from component {m.get_srcComponent()}")
    pos_var, att_var = _pose_variances(m.covariance)
    return PoseMeasurement(
        t_s=m.time_usec * 1e-6,
        sys_id=m.get_srcSystem(),
        part=part,
        position_enu_m=pose[0],
        q_enu_flu=pose[1],
        position_var_m2=pos_var,
        attitude_var_rad2=att_var,
    )


def _pose_variances(cov) -> tuple[float | None, float | None]:
    """Mean position and attitude variances from a 6x6 pose covariance's upper triangle (21
    values, row-major: x, y, z, roll, pitch, yaw); None, None when it is unknown (NaN first, as
    MAVLink says, or any NaN) or its first variance is not positive."""
    if not _finite(cov[0], cov[6], cov[11], cov[15], cov[18], cov[20]) or cov[0] <= 0.0:
        return None, None
    return (cov[0] + cov[6] + cov[11]) / 3.0, (cov[15] + cov[18] + cov[20]) / 3.0


def odometry(m) -> Topic | Rejected:
    """The autopilot's estimate: position in its local NED frame, attitude body FRD -> NED (the
    child frame names the velocity's frame: PX4 v1.16 sends LOCAL_NED, this SITL BODY_FRD)."""
    if m.frame_id != mavlink.MAV_FRAME_LOCAL_NED or m.child_frame_id not in (mavlink.MAV_FRAME_BODY_FRD,
                                                                              mavlink.MAV_FRAME_LOCAL_NED):
        return Rejected(f"odometry in frames {m.frame_id}/{m.child_frame_id}, not LOCAL_NED/BODY_FRD")
    pose = _pose(m, "odometry")
    if isinstance(pose, Rejected):
        return pose
    return AutopilotOdometry(m.time_usec * 1e-6, *pose, *_pose_variances(m.pose_covariance))


def timesync(m) -> Topic | Rejected:
    return Timesync(m.tc1, m.ts1)


RESULT_NAMES = {v: k for k, v in vars(mavlink).items() if k.startswith("MAV_RESULT_") and isinstance(v, int)}


def sys_status(m) -> Topic | Rejected:
    """A sensor is unhealthy when present and enabled but not healthy (MAVLink's SYS_STATUS)."""
    bad = m.onboard_control_sensors_present & m.onboard_control_sensors_enabled & ~m.onboard_control_sensors_health
    return Health(not bad & mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)


def extended_sys_state(m) -> Topic | Rejected:
    return LandedState(m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND,
                       m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR)


def command_ack(m) -> Topic | Rejected:
    return CommandAck(m.command, m.result == mavlink.MAV_RESULT_ACCEPTED,
                      m.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED, RESULT_NAMES.get(m.result, str(m.result)))


def param_value(m) -> Topic | Rejected:
    name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "replace")
    name = name.split("\x00", 1)[0]
    value = m.param_value
    if m.param_type == mavlink.MAV_PARAM_TYPE_INT32:  # PX4: integers bytewise in the float field
        value = struct.unpack("<i", struct.pack("<f", value))[0]
    elif not _finite(value):
        return Rejected(f"parameter {name} not finite")
    return ParamValue(name, float(value))


def statustext(m) -> Topic | Rejected:
    text = m.text if isinstance(m.text, str) else m.text.decode("utf-8", "replace")
    return StatusText(m.severity, text.split("\x00", 1)[0], m.id, m.chunk_seq)


def local_position_ned(m) -> Topic | Rejected:
    p, v = (m.x, m.y, m.z), (m.vx, m.vy, m.vz)
    if not _finite(*p, *v):
        return Rejected("local position not finite")
    return AutopilotPosition(m.time_boot_ms * 1e-3, frames.ned_to_enu(p), frames.ned_to_enu(v))


def attitude_target(m) -> Topic | Rejected:
    if not _finite(m.thrust) or not 0.0 <= m.thrust <= 1.0:
        return Rejected("attitude target thrust not finite or outside 0..1")
    return AutopilotThrust(m.thrust)


def debug_vect(m) -> Topic | Rejected:
    name = m.name if isinstance(m.name, str) else m.name.decode("ascii", "replace")
    name = name.split("\x00", 1)[0]
    if not name.startswith("CABLE") or not name[5:].isdigit():
        return Rejected(f"DEBUG_VECT {name!r} is not a cable direction")
    u = (m.x, m.y, m.z)
    if not _finite(*u) or abs(math.sqrt(sum(c * c for c in u)) - 1.0) > 0.05:
        return Rejected("cable direction not finite or not a unit vector")
    return CableDirection(m.time_usec * 1e-6, int(name[5:]), frames.frd_to_flu(u))


MAX_JOINT_RAD = 4.0 * math.pi


def actuator_output_status(m) -> Topic | Rejected:
    n = bin(m.active).count("1")
    angles = tuple(m.actuator[:n])
    if not 0 < n <= 16 or not _finite(*angles) or max(abs(a) for a in angles) > MAX_JOINT_RAD:
        return Rejected("joint angles not finite, out of range or none active")
    return JointAngles(m.time_usec * 1e-6, np.array(angles))


MAX_JOINT_RATE_RAD_S = 1e3
MAX_JOINT_TORQUE_N_M = 1e4
MAX_WRIST_FORCE_N = 1e4


def debug_float_array(m) -> Topic | Rejected:
    """DEBUG_FLOAT_ARRAY "JOINTS" (array_id n: q, q', theta, theta', tau per joint) or "WRIST_FT"
    (force, torque in the tool frame) of a cable-driven arm (docs/dual_arm.md)."""
    name = m.name if isinstance(m.name, str) else m.name.decode("ascii", "replace")
    name = name.split("\x00", 1)[0]
    t = m.time_usec * 1e-6
    if name == "JOINTS":
        n = m.array_id
        if not 0 < n <= len(m.data) // 5:
            return Rejected(f"DEBUG_FLOAT_ARRAY JOINTS: array_id {n} is no joint count")
        v = np.array(m.data[: 5 * n], float).reshape(5, n)
        limits = (MAX_JOINT_RAD, MAX_JOINT_RATE_RAD_S, MAX_JOINT_RAD, MAX_JOINT_RATE_RAD_S, MAX_JOINT_TORQUE_N_M)
        if not np.isfinite(v).all() or any(np.abs(row).max() > lim for row, lim in zip(v, limits)):
            return Rejected("joint state not finite or out of range")
        return JointState(t, *v)
    if name == "WRIST_FT":
        v = np.array(m.data[:6], float)
        if not np.isfinite(v).all() or np.abs(v).max() > MAX_WRIST_FORCE_N:
            return Rejected("wrist force/torque not finite or out of range")
        return WristWrench(t, v[:3], v[3:])
    return Rejected(f"DEBUG_FLOAT_ARRAY {name!r} is not an arm's")


DECODERS = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP: att_pos_mocap,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_COMMAND_ACK: command_ack,
    mavlink.MAVLINK_MSG_ID_PARAM_VALUE: param_value,
    mavlink.MAVLINK_MSG_ID_STATUSTEXT: statustext,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: odometry,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: timesync,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mavlink.MAVLINK_MSG_ID_DEBUG_VECT: debug_vect,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: debug_float_array,
}


def stamp_ms(m) -> int | None:
    """The simulated/vehicle time a telemetry message is stamped with, in ms (None if unstamped)."""
    t = getattr(m, "time_boot_ms", None)
    if t is not None:
        return t
    t = getattr(m, "time_usec", None)
    return None if t is None else t // 1000
