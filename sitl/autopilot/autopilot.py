"""One vehicle's autopilot: commander (arming, modes, failsafes) and the control cascade.

Behaves as PX4 does towards MAVLink clients (README, "What each vehicle does"):

* Every mode switch is ACCEPTED, as PX4 v1.16 does (measured): on the ground and
  disarmed the heartbeat shows the mode asked for; a mode that cannot run now (a stick
  mode without MANUAL_CONTROL, AUTO.MISSION without a mission, OFFBOARD without a
  setpoint stream) is not entered in the air (the vehicle keeps its mode, and a
  STATUSTEXT says why) and is not armable: arming is refused (TEMPORARILY_REJECTED plus
  a STATUSTEXT reason) there, in AUTO.LAND/AUTO.RTL and until the estimator is ready;
  the heartbeat's system_status is then UNINIT instead of STANDBY. Disarming in the
  air needs the force flag.
* Stick modes fly MANUAL_CONTROL: POSCTL as PX4's acceleration-based sticks
  (`stick_acceleration`: MPC_ACC_HOR, drag to MPC_VEL_MANUAL, MPC_JERK_MAX), holding its
  position once stopped with the sticks centred; climb rate from the throttle, yaw rate
  MPC_MAN_Y_MAX. The others fly the sticks as velocity (MPC_VEL_MANUAL) holding (ALTCTL, and STABILIZED, ACRO, MANUAL, which PX4 flies as tilt,
  rates or direct thrust) only their altitude. When the sticks stop for COM_RC_LOSS_T:
  Hold (AUTO.LOITER) for COM_FAIL_ACT_T, then NAV_RCL_ACT (PX4's default: Return).
* OFFBOARD is entered only while setpoints stream at >= 2 Hz, i.e. the last
  one is at most 0.5 s old (simulated time; PX4 likewise accepts the switch
  right after the first setpoint, which MAVSDK's Offboard.start() relies on);
  when none arrives for COM_OF_LOSS_T the COM_OBL_RC_ACT failsafe takes over
  and is announced.
* AUTO.MISSION flies the uploaded mission (`sitl.autopilot.mission`); DO_REPOSITION
  moves the hold point of AUTO.LOITER, DO_CHANGE_SPEED the speed of automatic moves.
* After landing the vehicle disarms itself after COM_DISARM_LAND; if it was
  armed and never took off, after COM_DISARM_PRFLT.

Control cascade as PX4 structures it: position controller (takeoff, hold,
land, RTL, offboard position/velocity) -> attitude P -> rate PID -> allocation; with
MC_ATT_CTRL = 1 paper 000's fixed-time attitude law, with 2 the geometric SO(3) law
(paper 001's), replaces attitude P and rate PID for every attitude setpoint (a body-rate
setpoint still goes to the rate PID). The cascade's loops are compiled and run for the whole
fleet at once (`sitl.autopilot.cascade`): a tick is `begin_tick` (the commander, which
chooses what the loops track) and, after the fleet's bank has run, `finish_tick`.
Pure: all inputs (time, estimate, commands) are explicit; no clocks, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot import modes, stick_acceleration
from sitl.autopilot.allocation import AirframeModel, allocate
from sitl.autopilot.attitude_control import AttitudeGains, RateGains, torque_from_acceleration
from sitl.autopilot.attitude_laws import NO_TORQUE, AttitudeControl, AttitudeInputs, attitude_laws
from sitl.autopilot.cascade import CascadeBank, CascadeRow
from sitl.autopilot.fixed_time_attitude import FixedTimeAttitudeGains
from sitl.autopilot.backstepping_attitude import BacksteppingGains
from sitl.autopilot.geometric_attitude import GeometricAttitudeGains
from sitl.autopilot.inputs import Estimate, ManualControl, OffboardAttitude, OffboardPosition
from sitl.autopilot.mission import MissionItem, MissionRun, Step
from sitl.autopilot.trajectory import StraightMove
from sitl.autopilot.land_detector import LandDetector
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.params import Parameters
from sitl.autopilot.position_control import GRAVITY_M_S2, PositionGains, PositionSetpoint
from sitl.rotation import IDENTITY, Quat, Vec3, yaw_of

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED

SEV_INFO = mavlink.MAV_SEVERITY_INFO
SEV_WARNING = mavlink.MAV_SEVERITY_WARNING
SEV_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL

#: A setpoint stream counts as alive ("at least 2 Hz") while its last setpoint is this recent.
OFFBOARD_SIGNAL_WINDOW_S = 0.5
#: AUTO.TAKEOFF is over this close to its altitude (then AUTO.LOITER holds the takeoff altitude).
TAKEOFF_ACCEPT_M = 0.3
RTL_ARRIVED_M = 0.5
STICK_DEADZONE = 0.05

#: NAV_RCL_ACT: what follows the Hold of a manual-control loss
_RC_LOSS_ACTIONS = {
    0: ("Hold", modes.AUTO_LOITER),
    1: ("Hold", modes.AUTO_LOITER),
    2: ("Return", modes.AUTO_RTL),
    3: ("Land", modes.AUTO_LAND),
    5: ("Terminate", None),
    6: ("Disarm", None),
}
_LOSS_ACTIONS = {
    0: ("Position", modes.POSCTL),
    1: ("Altitude", modes.ALTCTL),
    2: ("Hold (no RC for Manual)", modes.AUTO_LOITER),
    3: ("Return", modes.AUTO_RTL),
    4: ("Land", modes.AUTO_LAND),
    5: ("Hold", modes.AUTO_LOITER),
    6: ("Terminate", None),
    7: ("Disarm", None),
}

#: COM_ACT_FAIL_ACT (a motor failure) and the battery failsafe's actions: (label, mode; None: terminate)
_MOTOR_FAILURE_ACTIONS = {1: ("Hold", modes.AUTO_LOITER), 2: ("Land", modes.AUTO_LAND), 3: ("Return", modes.AUTO_RTL),
                          4: ("Terminate", None)}
BATTERY_OK, BATTERY_LOW, BATTERY_CRITICAL, BATTERY_EMERGENCY = 0, 1, 2, 3


@dataclass(frozen=True)
class CommandOutcome:
    """The MAV_RESULT of a command and, when refused, the reason for a STATUSTEXT."""

    result: int
    reason: str | None = None


@dataclass(frozen=True)
class AttitudeTarget:
    """What the inner loops are tracking (for ATTITUDE_TARGET telemetry)."""

    q: Quat
    body_rates_rad_s: Vec3
    thrust: float


class Autopilot:
    def __init__(self, params: Parameters, control_dt_s: float, preflight_s: float, t_us: int = 0,
                 cascade: CascadeRow | None = None):
        """cascade: this autopilot's row of its fleet's compiled cascade (`Fleet`: one bank for
        every vehicle); alone, a bank of its own."""
        self.params = params
        self.dt = control_dt_s
        self.preflight_s = preflight_s
        self.t_us = t_us
        self.armed = False
        self.terminated = False
        self.mode: FlightMode = modes.AUTO_LOITER
        self.failsafe = False
        self.land = LandDetector()
        self.messages: list[tuple[int, str]] = []  # STATUSTEXT queue (severity, text)
        self.attitude_target = AttitudeTarget(IDENTITY, (0.0, 0.0, 0.0), 0.0)
        self.motor_outputs: tuple[float, ...] | None = None  # rotor speed commands / VEH_W_MAX; None disarmed
        self.position_target: PositionSetpoint | None = None
        self.cascade = cascade if cascade is not None else CascadeBank(1).row(0)
        self._laws = attitude_laws(control_dt_s)  # all but PX4's, which the cascade runs
        self._law = None  # this period's (None: PX4's, in the cascade)
        self._integrate = False  # this period's: in the air, the rate integrators may grow
        self._bst_ctrl = self._laws[AttitudeControl.BACKSTEPPING].ctrl  # its compensation, for telemetry
        self._params_version = -1
        self._est: Estimate | None = None
        self._hold: PositionSetpoint | None = None  # target of the current automatic mode
        self._takeoff_z: float | None = None
        self._rtl_land = False  # AUTO.RTL has arrived above home and descends
        self._rtl_climb = False  # AUTO.RTL climbs to RTL_RETURN_ALT before it flies home
        self._in_air_since_arming = False
        self._landed_since_us: int | None = None
        self._offboard_sp: OffboardAttitude | OffboardPosition | None = None
        self._offboard_thrust = 0.0
        self._yaw_hold: float | None = None  # heading held while offboard setpoints ignore yaw
        self._last_sp_us: int | None = None  # arrival time of the last valid setpoint
        self._sticks: ManualControl | None = None
        self._sticks_us: int | None = None  # arrival time of the last MANUAL_CONTROL
        self._stick_motion = stick_acceleration.StickMotion()  # POSCTL's stick-built velocity
        self.mission: tuple[MissionItem, ...] = ()
        self.mission_seq = 0  # the current item (MISSION_CURRENT)
        self._run: MissionRun | None = None
        self._mission_done_said = False
        self._mission_land = False  # a NAV_LAND item is descending
        self._descend = False  # a failsafe into a stick mode without sticks: PX4 lands where it is
        self._rc_loss_action_us: int | None = None  # when manual control loss's Hold turns to NAV_RCL_ACT
        self.reached: list[int] = []  # mission items reached, for MISSION_ITEM_REACHED
        self._speed_m_s: float | None = None  # DO_CHANGE_SPEED for automatic moves
        self._move: StraightMove | None = None  # a mission leg or a reposition under way
        self._move_us = 0  # when it began
        self._takeoff_alt_m: float | None = None  # asked for by NAV_TAKEOFF (None: MIS_TAKEOFF_ALT)
        # when the takeoff ramp began: once per takeoff from the ground, as PX4's TakeoffHandling
        # (a NAV_TAKEOFF sent again meanwhile does not restart it); None: no ramp
        self._ramp_us: int | None = None
        self._armed_us = 0
        # power inputs, given each period by the simulation (`power_status`)
        self.battery_remaining = 1.0
        self.esc_current_a: tuple[float, ...] | None = None
        self.battery_level = BATTERY_OK  # the highest reached (PX4's warning only rises)
        self.motor_failed: tuple[int, ...] = ()  # motors the failure detector declared failed (latched)
        self._motor_low_since_us: dict[int, int] = {}
        self.gnss_fix = True
        self._gnss_lost_us: int | None = None  # when the fix went (None: it has one)
        self._position_lost_said = False
        self._rebuild_gains()

    # ------------------------------------------------------------------ status
    @property
    def ready(self) -> bool:
        """Estimator converged and health checks passed (armable)."""
        return self.t_us >= self.preflight_s * 1e6 and not self.terminated

    @property
    def system_status(self) -> int:
        if self.terminated:
            return mavlink.MAV_STATE_FLIGHT_TERMINATION
        if not self.ready:
            return mavlink.MAV_STATE_BOOT
        if self.failsafe:
            return mavlink.MAV_STATE_CRITICAL
        if self.armed:
            return mavlink.MAV_STATE_ACTIVE
        return mavlink.MAV_STATE_STANDBY if self._arming_refusal() is None else mavlink.MAV_STATE_UNINIT

    @property
    def landed_state(self) -> int:
        if self.land.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.mode == modes.AUTO_TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self._descending():
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    @property
    def yaw_rad(self) -> float:
        """Current estimated heading (0 before the first estimate)."""
        return yaw_of(self._est.q) if self._est is not None else 0.0

    @property
    def offboard_attitude(self) -> bool:
        """In OFFBOARD, a live setpoint stream controls the attitude (PX4's base_mode STABILIZE)."""
        return self.offboard_signal() and not (isinstance(self._offboard_sp, OffboardAttitude)
                                               and self._offboard_sp.q is None)

    def stick_input(self) -> bool:
        """MANUAL_CONTROL has arrived within COM_RC_LOSS_T (simulated time)."""
        return self._sticks_us is not None and self.t_us - self._sticks_us <= self.params["COM_RC_LOSS_T"] * 1e6

    def offboard_signal(self) -> bool:
        """Setpoints are streaming at >= 2 Hz (simulated time)."""
        return self._last_sp_us is not None and self.t_us - self._last_sp_us <= OFFBOARD_SIGNAL_WINDOW_S * 1e6

    def _say(self, severity: int, text: str) -> None:
        self.messages.append((severity, text))

    # ---------------------------------------------------------------- commands
    def arm(self, force: bool = False) -> CommandOutcome:
        if self.armed:
            return CommandOutcome(ACCEPTED)
        reason = None if force else self._arming_refusal()
        if reason is not None:
            self._say(SEV_CRITICAL, f"Arming denied: {reason}")
            return CommandOutcome(TEMPORARILY_REJECTED, reason)
        self.armed = True
        self._armed_us = self.t_us
        self._ramp_us = None
        self._in_air_since_arming = not self.land.landed
        self._landed_since_us = None
        self.cascade.reset_position()
        self.cascade.reset_rates()
        if self.mode == modes.AUTO_TAKEOFF:
            self._start_takeoff(self._takeoff_alt_m, announce=False)
        elif self.mode == modes.AUTO_MISSION:
            self._enter(modes.AUTO_MISSION)
        elif self.mode in (modes.AUTO_LOITER, *modes.STICK_MODES):
            self._hold_here()
        self.params.set("COM_FLIGHT_UUID", self.params["COM_FLIGHT_UUID"] + 1)  # PX4 counts its flights
        self._say(SEV_INFO, "Armed by external command")
        return CommandOutcome(ACCEPTED)

    def _arming_refusal(self) -> str | None:
        if self.terminated:
            return "flight terminated, reboot required"
        if self.motor_failed:
            return "motor failure detected"
        if self.battery_level >= BATTERY_CRITICAL:
            return "battery level critical"
        if not self.position_valid and self.mode not in modes.STICK_MODES:
            return "no local position"
        if not self.ready:
            return "system not ready (estimator initialising)"
        if self.mode in (modes.AUTO_LAND, modes.AUTO_RTL):
            return f"not possible in {self.mode.name}"
        return self._unavailable(self.mode)

    def _unavailable(self, mode: FlightMode) -> str | None:
        """Why `mode` cannot run now, or None."""
        if mode in modes.STICK_MODES and not self.stick_input():
            return "no manual control input"
        if mode == modes.AUTO_MISSION and not self.mission:
            return "no valid mission"
        if mode == modes.OFFBOARD and not self.offboard_signal():
            return "no offboard setpoints"
        return None

    def disarm(self, force: bool = False) -> CommandOutcome:
        if not self.armed:
            return CommandOutcome(ACCEPTED)
        if not self.land.landed and not force:
            self._say(SEV_CRITICAL, "Disarming denied: not landed")
            return CommandOutcome(TEMPORARILY_REJECTED, "not landed")
        self._disarm("Disarmed by external command")
        return CommandOutcome(ACCEPTED)

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.cascade.reset_position()
        self.cascade.reset_rates()
        self._say(SEV_INFO, text)

    def set_mode(self, mode: FlightMode) -> CommandOutcome:
        """ACCEPTED whatever the mode, as PX4: see the module docstring for what follows."""
        if mode == modes.AUTO_READY or (mode == self.mode and not self.failsafe):
            return CommandOutcome(ACCEPTED)
        reason = self._unavailable(mode) if self.armed else None
        if reason is not None:
            self._say(SEV_CRITICAL, f"Switching to {mode.name} is currently not possible: {reason}")
            return CommandOutcome(ACCEPTED, reason)
        self._enter(mode)
        return CommandOutcome(ACCEPTED)

    def takeoff(self, altitude_above_home_m: float | None) -> CommandOutcome:
        """NAV_TAKEOFF as PX4: AUTO.TAKEOFF (which an arm then flies); the altitude is at least
        MIS_TAKEOFF_ALT above home (NaN: MIS_TAKEOFF_ALT), and never below where it is."""
        if self.mode != modes.AUTO_TAKEOFF or self.failsafe:
            self._enter(modes.AUTO_TAKEOFF, takeoff_alt_m=altitude_above_home_m)
        elif self.armed:
            self._start_takeoff(altitude_above_home_m)
        return CommandOutcome(ACCEPTED)

    def reposition(self, position_ned_m: tuple[float | None, float | None, float | None],
                   yaw_rad: float | None, speed_m_s: float | None) -> CommandOutcome:
        """DO_REPOSITION: hold at a new point (None: where it is on that axis) in AUTO.LOITER."""
        est = self._est
        if not self.armed or est is None or self.land.landed:
            self._say(SEV_CRITICAL, "Reposition denied: not flying")
            return CommandOutcome(TEMPORARILY_REJECTED, "not flying")
        here = est.position_ned_m
        target = tuple(h if p is None else p for p, h in zip(position_ned_m, here))
        self._enter(modes.AUTO_LOITER)
        if speed_m_s is not None:
            self._speed_m_s = speed_m_s
        self._move_to(target, yaw_of(est.q) if yaw_rad is None else yaw_rad)
        return CommandOutcome(ACCEPTED)

    def change_speed(self, speed_m_s: float | None) -> CommandOutcome:
        """DO_CHANGE_SPEED (ground speed) for automatic moves: mission, RTL, reposition; None:
        back to MPC_XY_CRUISE."""
        self._speed_m_s = speed_m_s
        return CommandOutcome(ACCEPTED)

    def load_mission(self, items: tuple[MissionItem, ...]) -> None:
        """A newly uploaded (or cleared) mission; flying one restarts from its first item."""
        self.mission = items
        self.mission_seq = 0
        self._run = None
        if self.mode == modes.AUTO_MISSION and self.armed:
            self._enter(modes.AUTO_LOITER)

    def set_mission_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            return False
        self.mission_seq = seq
        if self._run is not None:
            self._run.set_current(seq)
        return True

    def manual_control(self, sticks: ManualControl) -> None:
        self._sticks = sticks
        self._sticks_us = self.t_us

    def land_now(self) -> CommandOutcome:
        return self.set_mode(modes.AUTO_LAND)

    def return_to_launch(self) -> CommandOutcome:
        return self.set_mode(modes.AUTO_RTL)

    def _enter(self, mode: FlightMode, takeoff_alt_m: float | None = None) -> None:
        self.mode = mode
        self._rc_loss_action_us = None
        self._stick_motion = stick_acceleration.StickMotion()
        self.failsafe = False
        self._mission_land = False
        self._move = None
        self._descend = False
        if mode == modes.AUTO_TAKEOFF:
            self._takeoff_alt_m = takeoff_alt_m
            if self.armed:
                self._start_takeoff(takeoff_alt_m)
        elif mode == modes.AUTO_MISSION:
            self._hold_here()
            self._run = MissionRun(self.mission, self.mission_seq)
            self._mission_done_said = False
            if self.mission:
                self._say(SEV_INFO, "Executing Mission")
            if self.armed and self.land.landed:
                self._start_mission_on_ground()
        elif mode == modes.OFFBOARD:
            self.cascade.reset_position()
            self._yaw_hold = None
        else:
            self._hold_here()
        if mode == modes.AUTO_RTL and self._hold is not None:
            # PX4: climb to RTL_RETURN_ALT where it is, fly home at that altitude, descend there
            self._rtl_land = False
            self._rtl_climb = True
            x, y, z = self._hold.position_ned
            self._hold = PositionSetpoint((x, y, min(z, -self.params["RTL_RETURN_ALT"])), None, None, self._hold.yaw)

    def _hold_here(self) -> None:
        est = self._est
        if est is None:
            self._hold = None
            return
        x, y, z = est.position_ned_m
        self._hold = PositionSetpoint((x, y, z), None, None, yaw_of(est.q))

    def _start_takeoff(self, altitude_above_home_m: float | None, announce: bool = True) -> None:
        """PX4's order (measured on v1.16 with MAVProxy's `takeoff 2.5`, i.e. 2.5 m AMSL): an
        altitude below the vehicle is "already higher" and the vehicle stays; one between the
        vehicle and MIS_TAKEOFF_ALT is raised to MIS_TAKEOFF_ALT; none (NaN) means MIS_TAKEOFF_ALT."""
        minimum = self.params["MIS_TAKEOFF_ALT"]
        est = self._est
        z_now = est.position_ned_m[2] if est is not None else 0.0
        say = self._say if announce else (lambda severity, text: None)  # an arm in AUTO.TAKEOFF: quiet, as PX4
        if altitude_above_home_m is None:
            say(SEV_INFO, f"Using default takeoff altitude: {minimum:.2f} m")
            z = -minimum
        elif -altitude_above_home_m > z_now:
            say(SEV_CRITICAL, "Already higher than takeoff altitude")
            z = z_now
        elif altitude_above_home_m < minimum - 0.1:
            say(SEV_CRITICAL, f"Using minimum takeoff altitude: {minimum:.2f} m")
            z = -minimum
        else:
            z = -max(altitude_above_home_m, minimum)
        if est is not None:
            x, y, _ = est.position_ned_m
            self._hold = PositionSetpoint((x, y, min(z, z_now)), None, None, yaw_of(est.q))
        self._takeoff_z = min(z, z_now)
        if self._ramp_us is None and self.land.landed:
            self._ramp_us = self.t_us

    def _start_mission_on_ground(self) -> None:
        here = self._est.position_ned_m if self._est is not None else (0.0, 0.0, 0.0)
        self._run.start_on_ground(here, self.params["MIS_TAKEOFF_ALT"], 0.0)

    # --------------------------------------------------------------- setpoints
    def offboard_setpoint(self, sp: OffboardAttitude | OffboardPosition) -> None:
        """A validated setpoint arrived (any mode: it is proof of life for OFFBOARD)."""
        self._last_sp_us = self.t_us
        self._offboard_sp = sp
        if isinstance(sp, OffboardAttitude) and sp.thrust is not None:
            self._offboard_thrust = sp.thrust

    # -------------------------------------------------------------------- tick
    def tick(self, est: Estimate) -> tuple[float, float, float, float]:
        """One control period: returns the rotor speed commands [rad/s] (this autopilot's
        cascade row run alone; a fleet runs `begin_tick`, its bank, then `finish_tick`)."""
        w = self.begin_tick(est)
        if w is None:
            self.cascade.bank.run()
            w = self.finish_tick()
        return w

    def begin_tick(self, est: Estimate) -> tuple[float, float, float, float] | None:
        """The commander's part of a control period: the rotor speed commands if the loops do
        not run (disarmed, idle on the ground), else None with this period's request in the
        cascade row, for `finish_tick` once the bank has run. A command handled in between (a
        fleet's bank runs with the period's physics unless lockstep ran this row at the answer)
        acts from the next period, as when the whole tick ran at once, except that a loop reset
        it causes (arming, OFFBOARD's entry, a disarm) already applies to this period's run."""
        self.t_us = est.t_us
        self._est = est
        if self.params.version != self._params_version:
            self._rebuild_gains()
        if self._hold is None:
            self._hold_here()
        self._check_offboard_loss()
        self._check_motors()
        self._check_battery()
        self._check_position()
        thrust_prev = self.attitude_target.thrust
        landed = self.land.update(est.t_us, -est.position_ned_m[2], est.velocity_ned_m_s, thrust_prev, self._pos_g.hover_thrust)
        if not landed:
            self._in_air_since_arming = self._in_air_since_arming or self.armed
        self._auto_disarm(landed)
        self._advance_automatic_modes(est, landed)
        self.motor_outputs = None
        if not self.armed or self.terminated:
            self._reset_loops()
            self.attitude_target = AttitudeTarget(est.q, (0.0, 0.0, 0.0), 0.0)
            return (0.0, 0.0, 0.0, 0.0)

        climbing = (self.mode == modes.AUTO_TAKEOFF and self._takeoff_z is not None
                    and self._takeoff_z < est.position_ned_m[2] - TAKEOFF_ACCEPT_M)
        idle = landed and not (self.mode == modes.OFFBOARD or climbing
                               or (self.mode == modes.AUTO_MISSION and not self._mission_land))
        if idle:
            # armed on the ground outside OFFBOARD/TAKEOFF: rotors at idle, loops reset
            self._reset_loops()
            self.attitude_target = AttitudeTarget(est.q, (0.0, 0.0, 0.0), 0.0)
            w_idle = allocate(0.0, (0.0, 0.0, 0.0), self._airframe).w_cmd
            self.motor_outputs = tuple(w / self._airframe.w_max for w in w_idle)
            return w_idle

        self._request_cascade(est, integrate=not landed)
        return None

    def finish_tick(self) -> tuple[float, float, float, float]:
        """The rest of the period `begin_tick` began, once the cascade bank has run: the rotor
        speed commands, PX4's law's from the cascade or another law's run here."""
        q_sp, thrust, rates_sp, w_cmd = self.cascade.result()
        if self._law is not None:
            est = self._est
            alpha, extra = self._law.update(AttitudeInputs(est.q, est.rates_frd_rad_s, q_sp, rates_sp,
                                                           thrust * self.params["VEH_THR_MAX"], est.t_us,
                                                           self._integrate, self.cascade.limited))
            torque = torque_from_acceleration(alpha, est.rates_frd_rad_s, self._rate_g.inertia)
            if extra is not NO_TORQUE:
                torque = tuple(t + c for t, c in zip(torque, extra))
            out = allocate(thrust, torque, self._airframe)
            self.cascade.limited = out.limited
            w_cmd = out.w_cmd
        self.attitude_target = AttitudeTarget(q_sp, rates_sp, thrust)
        w_max = self._airframe.w_max
        self.motor_outputs = (w_cmd[0] / w_max, w_cmd[1] / w_max, w_cmd[2] / w_max, w_cmd[3] / w_max)
        return w_cmd

    def _hover_angular_acceleration(self) -> Vec3:
        """What the airframe model (VEH_*) can give about each body axis at hover thrust [rad/s^2]:
        the largest rotor-speed-squared change that keeps every rotor in range."""
        P = self.params
        b, k, d = P["VEH_KF"], P["VEH_KM"], P["VEH_ARM_LEN"]
        hover = P["VEH_MASS"] * GRAVITY_M_S2 / (4.0 * b)
        room = max(0.0, min(P["VEH_W_MAX"] ** 2 - hover, hover - P["VEH_W_MIN"] ** 2))
        return (2.0 * d * b * room / P["VEH_IXX"], 2.0 * d * b * room / P["VEH_IYY"], 4.0 * k * room / P["VEH_IZZ"])

    def _reset_loops(self) -> None:
        self.cascade.reset_position()
        self.cascade.reset_rates()
        for law in self._laws.values():
            law.reset()

    @property
    def compensation_nm(self) -> tuple[float, float, float, float]:
        """MC_ATT_CTRL = 3's CoG compensation, roll and pitch: before Q(s), then as applied [N m]."""
        raw, applied = self._bst_ctrl.compensation_raw_nm, self._bst_ctrl.compensation_nm
        return raw[0], raw[1], applied[0], applied[1]

    def set_cog(self, r_G_frd_m, t_us: int) -> None:
        """The system's centre of gravity in the body frame, from the companion (MC_ATT_CTRL = 3)."""
        self._bst_ctrl.set_cog(tuple(r_G_frd_m), t_us)

    def _request_cascade(self, est: Estimate, integrate: bool) -> None:
        """What the cascade tracks this period in the current mode, and with which law."""
        sp = self._offboard_sp if self.mode == modes.OFFBOARD else None
        self._integrate = integrate
        if isinstance(sp, OffboardAttitude) and sp.q is None:  # body rates: PX4's rate loop whatever MC_ATT_CTRL
            self._law = None
            rates = tuple(0.0 if r is None else r for r in sp.body_rates_rad_s)
            self.cascade.rates(est, rates, self._offboard_thrust, integrate)
            return
        self._law = self._chosen_law
        if isinstance(sp, OffboardAttitude):
            yaw_ff = sp.body_rates_rad_s[2] if sp.body_rates_rad_s[2] is not None else 0.0
            self.cascade.attitude(est, sp.q, yaw_ff, self._offboard_thrust, integrate, self._law is None)
        else:
            sp = self._position_setpoint(est, sp)
            self.position_target = sp
            self.cascade.position(est, sp, self._position_gains(), integrate, self._law is None)

    def _position_setpoint(self, est: Estimate, sp: OffboardPosition | None) -> PositionSetpoint:
        if isinstance(sp, OffboardPosition):
            # yaw ignored: follow the yaw rate if given, else hold the heading it had (as PX4)
            if sp.yaw_rad is not None or sp.yawspeed_rad_s is not None:
                self._yaw_hold = None
                yaw = sp.yaw_rad if sp.yaw_rad is not None else yaw_of(est.q)
            else:
                if self._yaw_hold is None:
                    self._yaw_hold = yaw_of(est.q)
                yaw = self._yaw_hold
            return PositionSetpoint(
                sp.position_ned_m, sp.velocity_ned_m_s, sp.acceleration_ned_m_s2, yaw, sp.yawspeed_rad_s or 0.0
            )
        hold = self._hold
        if self._descending():
            x, y, _ = hold.position_ned
            # a failsafe's Descend (no sticks for the stick mode): PX4 sinks at MPC_LAND_SPEED throughout
            speed = self.params["MPC_LAND_SPEED"] if self._descend else self._land_speed(est)
            return PositionSetpoint((x, y, None), (0.0, 0.0, speed), None, hold.yaw)
        if self.mode in modes.STICK_MODES and self._sticks is not None:
            return self._stick_velocity(est, hold, hold_xy=self.mode == modes.POSCTL)
        if self._move is not None and self.mode in (modes.AUTO_MISSION, modes.AUTO_LOITER, modes.AUTO_RTL):
            pos, vel = self._move.setpoint((self.t_us - self._move_us) * 1e-6)
            return PositionSetpoint(pos, vel, None, hold.yaw)
        return hold

    def _stick_velocity(self, est: Estimate, hold: PositionSetpoint, hold_xy: bool) -> PositionSetpoint:
        """Sticks are velocity (MPC_VEL_MANUAL, MPC_Z_VEL_MAX_UP/DN) in the heading frame and yaw
        rate (MPC_MAN_Y_MAX); released, the vehicle holds its altitude and (POSCTL, `hold_xy`)
        where it is, else brakes to a stop and drifts."""
        s, P = self._sticks or ManualControl(0.0, 0.0, 0.5, 0.0), self.params
        x, y, z = hold.position_ned
        yaw = hold.yaw
        fwd, right = _deadzone(s.x), _deadzone(s.y)
        climb = _deadzone(2.0 * s.z - 1.0)
        vel = [0.0, 0.0, 0.0]
        acc = None
        c, sn = math.cos(yaw), math.sin(yaw)
        if hold_xy:  # POSCTL: PX4's acceleration-based sticks (sitl/autopilot/stick_acceleration.py)
            fwd, right = (stick_acceleration.expo_deadzone(v, P["MPC_XY_MAN_EXPO"], P["MPC_HOLD_DZ"]) for v in (s.x, s.y))
            norm = max(1.0, math.hypot(fwd, right))
            stick_ne = ((c * fwd - sn * right) / norm, (sn * fwd + c * right) / norm)
            self._stick_motion = stick_acceleration.step(self._stick_motion, stick_ne, P["MPC_ACC_HOR"],
                                                         P["MPC_VEL_MANUAL"], P["MPC_JERK_MAX"], self.dt)
            if stick_ne != (0.0, 0.0) or not self._stick_motion.stopped:
                vel[0], vel[1] = self._stick_motion.velocity_ne
                acc = (*self._stick_motion.acceleration_ne, 0.0)
                x = y = None
            else:
                self._stick_motion = stick_acceleration.StickMotion()
        else:
            v = P["MPC_VEL_MANUAL"]
            vel[0], vel[1] = v * (c * fwd - sn * right), v * (sn * fwd + c * right)
            x = y = None
        if climb:
            vel[2] = -climb * (P["MPC_Z_VEL_MAX_UP"] if climb > 0 else P["MPC_Z_VEL_MAX_DN"])
            z = None
        yaw_rate = _deadzone(s.r) * math.radians(P["MPC_MAN_Y_MAX"])
        yaw = yaw + yaw_rate * self.dt
        e = est.position_ned_m
        self._hold = PositionSetpoint((e[0] if x is None else x, e[1] if y is None else y, e[2] if z is None else z),
                                      None, None, yaw)
        return PositionSetpoint((x, y, z), tuple(vel), acc, yaw, yaw_rate)

    def _position_gains(self) -> PositionGains:
        """The position loops' gains and limits in the current mode."""
        if self.mode == modes.AUTO_TAKEOFF:
            return self._takeoff_ramp()
        if self.mode in (modes.AUTO_RTL, modes.AUTO_MISSION, modes.AUTO_LOITER):
            return self._cruise_g if self._speed_m_s is None else replace(self._cruise_g, vel_max_xy=self._speed_m_s)
        return self._pos_g

    # ------------------------------------------------------ automatic behaviour
    def _advance_automatic_modes(self, est: Estimate, landed: bool) -> None:
        if self.mode == modes.AUTO_TAKEOFF and self.armed and self._takeoff_z is not None and not landed:
            if abs(est.position_ned_m[2] - self._takeoff_z) < TAKEOFF_ACCEPT_M:
                self._say(SEV_INFO, "Takeoff complete, holding")
                self.mode = modes.AUTO_LOITER  # keeps the takeoff target as hold point
                self._takeoff_z = None
                self._ramp_us = None
        elif self.mode == modes.AUTO_RTL and self.armed and not self._rtl_land:
            x, y, z = est.position_ned_m
            z_return = self._hold.position_ned[2]
            if self._rtl_climb:
                if abs(z - z_return) < self.params["NAV_MC_ALT_RAD"]:
                    self._rtl_climb = False
                    self._move_to((0.0, 0.0, z_return), self._hold.yaw)
            elif math.hypot(x, y) < RTL_ARRIVED_M:
                self._rtl_land = True
                self._move = None
                self._hold = PositionSetpoint((0.0, 0.0, z), None, None, self._hold.yaw)
        elif self.mode == modes.AUTO_MISSION and self.armed and self._run is not None and not (
                landed and self._mission_land):
            self._fly_mission(est)
        if (self.mode in modes.STICK_MODES and self.armed and self._sticks_us is not None
                and not self.stick_input() and not self._descend):
            delay_s = self.params["COM_FAIL_ACT_T"]
            self._say(SEV_CRITICAL, f"Failsafe activated: entering Hold for {delay_s:g} seconds")
            self._enter(modes.AUTO_LOITER)
            self.failsafe = True
            self._rc_loss_action_us = self.t_us + int(delay_s * 1e6)
        if self._rc_loss_action_us is not None and self.t_us >= self._rc_loss_action_us:
            self._rc_loss_action_us = None
            self._manual_control_loss_action()

    def _manual_control_loss_action(self) -> None:
        """PX4's NAV_RCL_ACT, COM_FAIL_ACT_T after the manual-control loss's Hold began (if the
        vehicle is still holding in that failsafe)."""
        action = int(self.params["NAV_RCL_ACT"])
        label, mode = _RC_LOSS_ACTIONS.get(action, ("Hold", modes.AUTO_LOITER))
        if mode == modes.AUTO_LOITER:
            return
        self._say(SEV_CRITICAL, f"Failsafe activated: manual control lost, action: {label}")
        if mode is not None:
            self._enter(mode)
        elif action == 5:
            self.terminated = True
        else:
            self._disarm("Disarmed by failsafe")
        self.failsafe = True

    def _fly_mission(self, est: Estimate) -> None:
        run = self._run
        under_way = self._move is not None and (self.t_us - self._move_us) * 1e-6 < self._move.duration_s()
        target = run.step(est.t_us, est.position_ned_m, yaw_of(est.q), self.params["NAV_ACC_RAD"],
                          self.params["NAV_MC_ALT_RAD"], under_way)
        self.reached += run.take_reached()
        self.mission_seq = run.current
        if run.speed_m_s is not None:
            self._speed_m_s = run.speed_m_s
        if target.step == Step.DONE and not self._mission_done_said:
            self._say(SEV_INFO, "Mission finished, loitering")
            self._mission_done_said = True
        if target.step == Step.RETURN:
            self._enter(modes.AUTO_RTL)
        elif target.step == Step.GO:
            self._move_to(target.position_ned_m, self._hold.yaw if target.yaw_rad is None else target.yaw_rad)
        elif target.step == Step.LAND:
            self._move = None
            self._hold = PositionSetpoint(target.position_ned_m, None, None,
                                          self._hold.yaw if target.yaw_rad is None else target.yaw_rad)
            self._mission_land = True

    def _move_to(self, goal_ned_m, yaw: float) -> None:
        """Hold `goal_ned_m`, reached along a straight line (`sitl.autopilot.trajectory`)."""
        goal = tuple(goal_ned_m)
        if self._move is None or self._move.goal_ned_m != goal:
            here = self._est.position_ned_m
            speed = self._speed_m_s if self._speed_m_s is not None else self.params["MPC_XY_CRUISE"]
            self._move = StraightMove(tuple(here), goal, max(speed, 0.1), self.params["MPC_ACC_HOR"])
            self._move_us = self.t_us
        self._hold = PositionSetpoint(goal, None, None, yaw)

    def _takeoff_ramp(self) -> PositionGains:
        """PX4's takeoff (its TakeoffHandling): no thrust for COM_SPOOLUP_TIME after arming,
        then the upward velocity limit ramps over MPC_TKO_RAMP_T from -g / MPC_Z_VEL_P_ACC (a
        descent whose velocity error asks for zero thrust) to MPC_TKO_SPEED, with the thrust
        floor at zero until the ramp is done ("allow ramping from zero thrust on takeoff"). The
        ramp starts where the thrust vector is zero, so its tilt assumes gravity alone there."""
        P = self.params
        if self._ramp_us is None:
            return self._takeoff_g
        spooled_us = self._armed_us + int(P["COM_SPOOLUP_TIME"] * 1e6)
        t = (self.t_us - max(self._ramp_us, spooled_us)) * 1e-6
        ramp = P["MPC_TKO_RAMP_T"]
        share = 1.0 if ramp <= 0.0 else min(1.0, max(0.0, t / ramp))
        if share >= 1.0:
            return self._takeoff_g
        vz_init = -GRAVITY_M_S2 / max(P["MPC_Z_VEL_P_ACC"], 0.01)
        return replace(self._takeoff_g, vel_max_up=vz_init + share * (P["MPC_TKO_SPEED"] - vz_init), thrust_min=0.0,
                       decouple_tilt=True)

    def _land_speed(self, est: Estimate) -> float:
        """PX4's landing speeds by height above home: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, down to
        MPC_LAND_SPEED at MPC_LAND_ALT2 (linearly), MPC_LAND_CRWL below MPC_LAND_ALT3 (PX4 with
        a distance sensor, as PX4 SIH has)."""
        P = self.params
        h = -est.position_ned_m[2]
        if h < P["MPC_LAND_ALT3"]:
            return P["MPC_LAND_CRWL"]
        alt1, alt2 = P["MPC_LAND_ALT1"], P["MPC_LAND_ALT2"]
        if h <= alt2 or alt1 <= alt2:
            return P["MPC_LAND_SPEED"] if h <= alt2 else P["MPC_Z_V_AUTO_DN"]
        share = min(1.0, (h - alt2) / (alt1 - alt2))
        return P["MPC_LAND_SPEED"] + share * (P["MPC_Z_V_AUTO_DN"] - P["MPC_LAND_SPEED"])

    def _descending(self) -> bool:
        """AUTO.LAND, AUTO.RTL above home, or a mission's NAV_LAND: descending at MPC_LAND_SPEED."""
        return (self.mode == modes.AUTO_LAND or self._descend or (self.mode == modes.AUTO_RTL and self._rtl_land)
                or (self.mode == modes.AUTO_MISSION and self._mission_land))

    def _check_offboard_loss(self) -> None:
        if self.mode != modes.OFFBOARD or self._last_sp_us is None:
            return
        if self.t_us - self._last_sp_us <= self.params["COM_OF_LOSS_T"] * 1e6:
            return
        action = int(self.params["COM_OBL_RC_ACT"])
        label, mode = _LOSS_ACTIONS[action]
        self._say(SEV_CRITICAL, f"Failsafe activated: offboard signal lost, action: {label}")
        if mode is not None:
            self._enter(mode)
            # PX4 v1.16 without RC: the heartbeat shows the stick mode, the vehicle descends and lands
            self._descend = mode in modes.STICK_MODES and not self.stick_input()
        elif action == 6:
            self.terminated = True
            self.mode = modes.AUTO_LOITER
        else:
            self._disarm("Disarmed by failsafe")
            self.mode = modes.AUTO_LOITER
        self.failsafe = True

    def power_status(self, battery_remaining: float, esc_current_a: tuple[float, ...]) -> None:
        """The battery's remaining charge (0..1) and each ESC's current [A], measured over the
        period just stepped: the battery failsafe's and the failure detector's inputs."""
        self.battery_remaining, self.esc_current_a = battery_remaining, esc_current_a

    def gnss_status(self, fix: bool) -> None:
        """Whether the receiver has a fix this period (the estimator's aiding)."""
        if fix:
            self._gnss_lost_us, self._position_lost_said = None, False
        elif self._gnss_lost_us is None:
            self._gnss_lost_us = self.t_us
        self.gnss_fix = fix

    @property
    def position_valid(self) -> bool:
        """PX4's EKF2: the local position stays valid, dead-reckoned, for EKF2_NOAID_TOUT without aiding."""
        return self._gnss_lost_us is None or self.t_us - self._gnss_lost_us < self.params["EKF2_NOAID_TOUT"]

    def _needs_position(self) -> bool:
        """The mode flies on the local position (PX4's mode requirements): the automatic modes,
        POSCTL, and OFFBOARD on position or velocity setpoints (not on attitude ones)."""
        if self.mode == modes.OFFBOARD:
            return isinstance(self._offboard_sp, OffboardPosition)
        return self.mode == modes.POSCTL or self.mode.name.startswith("AUTO.")

    def _check_position(self) -> None:
        """A local position gone invalid in a mode that needs it: PX4's Descend (land where it is,
        sinking at MPC_LAND_SPEED)."""
        if self.position_valid or self._position_lost_said or not self.armed or self.land.landed:
            return
        if self._needs_position() and not self._descend:
            self._position_lost_said = True
            self._failsafe("no local position", "Descend", modes.AUTO_LAND)
            self._descend = True

    def _check_motors(self) -> None:
        """PX4's actuator failure check (FailureDetector, FD_ACT_*): a motor commanded above
        FD_ACT_MOT_THR (normalised thrust: the rotor speed command's fraction, squared) whose ESC
        draws less than command x FD_ACT_MOT_C2T for FD_ACT_MOT_TOUT has failed; then
        COM_ACT_FAIL_ACT (PX4's default: a warning only)."""
        if not self.armed or not self.params["FD_ACT_EN"] or self.motor_outputs is None or self.esc_current_a is None:
            self._motor_low_since_us.clear()
            return
        threshold, c2t = self.params["FD_ACT_MOT_THR"], self.params["FD_ACT_MOT_C2T"]
        low = self._motor_low_since_us
        for k, (u, current) in enumerate(zip(self.motor_outputs, self.esc_current_a)):
            command = u * u
            if command > threshold and current < command * c2t and k not in self.motor_failed:
                since = low.setdefault(k, self.t_us)
                if self.t_us - since >= self.params["FD_ACT_MOT_TOUT"] * 1000:
                    self._motor_failure(k)
            elif low:
                low.pop(k, None)

    def _motor_failure(self, k: int) -> None:
        self.motor_failed += (k,)
        self._say(SEV_CRITICAL, f"Motor failure detected: motor {k + 1}")
        action = _MOTOR_FAILURE_ACTIONS.get(int(self.params["COM_ACT_FAIL_ACT"]))
        if action is not None:
            self._failsafe("motor failure", *action)

    def _check_battery(self) -> None:
        """PX4's battery failsafe: a warning below BAT_LOW_THR; below BAT_CRIT_THR COM_LOW_BAT_ACT
        (2: land, 3: return), below BAT_EMERGEN_THR land (2, 3); the level only rises."""
        r, P = self.battery_remaining, self.params
        level = (BATTERY_EMERGENCY if r < P["BAT_EMERGEN_THR"] else BATTERY_CRITICAL if r < P["BAT_CRIT_THR"]
                 else BATTERY_LOW if r < P["BAT_LOW_THR"] else BATTERY_OK)
        if level <= self.battery_level:
            return
        self.battery_level = level
        name = {BATTERY_LOW: "Low", BATTERY_CRITICAL: "Critical", BATTERY_EMERGENCY: "Emergency"}[level]
        action = int(P["COM_LOW_BAT_ACT"])
        if not self.armed or level == BATTERY_LOW or action == 0:
            self._say(SEV_WARNING if level == BATTERY_LOW else SEV_CRITICAL, f"{name} battery level!")
            return
        if level == BATTERY_CRITICAL and action == 3:
            self._failsafe("critical battery", "Return", modes.AUTO_RTL)
        elif self.mode != modes.AUTO_LAND:
            self._failsafe(f"{name.lower()} battery", "Land", modes.AUTO_LAND)

    def _failsafe(self, why: str, label: str, mode: FlightMode | None) -> None:
        """A failsafe of the commander's: announced, then the mode (None: flight termination)."""
        self._say(SEV_CRITICAL, f"Failsafe activated: {why}, action: {label}")
        if mode is None:
            self.terminated = True
        else:
            self._enter(mode)
        self.failsafe = True

    def _auto_disarm(self, landed: bool) -> None:
        if not self.armed:
            return
        if not landed:
            self._landed_since_us = None
            return
        if self._landed_since_us is None:
            self._landed_since_us = self.t_us
        if self._in_air_since_arming:
            delay = self.params["COM_DISARM_LAND"]
            text = "Disarmed by landing"
        else:
            delay = self.params["COM_DISARM_PRFLT"]
            text = "Disarmed by auto preflight disarming"
        if delay > 0.0 and self.t_us - self._landed_since_us >= delay * 1e6:
            self._disarm(text)
            if self.mode in (modes.AUTO_LAND, modes.AUTO_RTL, modes.AUTO_MISSION):
                self._enter(modes.AUTO_LOITER)

    # ------------------------------------------------------------------- gains
    def _rebuild_gains(self) -> None:
        P = self.params
        self._params_version = P.version
        self._chosen_law = self._laws.get(AttitudeControl(P["MC_ATT_CTRL"]))  # None: PX4's, in the cascade
        self._att_g = AttitudeGains(
            p=(P["MC_ROLL_P"], P["MC_PITCH_P"], P["MC_YAW_P"]),
            yaw_weight=P["MC_YAW_WEIGHT"],
            rate_max=tuple(math.radians(P[n]) for n in ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")),
        )
        self._laws[AttitudeControl.FIXED_TIME].gains = FixedTimeAttitudeGains(
            kp=P["FXT_ATT_KP"], kd=P["FXT_ATT_KD"], alpha1=P["FXT_ATT_A1"], beta1=P["FXT_ATT_B1"],
            filter_wn_rad_s=P["FXT_ATT_WN"], filter_zeta=P["FXT_ATT_ZETA"],
            filter_acc_max=tuple(P["FXT_ATT_ACC"] * a for a in self._hover_angular_acceleration()),
            filter_rate_max=tuple(math.radians(P[n]) for n in ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")),
        )
        self._laws[AttitudeControl.BACKSTEPPING].gains = BacksteppingGains(
            beta=tuple(P[f"BST_B{i}"] for i in range(1, 7)), filter_wn_rad_s=P["BST_FILT_WN"],
            compensation=int(P["BST_COMP"]), inertia=(P["VEH_IXX"], P["VEH_IYY"], P["VEH_IZZ"]),
        )
        self._laws[AttitudeControl.GEOMETRIC].gains = GeometricAttitudeGains(
            k_R=(P["SO3_KR_X"], P["SO3_KR_Y"], P["SO3_KR_Z"]),
            k_Omega=(P["SO3_KW_X"], P["SO3_KW_Y"], P["SO3_KW_Z"]),
            inertia=(P["VEH_IXX"], P["VEH_IYY"], P["VEH_IZZ"]),
        )
        self._rate_g = RateGains(
            p=(P["MC_ROLLRATE_P"], P["MC_PITCHRATE_P"], P["MC_YAWRATE_P"]),
            i=(P["MC_ROLLRATE_I"], P["MC_PITCHRATE_I"], P["MC_YAWRATE_I"]),
            d=(P["MC_ROLLRATE_D"], P["MC_PITCHRATE_D"], P["MC_YAWRATE_D"]),
            int_lim=P["MC_RR_INT_LIM"],
            dterm_cutoff_hz=P["MC_DTERM_CUTOFF"],
            inertia=(P["VEH_IXX"], P["VEH_IYY"], P["VEH_IZZ"]),
        )
        self._pos_g = PositionGains(
            pos_p=(P["MPC_XY_P"], P["MPC_XY_P"], P["MPC_Z_P"]),
            vel_p=(P["MPC_XY_VEL_P_ACC"], P["MPC_XY_VEL_P_ACC"], P["MPC_Z_VEL_P_ACC"]),
            vel_i=(P["MPC_XY_VEL_I_ACC"], P["MPC_XY_VEL_I_ACC"], P["MPC_Z_VEL_I_ACC"]),
            vel_d=(P["MPC_XY_VEL_D_ACC"], P["MPC_XY_VEL_D_ACC"], P["MPC_Z_VEL_D_ACC"]),
            vel_max_xy=P["MPC_XY_VEL_MAX"],
            vel_max_up=P["MPC_Z_VEL_MAX_UP"],
            vel_max_down=P["MPC_Z_VEL_MAX_DN"],
            hover_thrust=P["MPC_THR_HOVER"],
            thrust_min=P["MPC_THR_MIN"],
            thrust_max=P["MPC_THR_MAX"],
            tilt_max_rad=math.radians(P["MPC_TILTMAX_AIR"]),
        )
        self._takeoff_g = replace(self._pos_g, vel_max_up=P["MPC_TKO_SPEED"])
        self._cruise_g = replace(self._pos_g, vel_max_xy=P["MPC_XY_CRUISE"])
        self._airframe = AirframeModel(
            b=P["VEH_KF"], k=P["VEH_KM"], d=P["VEH_ARM_LEN"],
            w_min=P["VEH_W_MIN"], w_max=P["VEH_W_MAX"], thrust_max_n=P["VEH_THR_MAX"],
        )
        self.cascade.set_gains(self._att_g, self._rate_g, self._airframe, self.dt)


def _deadzone(v: float) -> float:
    return 0.0 if abs(v) < STICK_DEADZONE else v
