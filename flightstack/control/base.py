"""The uniform controller interface and the types it exchanges (ENU world, FLU body).

A controller is `reset(thrust_n)` plus `update(t_s, estimate, reference) -> AttitudeThrust`;
every controller of the project (PID, fixed-time sliding mode, backstepping, ...)
implements it, and one conformance test runs them all through the same checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from flightstack.estimation.eskf import StateEstimate
from flightstack.topics import AttitudeThrust

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Reference:
    """Desired position, velocity, acceleration (ENU) and heading at one instant."""

    position_enu_m: np.ndarray
    velocity_enu_m_s: np.ndarray
    acceleration_enu_m_s2: np.ndarray
    yaw_rad: float  # ENU heading: 0 = east, pi/2 = north


@dataclass(frozen=True)
class VehicleParameters:
    """What a controller needs of its vehicle, read from the autopilot's parameters."""

    mass_kg: float  # VEH_MASS
    thrust_max_n: float  # VEH_THR_MAX: the collective thrust of normalised thrust 1
    hover_thrust: float  # MPC_THR_HOVER


class Controller(Protocol):
    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        """Forget the past. thrust_enu_n: the thrust vector the vehicle flies with at the
        hand-over (ATTITUDE_TARGET's collective thrust along the body's z axis); the integral
        starts with what carries its difference from the weight (a load on a cable, also its
        horizontal pull), so the first command matches it."""

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust: ...
