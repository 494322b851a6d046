"""Validation of inbound messages at the boundary: a typed value or a counted rejection.

PX4's receiver (`mavlink_receiver.cpp`) accepts a message only when its target
matches (or is broadcast, 0) and its values are finite. Here every check that
fails returns a `Rejection` naming why; nothing unchecked reaches the autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.inputs import ManualControl, OffboardAttitude, OffboardPosition
from sitl.rotation import q_normalize

AUTOPILOT_COMPONENT = 1

#: Bounds beyond which a setpoint is not a plausible command for a multicopter.
MAX_RATE_RAD_S = 35.0  # 2000 deg/s
MAX_POSITION_M = 1.0e4
MAX_VELOCITY_M_S = 50.0
MAX_ACCELERATION_M_S2 = 50.0
QUATERNION_NORM_TOLERANCE = 0.1

# SET_ATTITUDE_TARGET type_mask bits (ATTITUDE_TARGET_TYPEMASK)
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_THRUST_BODY, ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 32, 64, 128

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (POSITION_TARGET_TYPEMASK)
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11


class Rejection(Enum):
    WRONG_TARGET = "wrong_target"
    INVALID_VALUE = "invalid_value"
    UNSUPPORTED = "unsupported"


@dataclass(frozen=True)
class Rejected:
    why: Rejection
    detail: str


def targets_us(target_system: int, target_component: int, sys_id: int) -> bool:
    """True when a message is addressed to this autopilot (or broadcast)."""
    return target_system in (0, sys_id) and target_component in (0, AUTOPILOT_COMPONENT)


def _finite(*values: float) -> bool:
    return all(map(math.isfinite, values))


def set_attitude_target(m, sys_id: int) -> OffboardAttitude | Rejected:
    """SET_ATTITUDE_TARGET with PX4's type_mask semantics."""
    if not targets_us(m.target_system, m.target_component, sys_id):
        return Rejected(Rejection.WRONG_TARGET, f"for {m.target_system}:{m.target_component}")
    mask = m.type_mask
    ignore_att = bool(mask & ATT_IGNORE_ATTITUDE)
    # written out, not with generators: every vehicle's answer comes here every period
    rates = (None if mask & ATT_IGNORE_ROLL_RATE else m.body_roll_rate,
             None if mask & ATT_IGNORE_PITCH_RATE else m.body_pitch_rate,
             None if mask & ATT_IGNORE_YAW_RATE else m.body_yaw_rate)
    if ignore_att and rates == (None, None, None):
        return Rejected(Rejection.INVALID_VALUE, "type_mask ignores both attitude and rates")
    q = None
    if not ignore_att:
        qw, qx, qy, qz = m.q
        if not _finite(qw, qx, qy, qz):
            return Rejected(Rejection.INVALID_VALUE, "quaternion not finite")
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
            return Rejected(Rejection.INVALID_VALUE, f"quaternion norm {n:.3g}")
        q = q_normalize((qw, qx, qy, qz))
    for r in rates:
        if r is not None and not (math.isfinite(r) and abs(r) <= MAX_RATE_RAD_S):
            return Rejected(Rejection.INVALID_VALUE, f"body rate {r!r}")
    thrust = None
    if not mask & ATT_IGNORE_THRUST:
        if not (math.isfinite(m.thrust) and 0.0 <= m.thrust <= 1.0):
            return Rejected(Rejection.INVALID_VALUE, f"thrust {m.thrust!r} outside 0..1")
        thrust = float(m.thrust)
    return OffboardAttitude(q, rates, thrust)


def set_position_target_local_ned(m, sys_id: int, yaw_now: float) -> OffboardPosition | Rejected:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED or MAV_FRAME_BODY_NED.

    BODY_NED (MAVSDK's velocity-body API) gives velocity and acceleration in the
    heading frame; they are rotated into local NED with the current yaw, as PX4 does.
    """
    if not targets_us(m.target_system, m.target_component, sys_id):
        return Rejected(Rejection.WRONG_TARGET, f"for {m.target_system}:{m.target_component}")
    frame = m.coordinate_frame
    if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
        return Rejected(Rejection.UNSUPPORTED, f"coordinate_frame {frame}")
    mask = m.type_mask
    if mask & FORCE_SET:
        return Rejected(Rejection.UNSUPPORTED, "force setpoints")

    def vec(bits, values, limit, what):
        if mask & bits == bits:
            return None
        if not _finite(*values) or max(abs(v) for v in values) > limit:
            raise ValueError(f"{what} {values!r}")
        return tuple(float(v) for v in values)

    try:
        pos = vec(POS_IGNORE, (m.x, m.y, m.z), MAX_POSITION_M, "position")
        vel = vec(VEL_IGNORE, (m.vx, m.vy, m.vz), MAX_VELOCITY_M_S, "velocity")
        acc = vec(ACC_IGNORE, (m.afx, m.afy, m.afz), MAX_ACCELERATION_M_S2, "acceleration")
    except ValueError as exc:
        return Rejected(Rejection.INVALID_VALUE, str(exc))
    yaw = None if mask & YAW_IGNORE else m.yaw
    yaw_rate = None if mask & YAW_RATE_IGNORE else m.yaw_rate
    if (yaw is not None and not (math.isfinite(yaw) and abs(yaw) <= 2.0 * math.pi)) or (
        yaw_rate is not None and not (math.isfinite(yaw_rate) and abs(yaw_rate) <= MAX_RATE_RAD_S)
    ):
        return Rejected(Rejection.INVALID_VALUE, "yaw or yaw rate")
    if pos is None and vel is None and acc is None:
        return Rejected(Rejection.INVALID_VALUE, "type_mask ignores position, velocity and acceleration")
    if frame == mavlink.MAV_FRAME_BODY_NED:
        if pos is not None:
            return Rejected(Rejection.UNSUPPORTED, "position in MAV_FRAME_BODY_NED")
        c, s = math.cos(yaw_now), math.sin(yaw_now)
        rot = lambda v: None if v is None else (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])  # noqa: E731
        vel, acc = rot(vel), rot(acc)
    return OffboardPosition(pos, vel, acc, yaw, yaw_rate)


#: SET_ACTUATOR_CONTROL_TARGET for an arm (docs/manipulator.md): PX4's actuator group 2
#: (auxiliary, where payloads and grippers listen), controls[k] = joint k's angle / ARM_RANGE_RAD.
ARM_ACTUATOR_GROUP = 2
ARM_RANGE_RAD = math.pi


def _actuator_controls(m, sys_id: int, group: int, n: int, what: str) -> tuple[float, ...] | Rejected:
    """The first n controls of a SET_ACTUATOR_CONTROL_TARGET for this system's group, each finite
    and within -1 .. 1, or why not."""
    if not targets_us(m.target_system, m.target_component, sys_id):
        return Rejected(Rejection.WRONG_TARGET, "SET_ACTUATOR_CONTROL_TARGET for another system")
    if m.group_mlx != group:
        return Rejected(Rejection.UNSUPPORTED, f"actuator group {m.group_mlx} ({what} are group {group})")
    values = tuple(m.controls[:n])
    if not _finite(*values) or any(abs(x) > 1.0 for x in values):
        return Rejected(Rejection.INVALID_VALUE, "actuator controls not finite or outside -1 .. 1")
    return values


def set_actuator_control_target(m, sys_id: int, n_joints: int) -> tuple[float, ...] | Rejected:
    """The arm's joint angle commands [rad], or why not."""
    values = _actuator_controls(m, sys_id, ARM_ACTUATOR_GROUP, n_joints, "the arm's joints")
    return values if isinstance(values, Rejected) else tuple(x * ARM_RANGE_RAD for x in values)


#: SET_ACTUATOR_CONTROL_TARGET for a cable-driven arm's motors (docs/dual_arm.md): actuator
#: group 3, controls[k] = motor k's torque / its limit (the arm file's drive.torque_max_n_m).
ARM_TORQUE_GROUP = 3


def set_actuator_torque_target(m, sys_id: int, limits_n_m: tuple[float, ...]) -> tuple[float, ...] | Rejected:
    """A cable-driven arm's motor torques [N m], or why not."""
    values = _actuator_controls(m, sys_id, ARM_TORQUE_GROUP, len(limits_n_m), "the arm's motors")
    return values if isinstance(values, Rejected) else tuple(x * limit for x, limit in zip(values, limits_n_m))


#: DEBUG_VECT "COG" from the companion (docs/manipulator.md): the centre of gravity in the body
#: frame FRD [m], for the autopilot's compensation (MC_ATT_CTRL = 3). No plausible airframe has
#: it farther than MAX_COG_M from its origin.
MAX_COG_M = 2.0


def cog_vector(m) -> tuple[float, float, float] | Rejected | None:
    """r_G from a DEBUG_VECT named "COG", or why not; None for another DEBUG_VECT."""
    name = m.name if isinstance(m.name, str) else m.name.decode("ascii", "replace")
    if name.split("\x00", 1)[0] != "COG":
        return None
    r = (m.x, m.y, m.z)
    if not _finite(*r) or max(abs(c) for c in r) > MAX_COG_M:
        return Rejected(Rejection.INVALID_VALUE, "COG not finite or out of range")
    return r


def manual_control(m, sys_id: int) -> ManualControl | Rejected:
    """MANUAL_CONTROL: x, y, r in -1000..1000, z (throttle) in 0..1000, as QGroundControl's
    virtual joystick and MAVSDK's ManualControl send them; the sticks unused (0x7fff) centred."""
    if m.target not in (0, sys_id):
        return Rejected(Rejection.WRONG_TARGET, "manual control")
    unused = 0x7FFF
    x, y, r = (0 if v == unused else v for v in (m.x, m.y, m.r))
    z = 500 if m.z == unused else m.z
    if not (all(-1000 <= v <= 1000 for v in (x, y, r)) and 0 <= z <= 1000):
        return Rejected(Rejection.INVALID_VALUE, "manual control out of range")
    return ManualControl(x / 1000.0, y / 1000.0, z / 1000.0, r / 1000.0)
