"""Setpoints and commands -> MAVLink messages (z-up frames converted back to NED/FRD here)."""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import frames
from flightstack.topics import AttitudeThrust

AUTOPILOT = mavlink.MAV_COMP_ID_AUTOPILOT1
#: SET_ATTITUDE_TARGET type_mask: body rates ignored, attitude and thrust used (as MAVSDK's attitude offboard)
ATTITUDE_AND_THRUST = 0b0000_0111
NAN = float("nan")


def attitude_target(stamp_ms: int, target: int, sp: AttitudeThrust) -> mavlink.MAVLink_message:
    """SET_ATTITUDE_TARGET; stamp_ms is the newest telemetry time answered (the lockstep handshake)."""
    q = frames.q_enu_flu_to_ned_frd(sp.q_enu_flu)
    thrust = min(1.0, max(0.0, float(sp.thrust)))
    return mavlink.MAVLink_set_attitude_target_message(
        stamp_ms, target, AUTOPILOT, ATTITUDE_AND_THRUST, [float(c) for c in q], 0.0, 0.0, 0.0, thrust
    )


#: SET_POSITION_TARGET_LOCAL_NED type_mask: position only (velocity, acceleration, yaw, yaw rate ignored)
POSITION_ONLY = 0b0000_1101_1111_1000


def position_hold(stamp_ms: int, target: int, position_enu_local_m) -> mavlink.MAVLink_message:
    """Hold a point of the autopilot's own local frame (a safe setpoint while no estimate exists)."""
    x, y, z = (float(c) for c in frames.enu_to_ned(position_enu_local_m))
    return mavlink.MAVLink_set_position_target_local_ned_message(
        stamp_ms, target, AUTOPILOT, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0
    )


def command(target: int, command_id: int, *params: float, confirmation: int = 0) -> mavlink.MAVLink_message:
    p = list(params) + [NAN] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(target, AUTOPILOT, command_id, confirmation, *p)


def arm(target: int, confirmation: int = 0):
    return command(target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, confirmation=confirmation)


def takeoff(target: int, confirmation: int = 0):
    """NAV_TAKEOFF to MIS_TAKEOFF_ALT (altitude NaN, as MAVSDK)."""
    return command(target, mavlink.MAV_CMD_NAV_TAKEOFF, confirmation=confirmation)


def land(target: int, confirmation: int = 0):
    return command(target, mavlink.MAV_CMD_NAV_LAND, confirmation=confirmation)


def set_px4_mode(target: int, main_mode: int, sub_mode: int = 0, confirmation: int = 0):
    return command(target, mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                   float(main_mode), float(sub_mode), confirmation=confirmation)


def message_interval(target: int, msg_id: int, interval_us: float, confirmation: int = 0):
    return command(target, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), float(interval_us),
                   confirmation=confirmation)


def param_read(target: int, name: str):
    return mavlink.MAVLink_param_request_read_message(target, AUTOPILOT, name.encode(), -1)


def param_set_float(target: int, name: str, value: float):
    return mavlink.MAVLink_param_set_message(target, AUTOPILOT, name.encode(), float(value),
                                             mavlink.MAV_PARAM_TYPE_REAL32)


def param_set_int(target: int, name: str, value: int):
    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return mavlink.MAVLink_param_set_message(target, AUTOPILOT, name.encode(), wire, mavlink.MAV_PARAM_TYPE_INT32)


def heartbeat():
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
