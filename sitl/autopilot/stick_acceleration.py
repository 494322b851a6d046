"""PX4's horizontal stick model in POSCTL: sticks command an acceleration, a drag limits the speed.

PX4 v1.16's position mode by default (MPC_POS_MODE 4, "acceleration based": the flight task
ManualAcceleration and its StickAccelerationXY): the pitch/roll stick, after PX4's deadzone and
expo (MPC_HOLD_DZ, MPC_XY_MAN_EXPO), turned into the heading frame, asks for an acceleration of
up to MPC_ACC_HOR, reached with bounded jerk (MPC_JERK_MAX); a drag of MPC_ACC_HOR /
MPC_VEL_MANUAL per unit of velocity limits the speed to stick x MPC_VEL_MANUAL:

    a_cmd = s MPC_ACC_HOR - (MPC_ACC_HOR / MPC_VEL_MANUAL) v,   |da/dt| <= MPC_JERK_MAX,  dv/dt = a

With the sticks centred the drag doubles (PX4 boosts its braking), and below LOCK_SPEED_M_S
the vehicle holds the position it stopped at. Measured on PX4 v1.16 SIH: pitch stick 0.8 for
4 s from a hover moves 8.7-9.8 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LOCK_SPEED_M_S = 0.1
BRAKE_BOOST = 2.0


def expo_deadzone(x: float, expo: float, deadzone: float) -> float:
    """PX4's stick curve: the deadzone cut out and the rest rescaled to -1..1, then
    (1 - expo) x + expo x^3."""
    if abs(x) <= deadzone:
        return 0.0
    y = (x - math.copysign(deadzone, x)) / (1.0 - deadzone)
    return (1.0 - expo) * y + expo * y**3


@dataclass(frozen=True)
class StickMotion:
    """The velocity and acceleration setpoints the sticks have built up (north, east)."""

    velocity_ne: tuple[float, float] = (0.0, 0.0)
    acceleration_ne: tuple[float, float] = (0.0, 0.0)

    @property
    def stopped(self) -> bool:
        return math.hypot(*self.velocity_ne) < LOCK_SPEED_M_S


def step(motion: StickMotion, stick_ne: tuple[float, float], acc_hor: float, vel_manual: float,
         jerk_max: float, dt: float) -> StickMotion:
    """One control period: stick_ne the shaped stick (-1..1 per axis, north/east, its norm at
    most 1)."""
    released = stick_ne == (0.0, 0.0)
    drag = acc_hor / vel_manual * (BRAKE_BOOST if released else 1.0)
    (vn, ve), (an, ae) = motion.velocity_ne, motion.acceleration_ne
    wanted = (stick_ne[0] * acc_hor - drag * vn, stick_ne[1] * acc_hor - drag * ve)
    dn, de = wanted[0] - an, wanted[1] - ae
    change = math.hypot(dn, de)
    limit = jerk_max * dt
    if change > limit:
        dn, de = dn * limit / change, de * limit / change
    an, ae = an + dn, ae + de
    return StickMotion((vn + an * dt, ve + ae * dt), (an, ae))
