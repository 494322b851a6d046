"""Paper 002's flights: each vehicle's cable-driven arm under one joint controller (NFTSM eq. 14,
PID eq. 22 or saturated SMC eq. 23), over MAVLink; in the transport, eq. 3-6's impedance
between the pads and the rod, the vehicles under the scenario's PID position loop along
§3.2's profile.

Per arm (`ArmControl`), at every answer of its vehicle's link (the telemetry period): the
joint state (DEBUG_FLOAT_ARRAY JOINTS) and the wrist's force (WRIST_FT) in, motor torques out
(SET_ACTUATOR_CONTROL_TARGET group 3); before its control starts and after the mission
nothing is sent, and the drive holds its motors where they are. The references: the step's
constant targets; in the transport the impedance model's (`flightstack.control.impedance`),
x_d where the pad should be in the world (the rod's end where the plan has the rod: its
resting place, then the profile), seen from the vehicle as it flies, so that each arm makes up
its own vehicle's errors. The transport's phases: the approach (the vehicles from their holds
into their places beside the rod, the arms still), the grip (F_d ramped up, the pads close),
then the paper's 15 s; the squeeze asked of each pad fed forward to its vehicle while the pad
touches the rod. release_s lets go mid-flight (the check that the contact is real).

The log, per vehicle: q, the joint reference, the torques, the push F (x, z in B), the pad's
(x, z) and x_d.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from flightstack.control.base import GRAVITY_M_S2, Reference
from flightstack.control.impedance import ImpedanceGains, ImpedanceModel, JointReference, tool_task_pose
from flightstack.control.joint_laws import NftsmGains, Pid, TimeDelayEstimator, nftsm_torque, smc_torque
from flightstack.estimation import cog
from flightstack.estimation.eskf import StateEstimate
from flightstack.geometry import rotation
from flightstack.link import encode
from flightstack.missions.arm_files import arm_path
from flightstack.missions.base import FleetSettings, FlyingVehicle, MissionBase
from flightstack.missions.dual_arm.config import METHODS, DualArmConfig, pad_stiffness, torque_limits
from flightstack.reference import min_jerk, min_jerk_share
from flightstack.schema import Schema
from flightstack.topics import JointState, WristWrench

NORTH_ENU = np.array([0.0, 1.0, 0.0])
UP_ENU = np.array([0.0, 0.0, 1.0])
MAX_PAD_TILT_RAD = 0.5  # how far the arm turns its pad to keep it square to the rod
CONTACT_N = 1.0  # a pad pushing at least this touches the rod
GRIP_RAMP_SHARE = 2.0 / 3.0  # of the grip, the share over which F_d rises
RELEASE_OPEN_M = 0.04  # released, each pad goes this far back from its start pose
LOG_COLUMNS = ("q1_rad", "q2_rad", "q3_rad", "qr1_rad", "qr2_rad", "qr3_rad", "tau1_n_m", "tau2_n_m", "tau3_n_m",
               "push_x_n", "push_z_n", "ee_x_m", "ee_z_m", "ee_xd_m", "ee_zd_m")


class ArmControl:
    """One arm's controller: the joint law of the configured method and, in the transport, the
    impedance that gives its references."""

    def __init__(self, cfg: DualArmConfig, arm: cog.ArmModel, pad_stiffness_n_m: float = 0.0):
        self.cfg, self.arm = cfg, arm
        self.pad_stiffness = pad_stiffness_n_m
        v = lambda name: np.array(getattr(cfg, name), float)  # noqa: E731
        self.M_bar = v("M_bar_kg_m2")
        self.gains = NftsmGains(v("nftsm_k1"), v("nftsm_k2"), v("nftsm_alpha"), v("nftsm_beta"), v("nftsm_c1"),
                                v("nftsm_c2"), v("nftsm_h"), cfg.fal_p, cfg.fal_delta)
        self.pid = Pid(v("pid_kp"), v("pid_ki"), v("pid_kd"))
        self.tde = TimeDelayEstimator(self.M_bar)
        self.joints: JointState | None = None
        self.wrist: WristWrench | None = None
        self.impedance: ImpedanceModel | None = None
        self.x_nominal = np.zeros(3)
        self.x_d = np.full(3, np.nan)
        self.reference: JointReference | None = None
        self.tau = np.full(arm.n_joints, np.nan)
        self._t: float | None = None
        self._frames: tuple[JointState, list[np.ndarray]] | None = None

    def tool(self) -> np.ndarray:
        """The tool's 4x4 pose in B at the measured joints (computed once per joint state)."""
        if self._frames is None or self._frames[0] is not self.joints:
            self._frames = (self.joints, cog.link_frames(self.arm, self.joints.q_rad))
        return self._frames[1][-1]

    def hold_pose(self) -> None:
        """The mission starts: the arm's pose (its drive holds it) is its pad's nominal one."""
        self.x_nominal = self.x_d = tool_task_pose(self.tool())

    def begin(self) -> None:
        """Its control starts: the references from where the arm is."""
        q = self.joints.q_rad
        if self.cfg.task == "transport":
            c = self.cfg
            gains = ImpedanceGains(np.array(c.impedance_M), np.array(c.impedance_B), np.array(c.impedance_K))
            self.impedance = ImpedanceModel(self.arm, gains, q)

    def push_b(self, R_enu_flu: np.ndarray) -> np.ndarray:
        """The force the pad exerts on what it touches, in the body B (z-up): the wrist's reading
        plus the pad's weight (the sensor carries it), through the tool's rotation."""
        if self.wrist is None or self.joints is None:
            return np.zeros(3)
        R_tool_b = self.tool()[:3, :3]
        g_tool = (R_enu_flu @ R_tool_b).T @ np.array([0.0, 0.0, -GRAVITY_M_S2])
        return R_tool_b @ (self.wrist.force_n + self.arm.links[-1].mass_kg * g_tool)

    def torque(self, t_s: float, x_d: np.ndarray | None, push_b: np.ndarray, grip: float = 1.0) -> np.ndarray:
        """The motor torques for now (x_d: the pad's desired (x, z, phi) in B, transport only;
        grip: how far the grip has closed, 0 .. 1, the share of F_d asked for)."""
        j, c = self.joints, self.cfg
        dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
        self._t = t_s
        if self.impedance is not None:
            self.x_d = x_d
            F = push_b[[0, 2]]
            if self.pad_stiffness > 0.0:  # the pad's face is behind the tool point by its wrist's give
                phi = x_d[2]
                x_d = x_d + F[0] / self.pad_stiffness * np.array([math.cos(phi), -math.sin(phi), 0.0])
            F_d = np.array([grip * c.contact_force_n, 0.0])  # along the pad's normal: B's x
            zero = np.zeros(3)
            ref = self.impedance.step(dt, x_d, zero, zero, F, F_d) if dt > 0 else JointReference(
                self.impedance.q_c.copy(), np.zeros(3), np.zeros(3))
        else:
            ref = JointReference(np.array(c.step_target_rad), np.zeros(self.arm.n_joints), np.zeros(self.arm.n_joints))
        self.reference = ref
        H0 = self.tde.estimate(t_s, j.theta_dot_rad_s, j.tau_n_m)
        if c.method == "pid":
            tau = self.pid.torque(ref.q - j.q_rad, ref.q_dot - j.q_dot_rad_s, dt)
        elif c.method == "smc":
            tau = smc_torque(ref.q - j.q_rad, ref.q_dot - j.q_dot_rad_s, ref.q_ddot, H0, self.M_bar,
                             np.array(c.smc_lambda), np.array(c.smc_gamma_n_m), c.smc_boundary)
        else:
            tau = nftsm_torque(j.q_rad - ref.q, j.q_dot_rad_s - ref.q_dot, ref.q_ddot, H0, self.M_bar, self.gains)
        self.tau = tau
        return tau


class DualArmMission(MissionBase):
    kind = "dual_arm"
    Config = DualArmConfig
    METHODS = METHODS

    def __init__(self, cfg: DualArmConfig, fleet: FleetSettings, say: Callable[[str], None]):
        self.cfg, self.say = cfg, say
        path = arm_path(cfg.arm_model, fleet.scenario_dir)
        self.arm = cog.load_arm(path)
        self.limits = torque_limits(path)
        self.arms = [ArmControl(cfg, self.arm, pad_stiffness(path)) for _ in range(fleet.n_vehicles)]
        self.holds: dict[int, Reference] = {}
        # the approach's start (the step's), the grip's, the paper's t = 0: None before start()
        self.t_start = self.t_grip = self.t_paper0 = None
        self._poses: list[tuple[np.ndarray, np.ndarray] | None] = [None] * fleet.n_vehicles  # (r, R) ENU

    def on_topic(self, i: int, topic: object, estimate: Callable[[], StateEstimate | None]) -> None:
        if isinstance(topic, JointState) and len(topic.q_rad) == self.arm.n_joints:
            self.arms[i].joints = topic
        elif isinstance(topic, WristWrench):
            self.arms[i].wrist = topic

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        missing = [v.index for v in vehicles if self.arms[v.index].joints is None]
        if missing:
            raise RuntimeError(f"dual_arm mission: no joint state (DEBUG_FLOAT_ARRAY JOINTS) from vehicles {missing}")
        self.holds = {v.index: v.hold for v in vehicles}
        for a in self.arms:
            a.hold_pose()
        c = self.cfg
        self.t_start = t0
        self.t_grip = t0 + (c.approach_s if c.task == "transport" else 0.0)
        self.t_paper0 = self.t_grip + (c.grip_s if c.task == "transport" else 0.0)
        self.end_s = self.t_paper0 + c.duration_s
        self.say(f"flightstack: dual_arm {c.task} with {c.method}: the paper's t = 0 at t={self.t_paper0:.3f}")
        return self.end_s

    def _formation(self, i: int) -> np.ndarray:
        """Vehicle i's place beside the rod (where the task says it rests): the two apart along the
        north by the rod's length and both pads' reach, the southern one facing north, at the
        height that puts its pad at the rod's."""
        d = self.cfg.rod_length_m + sum(a.x_nominal[0] for a in self.arms)
        south = min(self.holds, key=lambda k: self.holds[k].position_enu_m[1])
        p = np.array(self.cfg.rod_centre_enu_m) + (-0.5 if i == south else 0.5) * d * NORTH_ENU
        p[2] -= self.arms[i].x_nominal[1]
        return p

    def _profile(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """§3.2's displacement from the rod's resting place at t: rise, cruise, descent
        (minimum jerk each), and its rate and acceleration; zero before the paper's t = 0."""
        c, s = self.cfg, t - self.t_paper0
        p, v, a = np.zeros(3), np.zeros(3), np.zeros(3)
        for T, delta, t_start in ((c.rise_s, c.rise_m * UP_ENU, 0.0), (c.cruise_s, c.cruise_m * NORTH_ENU, c.rise_s),
                                  (c.descend_s, -c.descend_m * UP_ENU, c.rise_s + c.cruise_s)):
            dp, dv, da = min_jerk(np.zeros(3), delta, T, s - t_start)
            p, v, a = p + dp, v + dv, a + da
        return p, v, a

    def reference(self, i: int, t: float) -> Reference:
        hold = self.holds[i]
        if self.cfg.task == "step" or t < self.t_start:
            return hold
        # the approach: from the hold into the formation; then the grip there and the paper's phases
        p, v, a = min_jerk(hold.position_enu_m, self._formation(i), self.cfg.approach_s, t - self.t_start)
        dp, dv, da = self._profile(t)
        return Reference(p + dp, v + dv, a + da, hold.yaw_rad)

    def fleet_update(self, now_s: float, vehicles: Sequence[FlyingVehicle]) -> None:
        """Every vehicle's pose, for its pad's place in the world."""
        for v in vehicles:
            est = v.estimate()
            if est is not None:
                self._poses[v.index] = (est.position_enu_m, rotation(est.q_enu_flu))

    def _pad_world(self, i: int) -> np.ndarray | None:
        pose, joints = self._poses[i], self.arms[i].joints
        if pose is None or joints is None:
            return None
        r, R = pose
        return r + R @ self.arms[i].tool()[:3, 3]

    def _released(self, t: float) -> bool:
        return self.cfg.release_s is not None and t >= self.t_paper0 + self.cfg.release_s

    def _grip(self, t: float) -> float:
        """0 .. 1 over the grip's first two thirds (smooth): the pads close on the rod gently, as
        F_d rises; the last third lets the squeeze settle before the lift. 0 once released."""
        if self._released(t):
            return 0.0
        return min_jerk_share(GRIP_RAMP_SHARE * self.cfg.grip_s, t - self.t_grip)

    def _x_d(self, i: int, t: float) -> np.ndarray:
        """Pad i's desired (x, z, phi) in its body, from where it should be in the world: at the
        rod's end, the rod where the plan has it (its resting place, then §3.2's profile),
        level, its face square to the rod. Each arm makes up its own vehicle's attitude and
        position errors, by no more than pad_reach_m (the vehicles close larger gaps,
        `_formation`)."""
        a = self.arms[i]
        mine = self._pad_world(i)
        if self._released(t):  # open: back to the start pose, RELEASE_OPEN_M short of the rod
            return a.x_nominal - np.array([RELEASE_OPEN_M, 0.0, 0.0])
        if mine is None:
            return a.x_nominal.copy()
        r, R = self._poses[i]
        centre = np.array(self.cfg.rod_centre_enu_m) + self._profile(t)[0]
        u = (centre - mine) * np.array([1.0, 1.0, 0.0])  # towards the rod, level
        u /= max(np.linalg.norm(u), 1e-6)
        d, v = R.T @ (centre - 0.5 * self.cfg.rod_length_m * u - r), R.T @ u
        wanted = np.array([d[0], d[2], np.arctan2(-v[2], v[0])])
        reach = self.cfg.pad_reach_m
        limits = np.array([reach, reach, MAX_PAD_TILT_RAD])
        return a.x_nominal + np.clip(wanted - a.x_nominal, -limits, limits)

    def control_reference(self, vehicle: FlyingVehicle, reference: Reference) -> Reference:
        """The pad's squeeze fed forward: the vehicle leans into the rod's reaction. What the grip
        asks (F_d as it closes) while the pad touches the rod (its measured push is at least
        CONTACT_N): the measured push itself would cancel the contact's own restoring force,
        and without the contact's check a vehicle whose pad lost the rod would fly into it."""
        if self.cfg.task != "transport" or not vehicle.in_mission or vehicle.vehicle is None:
            return reference
        est = vehicle.estimate()
        if est is None or self.t_grip is None:
            return reference
        R = rotation(est.q_enu_flu)
        asked = self._grip(vehicle.now) * self.cfg.contact_force_n
        touching = self.arms[vehicle.index].push_b(R)[0] >= CONTACT_N
        squeeze_b = np.array([asked if touching else 0.0, 0.0, 0.0])
        a_ff = R @ squeeze_b / vehicle.vehicle.mass_kg
        return Reference(reference.position_enu_m, reference.velocity_enu_m_s,
                         reference.acceleration_enu_m_s2 + a_ff, reference.yaw_rad)

    def messages(self, vehicle: FlyingVehicle) -> list:
        a = self.arms[vehicle.index]
        if not (self.t_grip is not None and vehicle.in_mission and a.joints is not None and vehicle.now >= self.t_grip):
            return []
        if a.reference is None:  # its first period: the references from where it is
            a.begin()
        est = vehicle.estimate()
        R = rotation(est.q_enu_flu) if est is not None else np.eye(3)
        tau = a.torque(a.joints.t_s, self._x_d(vehicle.index, vehicle.now), a.push_b(R), self._grip(vehicle.now))
        return [encode.arm_torques(vehicle.sys_id, tau, self.limits)]

    def log_columns(self) -> tuple[str, ...]:
        return LOG_COLUMNS

    def log_values(self, i: int) -> list[str]:
        a = self.arms[i]
        if a.joints is None:
            return ["nan"] * len(LOG_COLUMNS)
        q_ref = a.reference.q if a.reference is not None else np.full(3, np.nan)
        R = self._poses[i][1] if self._poses[i] is not None else np.eye(3)
        push = a.push_b(R)
        x = tool_task_pose(a.tool())
        values = (*a.joints.q_rad, *q_ref, *a.tau, push[0], push[2], x[0], x[1], a.x_d[0], a.x_d[1])
        return [f"{v:.6f}" for v in values]

    def manifest(self) -> dict:
        return {"trajectory_t0_s": self.t_paper0, "grip_t0_s": self.t_grip}

    @classmethod
    def method_of(cls, gains: Schema, config: DualArmConfig) -> str:
        return config.method

    @classmethod
    def with_method(cls, name: str, gains: Schema, config: DualArmConfig) -> tuple[Schema, DualArmConfig]:
        if name not in METHODS:
            raise ValueError(f"--controller {name}: a dual_arm mission flies one of {', '.join(METHODS)}")
        return gains, config.model_copy(update={"method": name})


MISSION = DualArmMission
