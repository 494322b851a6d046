"""The autopilot's parameters: PX4 names where PX4 has one, with default, range and unit.

Served over the MAVLink parameter protocol. Integers are INT32, sent with PX4's
bytewise encoding (the int32 bits copied into the float field). Setting a
parameter takes effect at the next control tick: the autopilot rebuilds its
gains from the table after every accepted set.

Ranges: PX4 publishes a range for each parameter but stores whatever a PARAM_SET sends
(measured: MPC_XY_VEL_MAX = 1e6 is stored and echoed). So do the PX4-named real parameters
here (`advisory` ranges): a value outside the range is stored and echoed, with a STATUSTEXT
warning, as long as it is finite and keeps the sign the range implies (a negative value of
a parameter whose range starts at 0 is refused). Integers (modes, actions, enumerations),
the thrust and tilt limits, and the parameters this SITL adds (VEH_*, FXT_*, SO3_*, BST_*,
MC_ATT_CTRL) keep hard ranges: outside them the old value is echoed with the reason.

Beside its own, the table holds the PX4 v1.16 parameters a ground station's setup pages read
(`px4_setup_params.tsv`: airframe, sensors, radio, flight modes, power, safety, tuning), with
PX4 SIH's types and values. They are served and stored, so that QGroundControl finds what it
looks for; this SITL acts on none of them (their doc says so).

Two deliberate differences from PX4, documented here and in the README:

* Rate-loop gains (MC_*RATE_P/I/D) and MC_RR_INT_LIM are inertia-normalised:
  the rate loop outputs an angular acceleration [rad/s^2] which the allocation
  multiplies by the inertia VEH_I*. PX4's gains output normalised actuator
  torque and must be retuned per airframe; ours carry over between vehicles.
* VEH_* is the autopilot's model of its airframe (what a custom firmware
  stores): mass, inertia, arm length, rotor coefficients, rotor speed range
  and VEH_THR_MAX, the collective thrust [N] that normalised thrust 1.0 means.
  Normalised thrust maps linearly to force (PX4 with THR_MDL_FAC = 1).
  Defaults come from the vehicle file; the truth physics never reads them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import cache
from pathlib import Path

from sitl.vehicle_model import VehicleModel


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values used here."""

    INT32 = 6
    REAL32 = 9


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    lo: float
    hi: float
    kind: ParamType = ParamType.REAL32
    unit: str = ""
    doc: str = ""

    @property
    def advisory(self) -> bool:
        """The range is PX4's advice, not enforced (see the module docstring)."""
        return self.kind == ParamType.REAL32 and not self.name.startswith(_HARD_RANGE_PREFIXES)


_HARD_RANGE_PREFIXES = ("VEH_", "FXT_", "SO3_", "BST_", "MPC_THR_", "MPC_TILTMAX", "MC_DTERM")


def _f(name, default, lo, hi, unit="", doc=""):
    return ParamSpec(name, float(default), float(lo), float(hi), ParamType.REAL32, unit, doc)


def _i(name, default, lo, hi, doc=""):
    return ParamSpec(name, int(default), int(lo), int(hi), ParamType.INT32, "", doc)


PX4_SETUP_PARAMS = Path(__file__).with_name("px4_setup_params.tsv")
INERT = "PX4 v1.16 parameter for ground stations: stored, not acted on by this SITL"
_INT32 = (-(2**31), 2**31 - 1)


@cache
def px4_setup_specs() -> tuple[ParamSpec, ...]:
    """PX4's parameters for ground stations (`px4_setup_params.tsv`), with no range of their own."""
    specs = []
    for line in PX4_SETUP_PARAMS.read_text().splitlines():
        if line and not line.startswith("#"):
            name, kind, value = line.split("\t")
            if int(kind) == ParamType.INT32:
                specs.append(_i(name, int(value), *_INT32, INERT))
            else:
                specs.append(_f(name, float(value), -math.inf, math.inf, "", INERT))
    return tuple(specs)


def default_specs(model: VehicleModel, sys_id: int) -> list[ParamSpec]:
    """Every parameter of one vehicle, defaults taken from its model; then PX4's parameters for
    ground stations that it does not define."""
    own = _own_specs(model, sys_id)
    names = {s.name for s in own}
    return own + [s for s in px4_setup_specs() if s.name not in names]


def _own_specs(model: VehicleModel, sys_id: int) -> list[ParamSpec]:
    Ixx, Iyy, Izz = model.inertia_kg_m2
    return [
        # identity
        _i("MAV_SYS_ID", sys_id, 1, 254, "MAVLink system id (read at start; changing it needs a restart)"),
        _i("MAV_TYPE", 2, 2, 2, "MAV_TYPE_QUADROTOR"),
        # commander
        _f("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s", "offboard setpoint loss timeout (simulated time)"),
        _i("COM_OBL_RC_ACT", 0, 0, 7, "offboard loss action: 0 position, 1 altitude, 2 manual, 3 return, "
           "4 land, 5 hold, 6 terminate, 7 disarm"),
        _f("COM_DISARM_LAND", 2.0, -1.0, 20.0, "s", "auto-disarm delay after landing (<= 0: off)"),
        _f("COM_DISARM_PRFLT", 10.0, -1.0, 20.0, "s", "auto-disarm if armed and not taken off (<= 0: off)"),
        _f("COM_RC_LOSS_T", 1.0, 0.0, 35.0, "s", "manual control (MANUAL_CONTROL) loss timeout"),
        _f("COM_FAIL_ACT_T", 5.0, 0.0, 25.0, "s", "a manual-control loss holds this long before NAV_RCL_ACT"),
        _i("NAV_RCL_ACT", 2, 0, 6, "manual control loss action: 0/1 hold, 2 return, 3 land, 5 terminate, 6 disarm"),
        # failure detector and battery failsafe (PX4 v1.16 names, defaults as PX4 SIH reports them;
        # FD_ACT_*: PX4's documented defaults)
        _i("FD_ACT_EN", 1, 0, 1, "motor failure detection from the ESCs' current (1: on)"),
        _f("FD_ACT_MOT_THR", 0.2, 0.0, 1.0, "", "a motor is checked above this normalised thrust command"),
        _f("FD_ACT_MOT_C2T", 2.0, 0.0, 100.0, "A", "ESC current expected at full thrust command: a motor drawing "
           "less than command x this is failing"),
        _i("FD_ACT_MOT_TOUT", 100, 10, 10000, "ms, for this long before it is declared failed"),
        _i("COM_ACT_FAIL_ACT", 0, 0, 4, "motor failure action: 0 warning only, 1 hold, 2 land, 3 return, 4 terminate"),
        _i("EKF2_NOAID_TOUT", 5000000, 500000, 10000000, "us without GNSS (or other aiding) before the local "
           "position is invalid"),
        _f("BAT_LOW_THR", 0.15, 0.12, 0.5, "", "low battery warning below this remaining charge"),
        _f("BAT_CRIT_THR", 0.07, 0.05, 0.5, "", "critical battery: COM_LOW_BAT_ACT"),
        _f("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "", "emergency battery: land"),
        _i("COM_LOW_BAT_ACT", 3, 0, 3, "battery failsafe: 0 warning, 2 land at critical, 3 return at critical and "
           "land at emergency"),
        _f("MIS_TAKEOFF_ALT", 2.5, 0.5, 80.0, "m", "takeoff altitude above home (the minimum of NAV_TAKEOFF)"),
        _f("NAV_ACC_RAD", 2.0, 0.05, 200.0, "m", "mission waypoint acceptance radius (PX4 SIH's; PX4's generic default 10)"),
        _f("NAV_MC_ALT_RAD", 0.8, 0.05, 200.0, "m", "mission waypoint altitude acceptance"),
        _f("RTL_RETURN_ALT", 30.0, 0.0, 150.0, "m", "AUTO.RTL climbs to this above home before returning"),
        # position control
        _f("MPC_THR_HOVER", model.hover_thrust, 0.1, 0.9, "", "normalised hover thrust"),
        _f("MPC_THR_MIN", 0.08, 0.02, 0.5, "", "minimum collective thrust in flight"),
        _f("MPC_THR_MAX", 1.0, 0.1, 1.0, "", "maximum collective thrust"),
        _f("MPC_XY_P", 0.95, 0.0, 5.0, "1/s"),
        _f("MPC_Z_P", 1.0, 0.0, 5.0, "1/s"),
        _f("MPC_XY_VEL_P_ACC", 1.8, 0.0, 10.0, "1/s"),
        _f("MPC_XY_VEL_I_ACC", 0.4, 0.0, 60.0, "1/s^2"),
        _f("MPC_XY_VEL_D_ACC", 0.2, 0.0, 2.0, ""),
        _f("MPC_Z_VEL_P_ACC", 4.0, 0.0, 15.0, "1/s"),
        _f("MPC_Z_VEL_I_ACC", 2.0, 0.0, 10.0, "1/s^2"),
        _f("MPC_Z_VEL_D_ACC", 0.0, 0.0, 2.0, ""),
        _f("MPC_XY_VEL_MAX", 12.0, 0.0, 20.0, "m/s"),
        _f("MPC_XY_CRUISE", 5.0, 0.5, 20.0, "m/s", "speed of automatic horizontal moves (mission, RTL)"),
        _f("MPC_ACC_HOR", 3.0, 2.0, 15.0, "m/s^2", "acceleration of automatic moves (mission legs, reposition)"),
        _f("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s"),
        _f("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s"),
        _f("MPC_TKO_SPEED", 1.5, 0.5, 5.0, "m/s"),
        _f("MPC_TKO_RAMP_T", 3.0, 0.0, 10.0, "s", "takeoff: the climb rate limit ramps up over this"),
        _f("COM_SPOOLUP_TIME", 1.0, 0.0, 5.0, "s", "rotors at idle after arming before a takeoff climbs"),
        _f("MPC_LAND_SPEED", 0.7, 0.2, 3.0, "m/s"),
        _f("MPC_LAND_CRWL", 0.3, 0.1, 1.0, "m/s", "landing speed below MPC_LAND_ALT3"),
        _f("MPC_Z_V_AUTO_DN", 1.5, 0.5, 4.0, "m/s", "descent speed of automatic modes (landing above MPC_LAND_ALT1)"),
        _f("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "m", "landing: below this the descent slows towards MPC_LAND_SPEED"),
        _f("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "m", "landing: below this at MPC_LAND_SPEED"),
        _f("MPC_LAND_ALT3", 1.0, 0.0, 122.0, "m", "below this height above home, land at MPC_LAND_CRWL"),
        _f("MPC_TILTMAX_AIR", 45.0, 20.0, 89.0, "deg"),
        _f("MPC_VEL_MANUAL", 10.0, 3.0, 20.0, "m/s", "horizontal speed at full stick"),
        _f("MPC_XY_MAN_EXPO", 0.6, 0.0, 1.0, "", "POSCTL stick expo"),
        _f("MPC_HOLD_DZ", 0.1, 0.0, 1.0, "", "POSCTL stick deadzone"),
        _f("MPC_JERK_MAX", 8.0, 0.5, 500.0, "m/s^3", "POSCTL: the sticks' acceleration changes at most this fast"),
        _f("MPC_MAN_Y_MAX", 150.0, 0.0, 400.0, "deg/s", "yaw rate at full stick"),
        # attitude control
        _f("MC_ROLL_P", 6.5, 0.0, 20.0, "1/s"),
        _f("MC_PITCH_P", 6.5, 0.0, 20.0, "1/s"),
        _f("MC_YAW_P", 2.8, 0.0, 10.0, "1/s"),
        _f("MC_YAW_WEIGHT", 0.4, 0.0, 1.0),
        _f("MC_ROLLRATE_MAX", 220.0, 0.0, 1800.0, "deg/s"),
        _f("MC_PITCHRATE_MAX", 220.0, 0.0, 1800.0, "deg/s"),
        _f("MC_YAWRATE_MAX", 200.0, 0.0, 1800.0, "deg/s"),
        # rate control (inertia-normalised, see module docstring)
        _f("MC_ROLLRATE_P", 18.0, 0.0, 200.0, "1/s"),
        _f("MC_ROLLRATE_I", 10.0, 0.0, 500.0, "1/s^2"),
        _f("MC_ROLLRATE_D", 0.3, 0.0, 5.0, ""),
        _f("MC_PITCHRATE_P", 18.0, 0.0, 200.0, "1/s"),
        _f("MC_PITCHRATE_I", 10.0, 0.0, 500.0, "1/s^2"),
        _f("MC_PITCHRATE_D", 0.3, 0.0, 5.0, ""),
        _f("MC_YAWRATE_P", 8.0, 0.0, 200.0, "1/s"),
        _f("MC_YAWRATE_I", 4.0, 0.0, 500.0, "1/s^2"),
        _f("MC_YAWRATE_D", 0.0, 0.0, 5.0, ""),
        _f("MC_RR_INT_LIM", 100.0, 0.0, 1000.0, "rad/s^2", "rate integrator limit (each axis)"),
        _f("MC_DTERM_CUTOFF", 30.0, 0.0, 1000.0, "Hz", "rate D-term low-pass (0: off)"),
        # attitude loop choice (a custom-firmware option): 0 PX4's attitude P + rate PID,
        # 1 paper 000's fixed-time law (eq. 33-35, sitl/autopilot/fixed_time_attitude.py),
        # 2 geometric SO(3) (Lee et al. 2010; paper 001's, sitl/autopilot/geometric_attitude.py)
        # 3 paper 003's backstepping with centre-of-gravity compensation (backstepping_attitude.py)
        _i("MC_ATT_CTRL", 0, 0, 3, "0 PX4 cascade, 1 paper 000 fixed-time (eq. 33-35), 2 geometric SO(3), "
                                     "3 paper 003 backstepping (eq. 19-28)"),
        _f("FXT_ATT_KP", 2.0, 0.0, 1000.0, "", "k_p of eq. 33-35 (inertia-normalised)"),
        _f("FXT_ATT_KD", 1.0, 0.0, 1000.0, "", "k_d of eq. 33-35 (inertia-normalised)"),
        _f("FXT_ATT_A1", 0.5, 0.05, 0.95, "", "alpha_1 (0 < a1 < 1; a2 = 2 a1 / (a1 + 1))"),
        _f("FXT_ATT_B1", 1.5, 1.05, 3.0, "", "beta_1 (b1 > 1; b2 = 2 b1 / (b1 + 1))"),
        _f("FXT_ATT_WN", 30.0, 1.0, 200.0, "rad/s", "command filter natural frequency"),
        _f("FXT_ATT_ZETA", 1.0, 0.3, 2.0, "", "command filter damping"),
        _f("FXT_ATT_ACC", 0.5, 0.05, 1.0, "", "command filter acceleration: share of the airframe's at hover"),
        _f("SO3_KR_X", 5.0, 0.0, 1000.0, "N m/rad", "geometric attitude K_R, roll (paper 001 §3)"),
        _f("SO3_KR_Y", 5.0, 0.0, 1000.0, "N m/rad", "geometric attitude K_R, pitch"),
        _f("SO3_KR_Z", 4.7, 0.0, 1000.0, "N m/rad", "geometric attitude K_R, yaw"),
        _f("SO3_KW_X", 0.6, 0.0, 100.0, "N m s/rad", "geometric attitude K_Omega, roll"),
        _f("SO3_KW_Y", 0.6, 0.0, 100.0, "N m s/rad", "geometric attitude K_Omega, pitch"),
        _f("SO3_KW_Z", 1.0, 0.0, 100.0, "N m s/rad", "geometric attitude K_Omega, yaw"),
        *(_f(f"BST_B{i}", 0.5, 0.0, 1000.0, "", f"paper 003 backstepping beta_{i} (§5.2: 0.5)") for i in range(1, 7)),
        _f("BST_FILT_WN", 10.0, 1.0, 200.0, "rad/s", "backstepping command filter (ERRATA: 10 rad/s, zeta 1)"),
        _i("BST_COMP", 1, 0, 2, "CoG compensation: 0 off, 1 through Q(s) (eq. 18), 2 unfiltered"),
        # the autopilot's airframe model
        _f("VEH_MASS", model.mass_kg, 0.01, 1000.0, "kg"),
        _f("VEH_IXX", Ixx, 1e-6, 100.0, "kg m^2"),
        _f("VEH_IYY", Iyy, 1e-6, 100.0, "kg m^2"),
        _f("VEH_IZZ", Izz, 1e-6, 100.0, "kg m^2"),
        _f("VEH_ARM_LEN", model.arm_length_m, 0.01, 5.0, "m"),
        _f("VEH_KF", model.thrust_coef_n_s2, 1e-10, 1e-2, "N s^2/rad^2", "b in f = b w^2"),
        _f("VEH_KM", model.torque_coef_n_m_s2, 1e-12, 1e-3, "N m s^2/rad^2", "k in g = k w^2"),
        _f("VEH_W_MIN", model.rotor_speed_min_rad_s, 0.0, 1e4, "rad/s", "idle rotor speed when armed"),
        _f("VEH_W_MAX", model.rotor_speed_max_rad_s, 1.0, 1e4, "rad/s"),
        _f("VEH_THR_MAX", model.max_thrust_n, 0.1, 1e5, "N", "collective thrust at normalised thrust 1"),
    ]


def outside_range(spec: ParamSpec, value: float) -> str | None:
    """A warning for a value stored outside its advisory range, or None."""
    if spec.lo <= value <= spec.hi:
        return None
    return f"{spec.name}={value:g} outside its range {spec.lo:g}..{spec.hi:g}: stored"


class Parameters:
    """An ordered parameter table (PX4 sorts by name) with range-checked setting."""

    def __init__(self, specs: list[ParamSpec]):
        self._specs = {s.name: s for s in sorted(specs, key=lambda s: s.name)}
        self.names: tuple[str, ...] = tuple(self._specs)
        self._values = {s.name: s.default for s in self._specs.values()}
        self.version = 0  # bumps on every change, so dependants rebuild

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def spec(self, name: str) -> ParamSpec | None:
        return self._specs.get(name)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: float) -> str | None:
        """Set a parameter; returns None on success or the reason it was refused (an advisory
        range is only checked by `outside_range`)."""
        spec = self._specs.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        if not math.isfinite(value):
            return f"{name}: value is not finite"
        if spec.kind == ParamType.INT32:
            if value != int(value):
                return f"{name}: integer parameter"
            value = int(value)
        if spec.advisory:
            if spec.lo >= 0.0 > value:
                return f"{name}={value:g}: must not be negative"
        elif not spec.lo <= value <= spec.hi:
            return f"{name}={value:g} outside {spec.lo:g}..{spec.hi:g}"
        if self._values[name] != value:
            self._values[name] = value
            self.version += 1
        return None
