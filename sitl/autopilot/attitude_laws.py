"""The attitude laws the autopilot can fly, chosen by MC_ATT_CTRL, behind one interface.

Each law turns the attitude setpoint (or, for PX4's cascade, the body-rate setpoint) into a
body angular acceleration; the autopilot turns that into torque (tau = I alpha + omega x I
omega) and adds what the law adds after the inertia (paper 003's CoG compensation). A
body-rate setpoint in OFFBOARD is always flown by PX4's rate loop. PX4's own law (attitude P,
rate PID) is compiled into the fleet's cascade (`sitl.autopilot.cascade`); these are the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol

from sitl.autopilot.backstepping_attitude import BacksteppingAttitude, BacksteppingGains
from sitl.autopilot.fixed_time_attitude import FixedTimeAttitude, FixedTimeAttitudeGains
from sitl.autopilot.geometric_attitude import GeometricAttitudeGains, geometric_attitude
from sitl.rotation import Quat, Vec3

NO_TORQUE: Vec3 = (0.0, 0.0, 0.0)


class AttitudeControl(IntEnum):
    """MC_ATT_CTRL"""

    PX4 = 0  # PX4's cascade: P on the attitude error, then the PID rate loop
    FIXED_TIME = 1  # paper 000 eq. 33-35
    GEOMETRIC = 2  # paper 001 §3: the geometric SO(3) law
    BACKSTEPPING = 3  # paper 003 eq. 19-28, with the centre-of-gravity compensation


@dataclass(frozen=True)
class AttitudeInputs:
    """One control period's inputs, in the estimate's NED/FRD."""

    q: Quat
    rates_frd_rad_s: Vec3
    q_sp: Quat
    rates_sp_frd_rad_s: Vec3  # PX4's attitude P loop's output (or the OFFBOARD body rates)
    thrust_n: float
    t_us: int
    integrate: bool  # in the air: the rate loop's integrators may grow
    limited: tuple[bool, bool, bool]  # axes the allocation saturated last period


class AttitudeLaw(Protocol):
    def reset(self) -> None: ...

    def update(self, x: AttitudeInputs) -> tuple[Vec3, Vec3]:
        """(body angular acceleration [rad/s^2], torque added after the inertia [N m])."""


class FixedTimeLaw:
    def __init__(self, dt_s: float):
        self.dt = dt_s
        self.ctrl = FixedTimeAttitude()
        self.gains: FixedTimeAttitudeGains | None = None

    def reset(self) -> None:
        self.ctrl.reset()

    def update(self, x: AttitudeInputs) -> tuple[Vec3, Vec3]:
        return self.ctrl.update(x.q, x.rates_frd_rad_s, x.q_sp, self.gains, self.dt), NO_TORQUE


class GeometricLaw:
    def __init__(self, dt_s: float):
        self.gains: GeometricAttitudeGains | None = None

    def reset(self) -> None:
        """No state."""

    def update(self, x: AttitudeInputs) -> tuple[Vec3, Vec3]:
        return geometric_attitude(x.q, x.rates_frd_rad_s, x.q_sp, self.gains), NO_TORQUE


class BacksteppingLaw:
    def __init__(self, dt_s: float):
        self.ctrl = BacksteppingAttitude(dt_s)
        self.gains: BacksteppingGains | None = None

    def reset(self) -> None:
        self.ctrl.reset()

    def update(self, x: AttitudeInputs) -> tuple[Vec3, Vec3]:
        return self.ctrl.update(x.q, x.rates_frd_rad_s, x.q_sp, x.thrust_n, x.t_us, self.gains)


def attitude_laws(dt_s: float) -> dict[AttitudeControl, AttitudeLaw]:
    """The laws other than PX4's cascade (`sitl.autopilot.cascade` runs PX4's rate loop)."""
    return {AttitudeControl.FIXED_TIME: FixedTimeLaw(dt_s),
            AttitudeControl.GEOMETRIC: GeometricLaw(dt_s), AttitudeControl.BACKSTEPPING: BacksteppingLaw(dt_s)}
