"""Typed topics of the companion, in the papers' z-up frames.

World frame ENU (x east, y north, z up; origin: the motion-capture origin),
body frame FLU (x forward, y left, z up). Times `t_s` are the vehicles' clock
in seconds (in the SITL: simulated time, common to all vehicles and the mocap).
Arrays are numpy float arrays; treat them as read-only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuSample:
    """HIGHRES_IMU: specific force and body rates, FLU."""

    t_s: float
    accel_flu_m_s2: np.ndarray
    gyro_flu_rad_s: np.ndarray


@dataclass(frozen=True)
class PoseMeasurement:
    """ATT_POS_MOCAP: a tracked body's pose in the world frame, at its capture time."""

    t_s: float
    sys_id: int  # the body's owner (vehicle sysid, or the payload's)
    part: int  # 0: the body itself; 1..: its parts (arm links)
    position_enu_m: np.ndarray
    q_enu_flu: np.ndarray
    position_var_m2: float | None  # from the message's covariance, when it has one
    attitude_var_rad2: float | None


@dataclass(frozen=True)
class VehicleStatus:
    """HEARTBEAT: arming, PX4 mode, system status."""

    armed: bool
    main_mode: int
    sub_mode: int
    system_status: int


@dataclass(frozen=True)
class Health:
    """SYS_STATUS: whether the autopilot reports its motors healthy (MOTOR_OUTPUTS present and
    enabled but not healthy: PX4's failure detector has found a motor failure)."""

    motors_ok: bool


@dataclass(frozen=True)
class LandedState:
    """EXTENDED_SYS_STATE.landed_state."""

    on_ground: bool
    in_air: bool  # flying, neither taking off nor landing


@dataclass(frozen=True)
class CommandAck:
    command: int
    accepted: bool
    temporarily_rejected: bool
    result_name: str  # MAV_RESULT_..., for the log


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float


@dataclass(frozen=True)
class StatusText:
    """STATUSTEXT; a long text comes in 50-byte chunks sharing a non-zero `chunk_id`."""

    severity: int
    text: str
    chunk_id: int = 0
    chunk_seq: int = 0

    @property
    def is_last_chunk(self) -> bool:
        return self.chunk_id == 0 or len(self.text) < 50


@dataclass(frozen=True)
class AutopilotPosition:
    """LOCAL_POSITION_NED: the autopilot's own estimate, in its local frame (converted to ENU)."""

    t_s: float
    position_enu_m: np.ndarray
    velocity_enu_m_s: np.ndarray


@dataclass(frozen=True)
class AutopilotOdometry:
    """ODOMETRY: the autopilot's own pose estimate in its local frame (ENU, FLU), with its variances
    when the message carries a covariance (None: unknown)."""

    t_s: float
    position_enu_m: np.ndarray
    q_enu_flu: np.ndarray
    position_var_m2: float | None
    attitude_var_rad2: float | None


@dataclass(frozen=True)
class Timesync:
    """TIMESYNC: an answer to our request (tc1 the vehicle's clock, ts1 ours echoed, ns), or a
    request of the vehicle's (tc1 = 0)."""

    tc1_ns: int
    ts1_ns: int


@dataclass(frozen=True)
class CableDirection:
    """DEBUG_VECT "CABLE<k>": cable k's unit vector from its attach point to the payload (FLU)."""

    t_s: float
    cable: int
    direction_flu: np.ndarray


@dataclass(frozen=True)
class JointAngles:
    """ACTUATOR_OUTPUT_STATUS of a vehicle with an arm: its joints' measured angles [rad]."""

    t_s: float
    angles_rad: np.ndarray


@dataclass(frozen=True)
class JointState:
    """DEBUG_FLOAT_ARRAY "JOINTS" of a cable-driven arm (paper 002): both sides of each joint."""

    t_s: float
    q_rad: np.ndarray  # link side (the joint encoders)
    q_dot_rad_s: np.ndarray
    theta_rad: np.ndarray  # motor side
    theta_dot_rad_s: np.ndarray
    tau_n_m: np.ndarray  # what the motors apply


@dataclass(frozen=True)
class WristWrench:
    """DEBUG_FLOAT_ARRAY "WRIST_FT": the wrist sensor's reading in the tool frame."""

    t_s: float
    force_n: np.ndarray
    torque_n_m: np.ndarray


@dataclass(frozen=True)
class AutopilotThrust:
    """ATTITUDE_TARGET's thrust: the normalised collective thrust the autopilot commands now."""

    thrust: float  # 0..1 of VEH_THR_MAX


@dataclass(frozen=True)
class AttitudeThrust:
    """The setpoint the controllers produce: attitude (FLU -> ENU) and normalised collective thrust."""

    q_enu_flu: np.ndarray
    thrust: float  # 0..1 of the vehicle's VEH_THR_MAX


Topic = (ImuSample | PoseMeasurement | VehicleStatus | Health | LandedState | CommandAck | ParamValue | StatusText
         | AutopilotPosition | AutopilotOdometry | Timesync)
