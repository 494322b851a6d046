"""Quadrotors carrying cable-driven arms, and the rod they may grip (paper 002's physics), on
MuJoCo.

One MuJoCo scene holds every vehicle, its arm and, when there is one, the rod on its stand
and the ground: the rod's contacts with the two pads, the stand and the ground are MuJoCo's
(soft contacts, elliptic friction cones; `sitl.dynamics.rod_contact` checks them on the case
with a known answer), never assumed. Frames: the world NED (gravity +z, the ground the plane
z = 0), each platform's body FRD; the arm file's modified Denavit-Hartenberg rows (FLU) are
turned into FRD once, as `sitl.dynamics.manipulator` does.

Each joint is driven through cables (paper 002 eq. 1, in Spong's form, docs/dual_arm.md):

    I_m theta'' + D_m theta' + K (theta - q) + D_k (theta' - q') = tau     (motor side)
    M(q) q'' + C(q, q') q' + G(q) = K (theta - q) + D_k (theta' - q') + tau_e   (link side)

The motor side is a hinge on the link before the joint with I_m as its armature (the rotor
seen through the reduction: its reaction on the parent is the armature's 1/N, neglected as
MuJoCo does), the cables a fixed tendon theta - q with stiffness K and damping D_k.
`flexible=False` gives the rigid arm (tau on the link, I_m and D_m on the link's joint), which
a very stiff cable must reproduce (`tests/unit/test_aerial_arms.py`).

The drive: the motor's torque command, clipped to its limit, while commands keep coming; a
position hold of the motor angle (PD) at power-up and when they stop for command_timeout_s.
Rotors: the quadrotor model's wrench (`sitl.dynamics.quadrotor.rotor_wrench`) on the platform
at its origin (the rotors' centre; its own centre of mass may sit elsewhere, as a battery
placed to balance the arm puts it), the rotor speeds' first-order lag. Sensors read from
MuJoCo: joint angles and rates on both sides, and a force/torque sensor at each wrist (between
the last link and the pad: the pad's weight and inertia included, as a real one reads them).
The pad may sit on a sprung slide along its normal (a compliant wrist, the arm file's [pad]
stiffness_n_m). Deterministic: MuJoCo's step is a pure function of its state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sitl.dynamics import quadrotor as quad
from sitl.dynamics.arm import FLU_TO_FRD, MIN_LINK_INERTIA_KG_M2, CableDrivenArm, dh_placement, rod_inertia_kg_m2
from sitl.dynamics.rod_contact import contact_force_on
from sitl.runtime.setup import AerialArmsSetup
from sitl.vehicle_model import GRAVITY_M_S2, VehicleModel

ROTOR_BODY_KG, ROTOR_BODY_INERTIA = 1e-6, 1e-9  # the motor side's own body: negligible (its inertia is the armature)
GEAR_RADIUS_M = 0.01
CONTACT_TIME_CONSTANT_S = 0.002
FRICTION_WEIGHT = 50.0  # MuJoCo impratio (as sitl.dynamics.rod_contact)
# contact bits: the ground and the stand (1) touch everything; the pads and the rod (2) each other
GROUND, GRIP = 1, 2


def _fmt(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).ravel())
    return q


def _arm_bodies(k: int, a: CableDrivenArm, flexible: bool) -> tuple[str, str]:
    """The arm's bodies (nested in the platform's) and its cables' tendons, as MJCF."""
    arm, drive, pad = a.arm, a.drive, a.pad
    R0, p0 = FLU_TO_FRD @ arm.base_rotation_flu, FLU_TO_FRD @ arm.base_position_flu_m
    body, tendons, closing, j = "", "", "", 0
    for i, link in enumerate(arm.links):
        R, p = dh_placement(link)
        if i == 0:
            R, p = R0 @ R, R0 @ p + p0
        place = f'pos="{_fmt(p)}" quat="{_fmt(_quat(R))}"'
        if not link.revolute:  # the tool: the pad, its face at the tool point, and the wrist sensor
            hx = pad.half_size_m[0]
            wrist = (f'<joint name="wrist{k}" type="slide" axis="1 0 0" stiffness="{pad.stiffness_n_m}" '
                     f'damping="{pad.damping_n_s_m}" range="{-pad.travel_m} {pad.travel_m}" limited="true"/>'
                     if pad.stiffness_n_m > 0.0 else "")
            body += (f'<body name="pad{k}" {place}>{wrist}<inertial pos="{-hx} 0 0" mass="{link.mass_kg}" '
                     f'diaginertia="{_fmt([max(link.mass_kg * 4 * hx * hx / 3, MIN_LINK_INERTIA_KG_M2)] * 3)}"/>'
                     f'<geom name="pad{k}" type="box" pos="{-hx} 0 0" size="{_fmt(pad.half_size_m)}" '
                     f'contype="{GRIP}" conaffinity="{GRIP}" friction="{pad.friction} 0.005 0.0001"/>'
                     f'<site name="wrist{k}"/></body>')
            break
        nxt = dh_placement(arm.links[i + 1])[1] if i + 1 < len(arm.links) else np.zeros(3)
        inertia = rod_inertia_kg_m2(link.mass_kg, float(np.linalg.norm(nxt)))
        Im, Dm = drive.motor_inertia_kg_m2[j], drive.motor_damping_n_m_s_rad[j]
        q, m = f"q{k}_{j}", f"m{k}_{j}"
        if flexible:
            body += (f'<body name="rotor{k}_{j}" {place}><inertial pos="0 0 0" mass="{ROTOR_BODY_KG}" '
                     f'diaginertia="{_fmt([ROTOR_BODY_INERTIA] * 3)}"/>'
                     f'<joint name="{m}" type="hinge" axis="0 0 1" armature="{Im}" damping="{Dm}"/></body>')
            tendons += (f'<fixed name="cable{k}_{j}" stiffness="{drive.stiffness_n_m_rad[j]}" '
                        f'damping="{drive.spring_damping_n_m_s_rad[j]}" springlength="0">'
                        f'<joint joint="{m}" coef="1"/><joint joint="{q}" coef="-1"/></fixed>')
            joint = f'<joint name="{q}" type="hinge" axis="0 0 1"/>'
        else:
            joint = f'<joint name="{q}" type="hinge" axis="0 0 1" armature="{Im}" damping="{Dm}"/>'
        body += (f'<body name="link{k}_{j}" {place}>{joint}'
                 f'<inertial pos="{_fmt(0.5 * nxt)}" mass="{link.mass_kg}" diaginertia="{_fmt([inertia] * 3)}"/>'
                 f'<geom type="capsule" fromto="0 0 0 {_fmt(nxt)}" size="0.008" contype="0" conaffinity="0"/>')
        closing += "</body>"
        j += 1
    return body + closing, tendons


def aerial_arms_mjcf(vehicles: list[tuple[VehicleModel, tuple[float, float, float], float]],
                     s: AerialArmsSetup, timestep_s: float, gravity_m_s2: float = GRAVITY_M_S2) -> str:
    """The scene: the ground, each platform (at rest on its landing gear at its start, heading
    its yaw) with its arm, the rod on its stand."""
    h, r = s.landing_gear_m, GEAR_RADIUS_M
    bodies, tendons = "", ""
    for k, (model, start, yaw) in enumerate(vehicles):
        arm_body, arm_tendons = _arm_bodies(k, s.arm, s.flexible)
        d = model.arm_length_m
        free = "" if s.fixed_base else f'<freejoint name="vehicle{k}"/>'
        gear = "".join(f'<geom type="sphere" size="{r}" pos="{_fmt(p)}" contype="{GROUND}" conaffinity="0"/>'
                       for p in ((d, 0, h - r), (-d, 0, h - r), (0, d, h - r), (0, -d, h - r)))
        bodies += (f'<body name="vehicle{k}" pos="{start[0]} {start[1]} {-h}" '
                   f'quat="{math.cos(yaw / 2)} 0 0 {math.sin(yaw / 2)}">{free}'
                   f'<inertial pos="{_fmt(s.platform_com_frd_m)}" mass="{model.mass_kg}" diaginertia="{_fmt(model.inertia_kg_m2)}"/>'
                   f'<geom type="box" size="{d} 0.03 0.02" contype="0" conaffinity="0"/>{gear}{arm_body}</body>')
        tendons += arm_tendons
    if s.rod is not None:
        rod = s.rod
        x, y, z = rod.start_ned_m
        bodies += (f'<body name="rod" pos="{x} {y} {z}"><freejoint name="rod"/>'
                   f'<geom name="rod" type="box" size="{rod.length_m / 2} {rod.width_m / 2} {rod.width_m / 2}" '
                   f'mass="{rod.mass_kg}" contype="{GRIP}" conaffinity="{GRIP | GROUND}" '
                   f'friction="{rod.friction} 0.005 0.0001"/></body>')
        top = -z - rod.width_m / 2  # the stand's height: the rod's underside
        if rod.stand and top > 0.0:
            bodies += (f'<geom name="stand" type="box" pos="{x} {y} {-top / 2}" '
                       f'size="{rod.stand_half_width_m} {rod.stand_half_width_m} {top / 2}" '
                       f'contype="{GROUND}" conaffinity="{GROUND}" friction="1 0.005 0.0001"/>')
    return f"""<mujoco model="aerial_arms">
  <option timestep="{timestep_s}" gravity="0 0 {gravity_m_s2}" cone="elliptic" impratio="{FRICTION_WEIGHT}"
          integrator="{s.integrator}"/>
  <default><geom solref="{CONTACT_TIME_CONSTANT_S} 1" solimp="0.95 0.99 0.0005" condim="4"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" quat="0 1 0 0" contype="{GROUND}" conaffinity="{GROUND}"/>
    {bodies}
  </worldbody>
  <tendon>{tendons}</tendon>
  <sensor>{"".join(f'<force name="wrist_force{k}" site="wrist{k}"/><torque name="wrist_torque{k}" site="wrist{k}"/>'
                   for k in range(len(vehicles)))}</sensor>
</mujoco>"""


@dataclass(frozen=True)
class JointState:
    """One arm's encoders: link side q (the joints) and motor side theta."""

    q_rad: np.ndarray
    q_dot_rad_s: np.ndarray
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray


class AerialArms:
    """The scene and its integrator; state in `self.data` and the rotor speeds `self.w`."""

    def __init__(self, vehicles: list[tuple[VehicleModel, tuple[float, float, float], float]], setup: AerialArmsSetup,
                 timestep_s: float, gravity_m_s2: float = GRAVITY_M_S2):
        self.setup = setup
        self.n = len(vehicles)
        self.n_joints = setup.arm.n_joints
        self.model = mujoco.MjModel.from_xml_string(aerial_arms_mjcf(vehicles, setup, timestep_s, gravity_m_s2))
        self.data = mujoco.MjData(self.model)
        self.P = np.array([quad.pack_params(v[0], gravity_m_s2) for v in vehicles])
        self._drag = self.P[:, [quad.P_DRAG_X, quad.P_DRAG_Y, quad.P_DRAG_Z]]
        self._rotor_decay = np.exp(-timestep_s / self.P[:, quad.P_TAU_M])[:, None]  # per step, exact for a held command
        self._torque_max = np.array(setup.arm.drive.torque_max_n_m)
        self.w = np.zeros((self.n, 4))
        self.t_s = 0.0
        jnt = self.model.joint
        self._free = [None if setup.fixed_base else (jnt(f"vehicle{k}").qposadr[0], jnt(f"vehicle{k}").dofadr[0])
                      for k in range(self.n)]
        self._bodies = [self.model.body(f"vehicle{k}").id for k in range(self.n)]

        def address(prefix: str, k: int) -> tuple[np.ndarray, np.ndarray]:
            names = [f"{prefix}{k}_{j}" for j in range(self.n_joints)]
            return (np.array([jnt(n).qposadr[0] for n in names]), np.array([jnt(n).dofadr[0] for n in names]))

        self._q = [address("q", k) for k in range(self.n)]
        self._m = [address("m", k) for k in range(self.n)] if setup.flexible else self._q
        for k in range(self.n):
            self.data.qpos[self._q[k][0]] = setup.initial_joints_rad
            self.data.qpos[self._m[k][0]] = setup.initial_joints_rad
        mujoco.mj_forward(self.model, self.data)
        self.torque_command = np.zeros((self.n, self.n_joints))
        self._command_t = np.full(self.n, -math.inf)
        self.hold_rad = np.array([setup.initial_joints_rad] * self.n, float)
        self.holding = np.ones(self.n, bool)
        self.motor_torque = np.zeros((self.n, self.n_joints))  # what the motors last applied
        sensor = self.model.sensor
        self._ft = [(sensor(f"wrist_force{k}").adr[0], sensor(f"wrist_torque{k}").adr[0]) for k in range(self.n)]
        self._rod = self.model.body("rod").id if setup.rod is not None else None
        self._pads = [self.model.geom(f"pad{k}").id for k in range(self.n)]
        self._wrists = [self.model.site(f"wrist{k}").id for k in range(self.n)]

    # --- inputs -------------------------------------------------------------------------------
    def command_torques(self, k: int, tau_n_m) -> None:
        """Arm k's motor torques (validated at the MAVLink boundary), clipped to the motors' limit."""
        self.torque_command[k] = np.clip(np.asarray(tau_n_m, float)[: self.n_joints], -self._torque_max, self._torque_max)
        self._command_t[k] = self.t_s

    def _drive_torques(self, k: int) -> np.ndarray:
        d = self.setup.arm.drive
        fresh = self.t_s - self._command_t[k] <= d.command_timeout_s
        theta, theta_dot = self.data.qpos[self._m[k][0]], self.data.qvel[self._m[k][1]]
        if fresh:
            self.holding[k] = False
            return self.torque_command[k]
        if not self.holding[k]:  # the commands stopped: hold where the motors are
            self.holding[k], self.hold_rad[k] = True, theta.copy()
        tau = d.hold_kp_n_m_rad * (self.hold_rad[k] - theta) - d.hold_kd_n_m_s_rad * theta_dot
        return np.clip(tau, -self._torque_max, self._torque_max)

    # --- the integrator -----------------------------------------------------------------------
    def step(self, w_cmd: np.ndarray, tau_ext_frd: np.ndarray, n_steps: int) -> None:
        """n_steps of MuJoCo with the rotor wrench and the motors' torques held over each, then
        the rotors' lag (exact for a held command)."""
        dt = self.model.opt.timestep
        for _ in range(n_steps):
            qfrc = self.data.qfrc_applied
            qfrc[:] = 0.0
            for k in range(self.n):
                tau = self.motor_torque[k] = self._drive_torques(k)
                qfrc[self._m[k][1]] = tau
                body = self._bodies[k]
                wrench = self._rotor_wrench_world(k, tau_ext_frd[k])  # at the rotors' centre, the body's origin
                mujoco.mj_applyFT(self.model, self.data, wrench[:3], wrench[3:], self.data.xpos[body], body, qfrc)
            mujoco.mj_step(self.model, self.data)
            self.t_s += dt
            self.w = w_cmd + (self.w - w_cmd) * self._rotor_decay

    def _rotor_wrench_world(self, k: int, tau_ext_frd) -> np.ndarray:
        p = self.P[k]
        T, tx, ty, tz = quad.rotor_wrench(self.w[k], p)
        R = self.data.xmat[self._bodies[k]].reshape(3, 3)
        f = np.array([0.0, 0.0, -T])
        m = np.array([tx, ty, tz]) + tau_ext_frd
        if self._free[k] is not None:  # the drag of a flying platform (body frame)
            va = self._free[k][1]
            f -= self._drag[k] * (R.T @ self.data.qvel[va:va + 3])
            m -= p[quad.P_DRAG_W] * self.data.qvel[va + 3:va + 6]
        return np.concatenate([R @ f, R @ m])

    # --- outputs ------------------------------------------------------------------------------
    def vehicle_state(self, k: int) -> np.ndarray:
        """Platform k as a `sitl.dynamics.quadrotor` state row."""
        x = np.zeros(quad.STATE_SIZE)
        x[13:17] = self.w[k]
        if self._free[k] is None:  # welded
            x[0:3], x[6:10] = self.data.xpos[self._bodies[k]], self.data.xquat[self._bodies[k]]
            return x
        qa, va = self._free[k]
        x[0:3] = self.data.qpos[qa:qa + 3]
        x[3:6] = self.data.qvel[va:va + 3]
        x[6:10] = self.data.qpos[qa + 3:qa + 7]
        x[10:13] = self.data.qvel[va + 3:va + 6]
        return x

    def joints(self, k: int) -> JointState:
        (qa, qv), (ma, mv) = self._q[k], self._m[k]
        d = self.data
        return JointState(d.qpos[qa].copy(), d.qvel[qv].copy(), d.qpos[ma].copy(), d.qvel[mv].copy())

    def wrist(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Arm k's wrist force [N] and torque [N m] in the sensor's (tool) frame, as MuJoCo's
        force/torque sensor reads them."""
        f, t = self._ft[k]
        return self.data.sensordata[f:f + 3].copy(), self.data.sensordata[t:t + 3].copy()

    def tool_ned(self, k: int) -> np.ndarray:
        return self.data.site_xpos[self._wrists[k]].copy()

    def rod_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The rod's centre (NED) and its quaternion (w x y z), if there is one."""
        if self._rod is None:
            return None
        return self.data.xpos[self._rod].copy(), self.data.xquat[self._rod].copy()

    def pad_contact_force_n(self, k: int) -> np.ndarray:
        """The contact force the rod exerts on pad k (world NED), as MuJoCo solved it."""
        return contact_force_on(self.model, self.data, self._pads[k])

    def mechanical_energy_j(self) -> float:
        """Kinetic + potential (gravity and the cables' springs), MuJoCo's own account."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])
