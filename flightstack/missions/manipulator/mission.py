"""Paper 003's flight for one vehicle with an arm: its reference, the arm's motion and the
centre-of-gravity estimate it sends to the autopilot.

The mission (`manipulator_references`), from the vehicle's OFFBOARD hold at t0: approach_s
of minimum-jerk move to xi_d(0), then duration_s of eq. 30 (xi_d = center + A cos(omega t +
phase) per axis; ERRATA: as printed it starts at [2, 0, 6], which is what we fly), then the
landing. The joints hold their pose until the mission starts, are brought to theta(0) during
the approach at no more than JOINT_RAMP_RAD_S (moving them 90 deg at the servos' own rate in
flight is a far larger disturbance than the paper's), then follow eq. 29 (theta_i = rate_i t
+ offset_i, slower than the ramp).

`ManipulatorFlight` keeps the arm's measured angles (ACTUATOR_OUTPUT_STATUS), the centre of
gravity r_G they give (eq. 8-9, `flightstack.estimation.cog`), the grasped-mass estimate from
the collective thrust (eq. 10-11), and sends at cog_rate_hz the joint commands, DEBUG_VECT COG
(to the autopilot's compensation) and COG_SIG (its standard deviation per axis, from the
grasped mass's), NAMED_VALUE_FLOAT MD_KG and MD_SIG_KG (the grasped mass and its standard
deviation), which the autopilot forwards to ground tools. The methods (`flightstack run
--controller`): "compensated" (Q(s) on the autopilot's compensation), "uncompensated",
"compensated_unfiltered".
"""

from __future__ import annotations

import math

import numpy as np

from typing import Callable, Sequence

from flightstack.control import Controller, make_controller
from flightstack.control.base import Reference, VehicleParameters
from flightstack.control.cog_compensated import CogCompensatedPd, CogPdGains
from flightstack.estimation import cog
from flightstack.estimation.eskf import StateEstimate, acceleration_enu
from flightstack.geometry import rotation
from flightstack.link import encode
from flightstack.missions.base import FleetSettings, FlyingVehicle, MissionBase, ParamSetting
from flightstack.missions.arm_files import arm_path
from flightstack.missions.manipulator.config import COMPENSATION, ManipulatorConfig
from flightstack.reference import min_jerk
from flightstack.schema import Schema
from flightstack.topics import JointAngles

JOINT_RAMP_RAD_S = 0.15
# the centre-of-gravity estimate (body, z-up) and the grasped mass
LOG_COLUMNS = ("cog_x_flu_m", "cog_y_flu_m", "cog_z_flu_m", "grasped_kg", "grasped_sigma_kg")
METHODS = {"compensated": "filtered", "uncompensated": "off", "compensated_unfiltered": "unfiltered"}
MC_ATT_CTRL_BACKSTEPPING = 3


def paper_reference(m: ManipulatorConfig, t: float, yaw_rad: float = 0.0) -> Reference:
    c, A, w, ph = (np.array(v) for v in (m.center_m, m.amplitude_m, m.omega_rad_s, m.phase_rad))
    t = max(t, 0.0)
    arg = w * t + ph
    return Reference(c + A * np.cos(arg), -A * w * np.sin(arg), -A * w * w * np.cos(arg), yaw_rad)


def joint_command(m: ManipulatorConfig, t: float) -> np.ndarray:
    """Eq. 29 at the paper's t (before 0: theta(0); after the end: where it ended)."""
    t = min(max(t, 0.0), m.duration_s)
    return np.array(m.joint_rate_rad_s) * t + np.array(m.joint_offset_rad)


def manipulator_references(m: ManipulatorConfig, holds: list[Reference], t0: float):
    hold, t_traj = holds[0], t0 + m.approach_s

    def reference(t: float) -> Reference:
        if t < t_traj:
            p, v, a = min_jerk(hold.position_enu_m, paper_reference(m, 0.0).position_enu_m, m.approach_s, t - t0)
            return Reference(p, v, a, 0.0)
        return paper_reference(m, t - t_traj, 0.0)

    return [reference], t_traj + m.duration_s, t_traj


class ManipulatorFlight:
    def __init__(self, m: ManipulatorConfig, arm: cog.ArmModel):
        self.m = m
        self.arm = arm
        self.joints: np.ndarray | None = None
        self.mass = cog.GraspedMassEstimator(self.arm.mass_kg, m.thrust_noise_n)
        self.trajectory_t0: float | None = None
        self._next_send_s = -math.inf
        self._command: np.ndarray | None = None  # the joint command sent last (ramped)

    @property
    def grasped_kg(self) -> float:
        est = self.mass.estimate_kg
        return 0.0 if not math.isfinite(est) else max(0.0, est)

    @property
    def total_mass_kg(self) -> float:
        return self.arm.mass_kg + self.grasped_kg

    @property
    def r_G_flu_m(self) -> np.ndarray:
        """The centre of gravity in the body frame (z-up), from the measured joint angles."""
        if self.joints is None:
            return np.zeros(3)
        return cog.centre_of_gravity(self.arm, self.joints, self.grasped_kg)

    @property
    def r_G_sigma_m(self) -> np.ndarray:
        """r_G's standard deviation per body axis (z-up), from the grasped mass's."""
        if self.joints is None or not math.isfinite(self.mass.sigma_kg):
            return np.zeros(3)
        return cog.centre_of_gravity_sigma(self.arm, self.joints, self.grasped_kg, self.mass.sigma_kg)

    def on_joints(self, topic: JointAngles) -> None:
        if len(topic.angles_rad) == self.arm.n_joints:
            self.joints = topic.angles_rad

    def on_thrust(self, thrust_n: float, tilt_cos: float, z_acc_m_s2: float) -> None:
        """One sample of the collective thrust in flight, for the grasped-mass estimate."""
        self.mass.update(thrust_n, tilt_cos, z_acc_m_s2)

    def commands(self, now_s: float, target: int) -> list:
        """The joint command and the COG estimate, when due."""
        if now_s < self._next_send_s or self.joints is None:
            return []
        period = 1.0 / self.m.cog_rate_hz
        self._next_send_s = now_s + period
        if self._command is None:
            self._command = self.joints.copy()  # hold the pose it has
        if self.trajectory_t0 is not None:
            goal = joint_command(self.m, now_s - self.trajectory_t0)
            step = JOINT_RAMP_RAD_S * period
            self._command = self._command + np.clip(goal - self._command, -step, step)
        msgs = [encode.arm_joints(target, self._command)]
        if self.joints is not None:
            msgs.append(encode.centre_of_gravity(int(now_s * 1e6), self.r_G_flu_m))
        if math.isfinite(self.mass.estimate_kg):
            msgs += [encode.named_value(now_s * 1e3, "MD_KG", self.mass.estimate_kg),
                     encode.named_value(now_s * 1e3, "MD_SIG_KG", self.mass.sigma_kg),
                     encode.debug_vector(now_s * 1e6, "COG_SIG", self.r_G_sigma_m)]
        return msgs


class ManipulatorMission(MissionBase):
    kind = "manipulator"
    Config = ManipulatorConfig
    METHODS = tuple(METHODS)

    def __init__(self, cfg: ManipulatorConfig, fleet: FleetSettings, say: Callable[[str], None]):
        self.cfg = cfg
        self.say = say
        self.flight = ManipulatorFlight(cfg, cog.load_arm(arm_path(cfg.arm_model, fleet.scenario_dir)))
        self._reference: Callable[[float], Reference] | None = None

    def controller(self, i: int, gains: Schema, vehicle: VehicleParameters) -> Controller:
        """The CoG loop reads the centre of gravity and the mass from the arm's estimate."""
        if isinstance(gains, CogPdGains):
            return CogCompensatedPd(gains, vehicle, cog=self.flight, compensate=self.cfg.compensation != "off")
        return make_controller(gains, vehicle)

    def autopilot_settings(self, i: int) -> tuple[ParamSetting, ...]:
        """Paper 003's attitude loop and its compensation, for the flight."""
        return (ParamSetting("MC_ATT_CTRL", MC_ATT_CTRL_BACKSTEPPING, integer=True),
                ParamSetting("BST_COMP", COMPENSATION[self.cfg.compensation], integer=True))

    def on_topic(self, i: int, topic: object, estimate: Callable[[], StateEstimate | None]) -> None:
        if isinstance(topic, JointAngles):
            self.flight.on_joints(topic)

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        refs, self.end_s, t_traj = manipulator_references(self.cfg, [v.hold for v in vehicles], t0)
        self._reference = refs[0]
        self.flight.trajectory_t0 = t_traj
        self.say(f"flightstack: manipulator mission: paper's t = 0 at t={t_traj:.3f}, compensation "
                 f"{self.cfg.compensation}")
        return self.end_s

    def reference(self, i: int, t: float) -> Reference:
        return self._reference(t)

    def control_reference(self, vehicle: FlyingVehicle, reference: Reference) -> Reference:
        """The grasped-mass estimate from the last thrust command in flight (eq. 10-11)."""
        imu = vehicle.last_imu
        if vehicle.in_mission and imu is not None:
            est = vehicle.estimate()
            tilt_cos = float(rotation(est.q_enu_flu)[2, 2])
            self.flight.on_thrust(vehicle.thrust_n, tilt_cos, float(acceleration_enu(est, imu)[2]))
        return reference

    def messages(self, vehicle: FlyingVehicle) -> list:
        return self.flight.commands(vehicle.now, vehicle.sys_id)

    def log_columns(self) -> tuple[str, ...]:
        return LOG_COLUMNS

    def log_values(self, i: int) -> list[str]:
        m = self.flight
        if m.joints is None:
            return ["nan"] * len(LOG_COLUMNS)
        return [f"{x:.6f}" for x in (*m.r_G_flu_m, m.grasped_kg, m.mass.sigma_kg)]

    def manifest(self) -> dict:
        return {"trajectory_t0_s": self.flight.trajectory_t0}

    @classmethod
    def method_of(cls, gains: Schema, config: ManipulatorConfig) -> str:
        return next(name for name, compensation in METHODS.items() if compensation == config.compensation)

    @classmethod
    def with_method(cls, name: str, gains: Schema, config: ManipulatorConfig) -> tuple[Schema, ManipulatorConfig]:
        if name not in METHODS:
            raise ValueError(f"--controller {name}: a manipulator mission flies one of {', '.join(METHODS)}")
        return gains, config.model_copy(update={"compensation": METHODS[name]})


MISSION = ManipulatorMission
