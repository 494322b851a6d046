"""Typed inputs of the autopilot, produced by the MAVLink receiver after validation.

Frames: local NED (origin at the vehicle's start point, as PX4's EKF origin),
body FRD. Every value here has already been checked finite and in range.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.rotation import Quat, Vec3


@dataclass(frozen=True)
class Estimate:
    """The autopilot's state estimate (local NED / body FRD)."""

    t_us: int
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    q: Quat  # body FRD -> NED
    rates_frd_rad_s: Vec3


@dataclass(frozen=True)
class OffboardAttitude:
    """SET_ATTITUDE_TARGET: attitude + thrust, or body rates + thrust.

    q None means the attitude is ignored (rate control); body_rates entries are
    None where the type_mask ignores them; thrust None keeps the last thrust.
    """

    q: Quat | None
    body_rates_rad_s: tuple[float | None, float | None, float | None]
    thrust: float | None  # normalised 0..1


@dataclass(frozen=True)
class OffboardPosition:
    """SET_POSITION_TARGET_LOCAL_NED, already rotated into local NED.

    A None entry (or a whole None vector) is not controlled.
    """

    position_ned_m: tuple[float | None, float | None, float | None] | None
    velocity_ned_m_s: Vec3 | None
    acceleration_ned_m_s2: Vec3 | None
    yaw_rad: float | None
    yawspeed_rad_s: float | None


@dataclass(frozen=True)
class ManualControl:
    """MANUAL_CONTROL sticks, normalised: x pitch (forward +), y roll (right +), r yaw (right +)
    in -1..1; z throttle 0..1 (0.5 is the centre: hold altitude in ALTCTL and POSCTL)."""

    x: float
    y: float
    z: float
    r: float
