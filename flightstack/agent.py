"""One vehicle as the companion sees it: its topics, estimator, controller and flight script.

The flight is a script (a generator) that the node advances once per received
telemetry period; every wait in it is measured on the vehicle's own clock (the
stamps of its telemetry), so the same telemetry gives the same decisions, in
real time as in lockstep. The script: wait for the heartbeat, set the streams
the companion needs, read MPC_THR_HOVER and the airframe model it is not given
([companion.vehicle]; else VEH_MASS, VEH_THR_MAX), wait for the first pose (motion
capture, or the autopilot's ODOMETRY: [companion.estimator] source), set
MIS_TAKEOFF_ALT, arm, take off, stream setpoints, switch to OFFBOARD, fly the
mission (started by the node), land, wait for the disarm. A vehicle found already
flying (a restarted companion) is taken over: held where it is, then flown on.
The agent knows no mission: it asks the `Mission` for its controller, the autopilot
settings it needs, the reference at each control step and the messages it sends, and
hands it every topic (`flightstack.missions.base`).
Refused commands are reported with their MAV_RESULT; TEMPORARILY_REJECTED is
retried, DENIED (or too many timeouts: commands are resent with back-off) fails the vehicle,
and the others fly on, unless the mission is coupled (a tethered payload): then its vehicles
take off and climb only together (phases preflight, armed) and one vehicle's failure stops
the mission for all (`abort`: hold, then land; docs/faults.md).
"""

from __future__ import annotations

import math
import traceback
from dataclasses import replace
from enum import Enum
from typing import Callable, Iterator

import numpy as np

from flightstack.config import CompanionConfig
from flightstack.control import Controller
from flightstack.control.base import Reference, VehicleParameters
from flightstack.estimation.eskf import Eskf, StateEstimate
from flightstack.geometry import heading, rotation
from flightstack.link import encode
from flightstack.missions import Mission
from flightstack.topics import (
    AttitudeThrust,
    AutopilotOdometry,
    AutopilotPosition,
    AutopilotThrust,
    CommandAck,
    Health,
    ImuSample,
    LandedState,
    ParamValue,
    PoseMeasurement,
    StatusText,
    VehicleStatus,
)

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
#: the airframe model's parameters in this project's SITL, read when [companion.vehicle] leaves them out
MODEL_PARAMS = {"mass_kg": "VEH_MASS", "max_thrust_n": "VEH_THR_MAX"}


OFFBOARD_LOSS_HOLD = 5  # COM_OBL_RC_ACT: Hold
ABORT_HOLD_S = 2.0  # a stopped mission: how long the vehicles hold before they land
FLEET_ARM_S = 60.0  # a coupled fleet: how long the armed wait for the others to arm
TAKEOFF_S = 30.0  # from NAV_TAKEOFF to the takeoff altitude
#: How long a mode switch may take to show in the heartbeat (1 Hz): through a link that loses a
#: fifth of its datagrams, three heartbeats in a row go missing one time in 125, six one in 15 625
MODE_SHOWN_S = 6.0


class Phase(Enum):
    CONNECT = "connect"
    CONFIGURE = "configure"
    PREFLIGHT = "preflight"  # configured, on the ground: a coupled fleet waits here to take off together
    ARMED = "armed"  # ... and here, armed, until every vehicle of it is
    TAKEOFF = "takeoff"
    OFFBOARD = "offboard"
    READY = "ready"  # in OFFBOARD, holding, waiting for the fleet
    MISSION = "mission"
    LAND = "land"
    ABORT = "abort"  # the fleet's mission stopped (another vehicle's fault): holding, then landing
    DONE = "done"
    FAILSAFE = "failsafe"  # the autopilot left OFFBOARD on its own: its failsafe flies the vehicle
    FAILED = "failed"


class VehicleFailed(Exception):
    pass


class Agent:
    def __init__(self, index: int, cfg: CompanionConfig, mission: Mission, send: Callable[[object], bool],
                 log: Callable[[str], None]):
        self.index = index
        self.cfg = cfg
        self.mission = mission
        self._send = send
        self.log = log
        self.sys_id: int | None = None
        self.status: VehicleStatus | None = None
        self.landed: LandedState | None = None
        self.autopilot_position: AutopilotPosition | None = None
        self.autopilot_thrust: AutopilotThrust | None = None
        self.tracked: Reference | None = None  # the reference of the last control step
        self.params: dict[str, float] = {}
        self.vehicle: VehicleParameters | None = None
        self.estimator = Eskf(cfg.companion.estimator, imu_period_s=1.0 / cfg.companion.imu_rate_hz)
        self._from_autopilot = cfg.companion.estimator.source == "autopilot"
        self._origin_enu_m = np.array(cfg.origins_enu_m[index] if cfg.origins_enu_m else (0.0, 0.0, 0.0))
        self.controller: Controller | None = None
        self.phase = Phase.CONNECT
        self.now = -1.0  # this vehicle's clock: its newest telemetry stamp [s]
        self._moved_unheard = False  # the script last moved before the vehicle's first HEARTBEAT
        self.answered_ms = -1
        self.last_heard_s = 0.0  # fleet clock when anything last came from the vehicle
        self.mission_started = False  # the node started the mission for this vehicle
        self.hold: Reference | None = None  # the reference while not flying the mission
        self.active = False  # the controller drives the vehicle (setpoints matter)
        self.cleared_for_takeoff = False  # set by the node (a coupled fleet takes off together) ...
        self.cleared_to_climb = False  # ... once every vehicle is armed
        self.aborted = ""  # why the mission was stopped for this vehicle (its fault, or another's)
        self.fault = ""  # what is wrong with this vehicle (a motor failure its autopilot reports, lost poses)
        self.last_pose_s = 0.0  # when its last motion-capture pose came (its clock)
        self.taken_over = False  # found flying (a restarted companion): the mission resumes
        self._first_hold_enu_m: np.ndarray | None = None  # where a vehicle found in OFFBOARD is held
        self.setpoint = AttitudeThrust(LEVEL, 0.0)
        self._next_control_s = 0.0
        self._next_heartbeat_s = 0.0
        self._acks: list[CommandAck] = []
        self._heard = False  # something arrived from the vehicle since the last advance()
        self._text_chunks: dict[int, str] = {}
        self._estimate: tuple[float | None, StateEstimate] | None = None  # STATUSTEXT chunks by id, until the last one
        self._script = self._fly()
        self.failure = ""

    # ----------------------------------------------------------------- inputs
    def on_topic(self, topic) -> None:
        self._heard = True
        if isinstance(topic, ImuSample):
            self.estimator.predict(topic)
        elif isinstance(topic, VehicleStatus):
            self.status = topic
        elif isinstance(topic, LandedState):
            self.landed = topic
        elif isinstance(topic, Health):
            if not topic.motors_ok and not self.fault:
                self.fault = f"sysid {self.sys_id}: the autopilot reports a motor failure"
                self.abort(self.fault)
        elif isinstance(topic, CommandAck):
            self._acks.append(topic)
        elif isinstance(topic, ParamValue):
            self.params[topic.name] = topic.value
        elif isinstance(topic, AutopilotPosition):
            self.autopilot_position = topic
        elif isinstance(topic, AutopilotThrust):
            self.autopilot_thrust = topic
        elif isinstance(topic, AutopilotOdometry) and self._from_autopilot:
            self.estimator.update(self._odometry_pose(topic))
        elif isinstance(topic, StatusText):
            text = self._text_chunks.pop(topic.chunk_id, "") + topic.text if topic.chunk_id else topic.text
            if topic.is_last_chunk:
                self.log(f"says: {text}")
            else:
                self._text_chunks[topic.chunk_id] = text
        self.mission.on_topic(self.index, topic, self.estimate)

    def on_pose(self, pose: PoseMeasurement) -> None:
        """A motion-capture pose of this vehicle (ignored when the autopilot's estimate is the source)."""
        if not self._from_autopilot:
            self.estimator.update(pose)
            self.last_pose_s = self.now

    def _check_poses(self) -> None:
        """Flown on motion capture, a vehicle whose poses stop for pose_timeout_s is flown on its IMU
        alone: it is handed to its autopilot, which lands it on its own estimate, and the vehicle is
        at fault (a coupled fleet stops: `Companion`)."""
        silent_s = self.now - self.last_pose_s
        if (self._from_autopilot or self.fault or silent_s <= self.cfg.companion.pose_timeout_s
                or self.phase not in (Phase.OFFBOARD, Phase.READY, Phase.MISSION, Phase.ABORT)):
            return
        self.fault = f"sysid {self.sys_id}: no motion-capture pose for {silent_s:.1f} s"
        self.aborted = self.fault
        self.log(f"{self.fault}: its autopilot lands it")
        self._script = self._land(" (by its autopilot: no pose)")

    def _odometry_pose(self, odometry: AutopilotOdometry) -> PoseMeasurement:
        """The autopilot's estimate as the filter's pose measurement, in the world frame."""
        noise = self.cfg.companion.estimator
        pos_var, att_var = odometry.position_var_m2, odometry.attitude_var_rad2
        if pos_var is None:
            pos_var, att_var = noise.autopilot_position_m ** 2, math.radians(noise.autopilot_attitude_deg) ** 2
        return PoseMeasurement(odometry.t_s, self.sys_id or 0, 0, odometry.position_enu_m + self._origin_enu_m,
                               odometry.q_enu_flu, pos_var, att_var)

    # ----------------------------------------------------------------- what a mission reads
    @property
    def in_mission(self) -> bool:
        return self.phase == Phase.MISSION

    @property
    def last_imu(self) -> ImuSample | None:
        return self.estimator.last_imu

    @property
    def thrust_n(self) -> float:
        return self.setpoint.thrust * self.vehicle.thrust_max_n

    # ----------------------------------------------------------------- stepping
    @property
    def finished(self) -> bool:
        return self.phase in (Phase.DONE, Phase.FAILSAFE, Phase.FAILED)

    def start_mission(self) -> None:
        """The node started the fleet's mission: fly it until its end_s."""
        self.mission_started = True

    def advance(self, now_s: float, fleet_now_s: float) -> None:
        """Run the flight script up to its next wait; check the link.

        now_s is this vehicle's clock (its newest stamp), fleet_now_s the newest time any
        vehicle reports: a vehicle whose link dropped stops its own clock, not the fleet's. The
        script moves once per new stamp of the vehicle's: advanced again at the same time (a pass
        in which only others' telemetry came), only the link is checked, so that what it sends,
        and when, does not depend on how the datagrams fell into passes (lockstep determinism).
        It moves again at the same time once the vehicle's first HEARTBEAT has come, if it last
        moved before: a byte stream joined mid-frame may bring a stamp before its first HEARTBEAT,
        a datagram of the SITL's never does (a serial line's flight is then the UDP one).
        """
        fresh = now_s != self.now or (self._moved_unheard and self.sys_id is not None)
        self.now = now_s
        if self._heard:
            self.last_heard_s, self._heard = fleet_now_s, False
        if self.finished:
            return
        if self.sys_id is not None and fleet_now_s - self.last_heard_s > self.cfg.companion.link_timeout_s:
            self._fail(f"link lost: nothing heard for {fleet_now_s - self.last_heard_s:.1f} s")
            return
        if self.phase in (Phase.READY, Phase.MISSION, Phase.ABORT) and self.status.main_mode != encode.PX4_OFFBOARD:
            self._autopilot_took_over()
            return
        if not fresh:
            return
        self._moved_unheard = self.sys_id is None
        self._check_poses()
        if now_s >= self._next_heartbeat_s:
            self._send(encode.heartbeat())
            self._next_heartbeat_s = now_s + 1.0
        try:
            next(self._script)
        except StopIteration:
            pass
        except VehicleFailed as exc:
            self._fail(str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug in one vehicle's script must not take the fleet down
            traceback.print_exc()
            self._fail(f"internal error: {type(exc).__name__}: {exc}")

    def answer(self, stamp_ms: int) -> None:
        """Send the current setpoint stamped with the newest telemetry time (the lockstep answer)."""
        if stamp_ms <= self.answered_ms or self.sys_id is None:
            return
        self.answered_ms = stamp_ms
        if self.phase in (Phase.FAILED, Phase.FAILSAFE):
            self._send(self._standing_answer(stamp_ms))
            return
        msg = self._setpoint_message(stamp_ms)
        for m in self.mission.messages(self):  # before the answer: the SITL handles them before its next period
            self._send(m)
        if msg is not None:
            self._send(msg)

    def _setpoint_message(self, stamp_ms: int):
        in_offboard = self.status is not None and self.status.main_mode == encode.PX4_OFFBOARD
        if self.active and self.estimator.initialised:
            if self.now >= self._next_control_s:
                self._next_control_s = self.now + 1.0 / self.cfg.companion.control_rate_hz - 1e-9
                reference = self.tracked = self.mission.control_reference(self, self.reference())
                self.setpoint = self.controller.update(self.now, self.estimate(), reference)
            return encode.attitude_target(stamp_ms, self.sys_id, self.setpoint)
        if in_offboard and self.autopilot_position is not None:
            # flying in OFFBOARD before the controller runs (a restarted companion): hold the point
            # where the autopilot first said it was (a point, not its position as it moves on)
            if self._first_hold_enu_m is None:
                self._first_hold_enu_m = self.autopilot_position.position_enu_m
            return encode.position_hold(stamp_ms, self.sys_id, self._first_hold_enu_m)
        if in_offboard:
            return None  # nothing safe to say: let the autopilot's offboard-loss failsafe act
        return encode.attitude_target(stamp_ms, self.sys_id, AttitudeThrust(LEVEL, 0.0))  # ignored outside OFFBOARD

    def _standing_answer(self, stamp_ms: int):
        """The answer to a vehicle the companion no longer flies (in lockstep its clock must go on
        with the fleet's): hold where the autopilot says it is, which an autopilot outside OFFBOARD
        ignores and one switched back to OFFBOARD by a pilot would hold."""
        if self.autopilot_position is not None:
            return encode.position_hold(stamp_ms, self.sys_id, self.autopilot_position.position_enu_m)
        return encode.attitude_target(stamp_ms, self.sys_id, AttitudeThrust(LEVEL, 0.0))

    def tracked_reference(self) -> Reference:
        """What the controller tracks: in the mission, the reference of the last control step
        (where the mission corrects it, the corrected one), else reference()."""
        if self.phase == Phase.MISSION and self.tracked is not None:
            return self.tracked
        return self.reference()

    def reference(self) -> Reference:
        if self.phase == Phase.MISSION and self.mission_started:
            return self.mission.reference(self.index, self.now)
        return self.hold

    def estimate(self) -> StateEstimate | None:
        """The estimator's output now: at the newest IMU sample, carried on to the vehicle's clock
        when the link delayed the samples behind the telemetry's stamp (computed once per time)."""
        if not self.estimator.initialised:
            return None
        t = max(self.estimator.last_imu_t_s or -math.inf, self.now)
        if self._estimate is None or self._estimate[0] != t:
            self._estimate = (t, self.estimator.estimate(t))
        return self._estimate[1]

    def abort(self, why: str) -> None:
        """Stop this vehicle's part of the mission (another vehicle's fault, `Companion`): on the
        ground it does not take off (failed, with why); flying, it holds where its reference is,
        then lands; already landing, it lands."""
        if self.finished or self.aborted or self.phase == Phase.LAND:
            return
        self.aborted = why
        if self.phase in (Phase.CONNECT, Phase.CONFIGURE, Phase.PREFLIGHT, Phase.ARMED):
            if self.phase == Phase.ARMED:  # on the ground, armed: disarm (once; else PX4's auto-disarm)
                self._send(encode.disarm(self.sys_id).build(0))
            self._fail(f"not taking off: {why}")
            return
        self.log(f"{why}: holding, then landing")
        self._script = self._hold_and_land()

    def _hold_and_land(self) -> Iterator[None]:
        if self.active:
            est = self.estimate()
            self.hold = Reference(self.tracked_reference().position_enu_m, np.zeros(3), np.zeros(3),
                                  heading(est.q_enu_flu))
            self.phase = Phase.ABORT
            yield from self._sleep(ABORT_HOLD_S)
        yield from self._land(" (the mission was stopped)")

    def _autopilot_took_over(self) -> None:
        """The autopilot left OFFBOARD by itself (its offboard-loss or another failsafe, or a
        pilot): the companion stops claiming the vehicle and says so; the vehicle is the
        autopilot's to fly."""
        mode = encode.px4_mode_name(self.status.main_mode, self.status.sub_mode)
        self.phase = Phase.FAILSAFE
        self.failure = f"failsafe: sysid {self.sys_id}, {mode}, t={self.now:.3f} s"
        self.active = False
        self.log(f"the autopilot left OFFBOARD for {mode}: its failsafe flies the vehicle; not commanding it further")

    def _fail(self, why: str) -> None:
        self.phase = Phase.FAILED
        self.failure = why
        self.active = False
        self.log(f"FAILED: {why}")

    # ---------------------------------------------------------------- script
    def _fly(self) -> Iterator[None]:
        cfg = self.cfg
        self.phase = Phase.CONNECT
        yield from self._wait(lambda: self.status is not None, 60.0, "a heartbeat")
        self.log(f"connected, system status {self.status.system_status}, "
                  f"{'armed' if self.status.armed else 'disarmed'}")
        self.phase = Phase.CONFIGURE
        odometry_hz = cfg.companion.estimator.odometry_rate_hz if self._from_autopilot else None
        for cmd in encode.companion_streams(self.sys_id, cfg.companion.imu_rate_hz, odometry_hz):
            yield from self._command(cmd)
        model = cfg.companion.vehicle
        for field, name in MODEL_PARAMS.items():
            if getattr(model, field) is None:
                yield from self._read_param(name)
        yield from self._read_param("MPC_THR_HOVER")
        self.vehicle = VehicleParameters(
            model.mass_kg if model.mass_kg is not None else self.params["VEH_MASS"],
            model.max_thrust_n if model.max_thrust_n is not None else self.params["VEH_THR_MAX"],
            self.params["MPC_THR_HOVER"])
        self.controller = self.mission.controller(self.index, cfg.controller, self.vehicle)
        self.log(f"mass {self.vehicle.mass_kg:g} kg, thrust scale {self.vehicle.thrust_max_n:g} N, "
                  f"hover thrust {self.vehicle.hover_thrust:.3f}")
        yield from self._wait(lambda: self.estimator.initialised, 10.0,
                              "the autopilot's ODOMETRY" if self._from_autopilot else "motion capture")
        # if this companion stops, the autopilot holds (AUTO.LOITER): PX4's default (0, Position)
        # without RC sticks descends and lands
        yield from self._set_param("COM_OBL_RC_ACT", OFFBOARD_LOSS_HOLD, encode.param_set_int)
        # flying or not is the landed state's to say (a restarted companion must not take off again)
        yield from self._wait(lambda: self.landed is not None, 10.0, "the landed state (EXTENDED_SYS_STATE)")
        airborne = self.status.armed and not self.landed.on_ground
        self.taken_over = airborne
        if airborne:
            self.log("already flying: taking over")
        else:
            yield from self._set_param("MIS_TAKEOFF_ALT", cfg.companion.takeoff_alt_m)
            self.phase = Phase.PREFLIGHT
            if self.mission.coupled:
                yield from self._wait(lambda: self.cleared_for_takeoff, 1e9, "the fleet to take off together")
            yield from self._arm()
            if self.mission.coupled:  # ... and climb together: one left behind climbs into the tether
                self.phase = Phase.ARMED
                yield from self._wait_armed_for_the_fleet()
            self.phase = Phase.TAKEOFF
            yield from self._take_off()
        self.phase = Phase.OFFBOARD
        est = self.estimate()
        self.hold = Reference(est.position_enu_m, np.zeros(3), np.zeros(3), heading(est.q_enu_flu))
        # bumpless: the controller starts with the thrust vector the autopilot flies with (a load's share too)
        thrust = self.autopilot_thrust
        self.controller.reset(None if thrust is None else
                              thrust.thrust * self.vehicle.thrust_max_n * rotation(est.q_enu_flu)[:, 2])
        self.active = True
        for setting in self.mission.autopilot_settings(self.index):
            yield from self._set_param(setting.name, setting.value,
                                       encode.param_set_int if setting.integer else encode.param_set_float)
        yield from self._sleep(0.3)  # setpoints stream before the switch, as PX4 requires
        yield from self._command(encode.offboard(self.sys_id))
        yield from self._wait(lambda: self.status.main_mode == encode.PX4_OFFBOARD, MODE_SHOWN_S,
                              "OFFBOARD in the heartbeat")
        self.phase = Phase.READY
        self.log("in OFFBOARD, holding")
        yield from self._wait(lambda: self.mission_started, 1e9, "the mission")
        self.phase = Phase.MISSION
        yield from self._wait(lambda: self.now >= self.mission.end_s, 1e9, "the end of the mission")
        est = self.estimate()
        self.hold = Reference(self.mission.reference(self.index, self.now).position_enu_m, np.zeros(3), np.zeros(3),
                              heading(est.q_enu_flu))
        yield from self._land()

    def _land(self, note: str = "") -> Iterator[None]:
        """LAND, then wait for the disarm: the flight's end, or a stopped mission's."""
        self.phase = Phase.LAND
        yield from self._command(encode.land(self.sys_id))
        self.active = False
        yield from self._wait(lambda: not self.status.armed, 60.0, "landing and disarming")
        self.phase = Phase.DONE
        self.log("landed and disarmed" + note)

    def _take_off(self) -> Iterator[None]:
        """NAV_TAKEOFF, then the takeoff altitude (AUTO.LOITER in the air). Armed and sent again if
        the autopilot's preflight auto-disarm (COM_DISARM_PRFLT) came before the liftoff: PX4's
        takeoff ramp keeps a vehicle on the ground for ~3 s, and an arming that waited for the
        fleet can be that close to the auto-disarm."""
        end = self.now + TAKEOFF_S
        yield from self._command(encode.takeoff(self.sys_id))
        while not (self.landed.in_air and self.status.main_mode == encode.PX4_AUTO
                   and self.status.sub_mode == encode.PX4_AUTO_LOITER):
            if self.now > end:
                raise VehicleFailed("timed out waiting for the takeoff altitude")
            if not self.status.armed and self.landed.on_ground:
                self.log("disarmed on the ground before the liftoff: arming again")
                yield from self._arm()
                yield from self._command(encode.takeoff(self.sys_id))
            yield

    def _arm(self) -> Iterator[None]:
        """ARM until ACCEPTED (TEMPORARILY_REJECTED retried for 15 s); armed from its ACK on, not
        from the next 1 Hz heartbeat (the checks that arm again after an auto-disarm read it)."""
        yield from self._command(encode.arm(self.sys_id), patience_s=15.0)
        self.status = replace(self.status, armed=True)

    def _wait_armed_for_the_fleet(self) -> Iterator[None]:
        """Armed, on the ground, until every vehicle of the coupled fleet is (the node clears it);
        armed again if the autopilot's auto-disarm (COM_DISARM_PRFLT) came first."""
        end = self.now + FLEET_ARM_S
        while not self.cleared_to_climb:
            if self.now > end:
                raise VehicleFailed(f"the fleet did not arm within {FLEET_ARM_S:g} s")
            if not self.status.armed:
                yield from self._arm()
            yield

    def _sleep(self, seconds: float) -> Iterator[None]:
        end = self.now + seconds
        while self.now < end:
            yield

    def _wait(self, condition: Callable[[], bool], timeout_s: float, what: str) -> Iterator[None]:
        end = self.now + timeout_s
        while not condition():
            if self.now > end:
                raise VehicleFailed(f"timed out waiting for {what}")
            yield

    def _command(self, cmd: encode.Command, patience_s: float = 0.0) -> Iterator[None]:
        """Send a command until it is ACCEPTED: resend on timeout (command_retries times), retry
        TEMPORARILY_REJECTED for patience_s, fail on anything else."""
        cfg = self.cfg.companion
        give_up = self.now + patience_s
        while True:
            for attempt, timeout_s in enumerate(self._try_timeouts()):
                self._acks.clear()
                self._send(cmd.build(attempt))
                deadline = self.now + timeout_s
                while self.now < deadline and not any(a.command == cmd.command_id for a in self._acks):
                    yield
                ack = next((a for a in self._acks if a.command == cmd.command_id), None)
                if ack is not None:
                    break
            else:
                raise VehicleFailed(f"{cmd.what}: no COMMAND_ACK after {cfg.command_retries + 1} tries")
            if ack.accepted:
                return
            if ack.temporarily_rejected and self.now < give_up:
                self.log(f"{cmd.what}: {ack.result_name}, retrying")
                yield from self._sleep(0.5)
                continue
            raise VehicleFailed(f"{cmd.what}: refused with {ack.result_name}")

    def _try_timeouts(self) -> list[float]:
        """How long each try of a command or parameter waits: command_timeout_s, then longer by
        command_backoff each retry, up to command_timeout_max_s (a lossy link is ridden through,
        as MAVSDK and QGroundControl retry)."""
        c = self.cfg.companion
        return [min(c.command_timeout_s * c.command_backoff ** k, max(c.command_timeout_s, c.command_timeout_max_s))
                for k in range(c.command_retries + 1)]

    def _read_param(self, name: str) -> Iterator[None]:
        for timeout_s in self._try_timeouts():
            self.params.pop(name, None)
            self._send(encode.param_read(self.sys_id, name))
            deadline = self.now + timeout_s
            while self.now < deadline and name not in self.params:
                yield
            if name in self.params:
                return
        raise VehicleFailed(f"parameter {name}: no answer")

    def _set_param(self, name: str, value: float, build=encode.param_set_float) -> Iterator[None]:
        for timeout_s in self._try_timeouts():
            self.params.pop(name, None)
            self._send(build(self.sys_id, name, value))
            deadline = self.now + timeout_s
            while self.now < deadline and name not in self.params:
                yield
            if name in self.params:
                if not math.isclose(self.params[name], value, rel_tol=1e-6):
                    raise VehicleFailed(f"parameter {name}: set to {value:g} refused, it is {self.params[name]:g}")
                return
        raise VehicleFailed(f"parameter {name}: no answer")
