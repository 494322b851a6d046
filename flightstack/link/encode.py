"""Setpoints and commands -> MAVLink messages (z-up frames converted back to NED/FRD here)."""

from __future__ import annotations

import math

import struct
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import frames, wire
from flightstack.topics import AttitudeThrust

AUTOPILOT = mavlink.MAV_COMP_ID_AUTOPILOT1
#: SET_ATTITUDE_TARGET type_mask: body rates ignored, attitude and thrust used (as MAVSDK's attitude offboard)
ATTITUDE_AND_THRUST = 0b0000_0111
SET_ATTITUDE_TARGET = mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET
NAN = float("nan")


def attitude_target(stamp_ms: int, target: int, sp: AttitudeThrust) -> wire.Payload:
    """SET_ATTITUDE_TARGET; stamp_ms is the newest telemetry time answered (the lockstep handshake).
    As a `wire.Payload` (every period and vehicle): time_boot_ms, q, the body rates, thrust,
    target system and component, type_mask."""
    q = frames.q_enu_flu_to_ned_frd(sp.q_enu_flu)
    thrust = min(1.0, max(0.0, float(sp.thrust)))
    return wire.Payload(SET_ATTITUDE_TARGET, (stamp_ms, *q, 0.0, 0.0, 0.0, thrust, target, AUTOPILOT, ATTITUDE_AND_THRUST))


#: SET_POSITION_TARGET_LOCAL_NED type_mask: position only (velocity, acceleration, yaw, yaw rate ignored)
POSITION_ONLY = 0b0000_1101_1111_1000


ARM_ACTUATOR_GROUP = 2  # docs/manipulator.md: PX4's auxiliary group
ARM_RANGE_RAD = math.pi
ARM_TORQUE_GROUP = 3  # docs/dual_arm.md: a cable-driven arm's motors


def _actuator_target(group: int, target: int, controls) -> mavlink.MAVLink_message:
    """SET_ACTUATOR_CONTROL_TARGET of one group, each control clamped to -1 .. 1, the rest 0."""
    values = [max(-1.0, min(1.0, float(c))) for c in controls]
    return mavlink.MAVLink_set_actuator_control_target_message(0, group, target, AUTOPILOT, values + [0.0] * (8 - len(values)))


def arm_joints(target: int, joints_rad) -> mavlink.MAVLink_message:
    """SET_ACTUATOR_CONTROL_TARGET group 2: joint k's angle / pi in controls[k]."""
    return _actuator_target(ARM_ACTUATOR_GROUP, target, [a / ARM_RANGE_RAD for a in joints_rad])


def arm_torques(target: int, torques_n_m, limits_n_m) -> mavlink.MAVLink_message:
    """SET_ACTUATOR_CONTROL_TARGET group 3: motor k's torque / its limit in controls[k]
    (docs/dual_arm.md)."""
    return _actuator_target(ARM_TORQUE_GROUP, target, [t / lim for t, lim in zip(torques_n_m, limits_n_m)])


def centre_of_gravity(t_us: int, r_G_flu_m) -> mavlink.MAVLink_message:
    """DEBUG_VECT "COG": the centre of gravity in the body frame, FRD on the wire."""
    x, y, z = (float(c) for c in frames.flu_to_frd(r_G_flu_m))
    return mavlink.MAVLink_debug_vect_message(b"COG", int(t_us), x, y, z)


def debug_vector(t_us: float, name: str, v_flu) -> mavlink.MAVLink_message:
    """DEBUG_VECT of magnitudes per body axis (x, y, z: the same in FLU and FRD)."""
    x, y, z = (float(c) for c in v_flu)
    return mavlink.MAVLink_debug_vect_message(name.encode()[:10], int(t_us), x, y, z)


def named_value(t_ms: int, name: str, value: float) -> mavlink.MAVLink_message:
    """NAMED_VALUE_FLOAT (name up to 10 characters)."""
    return mavlink.MAVLink_named_value_float_message(int(t_ms), name.encode()[:10], float(value))


def position_hold(stamp_ms: int, target: int, position_enu_local_m) -> mavlink.MAVLink_message:
    """Hold a point of the autopilot's own local frame (a safe setpoint while no estimate exists)."""
    x, y, z = (float(c) for c in frames.enu_to_ned(position_enu_local_m))
    return mavlink.MAVLink_set_position_target_local_ned_message(
        stamp_ms, target, AUTOPILOT, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0
    )


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG to send until acknowledged; `build(confirmation)` makes each attempt."""

    command_id: int
    what: str
    build: Callable[[int], mavlink.MAVLink_message]


def command(target: int, command_id: int, what: str, *params: float) -> Command:
    p = list(params) + [NAN] * (7 - len(params))
    return Command(command_id, what, lambda c: mavlink.MAVLink_command_long_message(target, AUTOPILOT, command_id, c, *p))


def arm(target: int) -> Command:
    return command(target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "arm", 1.0, 0.0)


def disarm(target: int) -> Command:
    return command(target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "disarm", 0.0, 0.0)


def takeoff(target: int) -> Command:
    """NAV_TAKEOFF to MIS_TAKEOFF_ALT (altitude NaN, as MAVSDK)."""
    return command(target, mavlink.MAV_CMD_NAV_TAKEOFF, "takeoff")


def land(target: int) -> Command:
    return command(target, mavlink.MAV_CMD_NAV_LAND, "land")


PX4_OFFBOARD = 6  # PX4 main mode (custom_mode bits 16-23)
PX4_AUTO, PX4_AUTO_LOITER = 4, 3
_PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
_PX4_AUTO_MODES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
                   9: "PRECLAND"}


def px4_mode_name(main_mode: int, sub_mode: int) -> str:
    """PX4's name of a heartbeat's custom mode: POSCTL, AUTO.LOITER, ..."""
    name = _PX4_MAIN_MODES.get(main_mode, f"mode {main_mode}")
    return f"{name}.{_PX4_AUTO_MODES.get(sub_mode, sub_mode)}" if main_mode == PX4_AUTO else name


def offboard(target: int) -> Command:
    return command(target, mavlink.MAV_CMD_DO_SET_MODE, "offboard",
                   float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(PX4_OFFBOARD), 0.0)


def message_interval(target: int, msg_id: int, interval_us: float, what: str) -> Command:
    return command(target, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, what, float(msg_id), float(interval_us))


#: What the companion turns off (it fuses IMU and mocap itself) and keeps at a low rate.
_STREAMS_OFF = (
    mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_VFR_HUD,
    mavlink.MAVLINK_MSG_ID_ALTITUDE,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, mavlink.MAVLINK_MSG_ID_TIMESYNC,
)


def companion_streams(target: int, imu_rate_hz: float, odometry_rate_hz: float | None = None) -> list[Command]:
    """SET_MESSAGE_INTERVALs for the streams the companion needs: HIGHRES_IMU at imu_rate_hz,
    LOCAL_POSITION_NED at 5 Hz (a fallback hold point), ATTITUDE_TARGET at 5 Hz (the thrust to
    take over with), ODOMETRY at odometry_rate_hz when the autopilot's estimate is fused, the
    others off."""
    cmds = [message_interval(target, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 1e6 / imu_rate_hz, "IMU rate")]
    cmds.append(message_interval(target, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 200_000, "local position rate"))
    cmds.append(message_interval(target, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 200_000, "attitude target rate"))
    if odometry_rate_hz is not None:
        cmds.append(message_interval(target, mavlink.MAVLINK_MSG_ID_ODOMETRY, 1e6 / odometry_rate_hz, "odometry rate"))
    off = [m for m in _STREAMS_OFF if odometry_rate_hz is None or m != mavlink.MAVLINK_MSG_ID_ODOMETRY]
    cmds += [message_interval(target, m, -1, f"stop {mavlink.mavlink_map[m].msgname}") for m in off]
    return cmds


def param_read(target: int, name: str):
    return mavlink.MAVLink_param_request_read_message(target, AUTOPILOT, name.encode(), -1)


def param_set_float(target: int, name: str, value: float):
    return mavlink.MAVLink_param_set_message(target, AUTOPILOT, name.encode(), float(value),
                                             mavlink.MAV_PARAM_TYPE_REAL32)


def param_set_int(target: int, name: str, value: int):
    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return mavlink.MAVLink_param_set_message(target, AUTOPILOT, name.encode(), wire, mavlink.MAV_PARAM_TYPE_INT32)


def timesync_request(now_ns: int):
    """TIMESYNC tc1 = 0: a request carrying the companion's clock (ns)."""
    return mavlink.MAVLink_timesync_message(0, int(now_ns))


def heartbeat():
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
