"""A multirotor carrying an n-joint arm: the full floating-base multibody (paper 003's truth model).

Paper 003's eq. 4-7 are the quasi-static approximation its controller uses; this module does
not assume them: the platform and the arm's links are one articulated system, so the arm's
motion pushes back on the platform (reaction forces and torques) and its mass distribution
moves the centre of gravity. Built on Pinocchio (`pin`, the rigid-body library of the LAAS
and INRIA: the articulated-body algorithm, centre of mass and momentum exactly, in C++);
writing the recursive algorithms ourselves would be more code and less checked.

Frames: the world NED, the platform's body FRD (as the rest of the SITL). The arm is
described as paper 003 does, in its z-up body frame (FLU): modified Denavit-Hartenberg rows
(Craig: J_i from J_(i-1) by Rx(alpha) Tx(a) Rz(theta) Tz(d)), a base rotation and position
of J_0, link masses with centres of mass (the middle of each segment unless given), a fixed
last row for the tool, where the gripper's mass and a grasped load sit. The FLU
description is turned into FRD once, when the model is built.

State: Pinocchio's configuration q (position NED, quaternion x y z w of FRD in NED, joint
angles) and velocity v (the platform's linear and angular velocity in its body frame, joint
rates); rotor speeds w with the first-order lag of `sitl.dynamics.quadrotor`, which also
gives the rotors' wrench (paper 003 eq. 5-6). Joint servos: each joint's torque
tau = clamp(K_p (q_sp - q) - K_d q', +-tau_max), evaluated in every RK4 stage, q_sp moving
towards the command at no more than the rate limit, the motor's reflected inertia as the
joint's armature. Pure: state, inputs and parameters in, new state out.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from sitl.dynamics import quadrotor as quad
from sitl.dynamics.arm import FLU_TO_FRD, Arm, ArmLink, ServoLimits, dh_placement, rod_inertia_kg_m2

def _dh(link: ArmLink) -> pin.SE3:
    return pin.SE3(*dh_placement(link))


def _point_inertia(mass: float, com: np.ndarray, length: float) -> pin.Inertia:
    return pin.Inertia(mass, com, np.eye(3) * rod_inertia_kg_m2(mass, length))


class Manipulator:
    """The Pinocchio model of one platform with its arm, and its integrator."""

    def __init__(self, vehicle_model, arm: Arm, servo: ServoLimits = ServoLimits(), gravity_m_s2: float = 9.80665):
        self.vehicle = vehicle_model
        self.arm = arm
        self.servo = servo
        self.p = quad.pack_params(vehicle_model, gravity_m_s2)
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, gravity_m_s2]), np.zeros(3))  # NED: down is +z
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        model.appendBodyToJoint(root, pin.Inertia(vehicle_model.mass_kg, np.zeros(3),
                                                  np.diag(vehicle_model.inertia_kg_m2)), pin.SE3.Identity())
        # J_0 in the FRD body: the FLU description conjugated (R_frd = S R_flu, S = diag(1, -1, -1))
        placement = pin.SE3(FLU_TO_FRD @ arm.base_rotation_flu, FLU_TO_FRD @ arm.base_position_flu_m)
        parent, self.joint_ids, self._tool = root, [], None
        pending = pin.SE3.Identity()  # placements of fixed rows, folded into the next joint
        for i, link in enumerate(arm.links):
            step = placement * _dh(link) if i == 0 else _dh(link)
            nxt = _dh(arm.links[i + 1]).translation if i + 1 < len(arm.links) else np.zeros(3)
            com = np.asarray(link.com_flu_m, float) if link.com_flu_m is not None else 0.5 * nxt
            if link.revolute:
                parent = model.addJoint(parent, pin.JointModelRZ(), pending * step, f"joint{len(self.joint_ids) + 1}")
                self.joint_ids.append(parent)
                pending = pin.SE3.Identity()
                model.appendBodyToJoint(parent, _point_inertia(link.mass_kg, com, float(np.linalg.norm(nxt))),
                                        pin.SE3.Identity())
            else:  # a fixed row (the tool): its mass on the parent body, where the row puts it
                pending = pending * step
                tool = pending
                model.appendBodyToJoint(parent, _point_inertia(link.mass_kg, tool.act(com), 0.0), pin.SE3.Identity())
                self._tool = (parent, tool)
        if self._tool is None:
            self._tool = (parent, pin.SE3.Identity())
        model.armature[6:] = servo.armature_kg_m2
        self.model = model
        self.data = model.createData()
        self.grasped_kg = 0.0
        self._inertias = [pin.Inertia(I) for I in model.inertias]

    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @property
    def total_mass_kg(self) -> float:
        return float(sum(I.mass for I in self.model.inertias))

    def set_grasped_mass(self, mass_kg: float) -> None:
        """Attach (or release, 0) a point mass at the tool."""
        joint, tool = self._tool
        self.model.inertias[joint] = self._inertias[joint] + pin.Inertia(mass_kg, tool.translation, np.zeros((3, 3)))
        self.grasped_kg = mass_kg

    def neutral(self, p_ned=(0.0, 0.0, 0.0), joints=None) -> tuple[np.ndarray, np.ndarray]:
        q = pin.neutral(self.model)
        q[0:3] = p_ned
        if joints is not None:
            q[7:] = joints
        return q, np.zeros(self.model.nv)

    def centre_of_mass_ned(self, q: np.ndarray) -> np.ndarray:
        return pin.centerOfMass(self.model, self.data, q).copy()

    def tool_ned(self, q: np.ndarray) -> np.ndarray:
        joint, tool = self._tool
        pin.forwardKinematics(self.model, self.data, q)
        return (self.data.oMi[joint] * tool).translation.copy()

    def servo_torques(self, q: np.ndarray, v: np.ndarray, q_sp: np.ndarray) -> np.ndarray:
        s = self.servo
        return np.clip(s.kp_nm_rad * (q_sp - q[7:]) - s.kd_nm_s_rad * v[6:], -s.torque_max_nm, s.torque_max_nm)

    def acceleration(self, q, v, w_rotor, joint_torques, tau_ext_frd=np.zeros(3)) -> np.ndarray:
        """ABA: the generalised acceleration under the rotors' wrench (body FRD, at the platform's
        origin), the joint torques and gravity; drag of the platform as in the quadrotor model."""
        T, tx, ty, tz = quad.rotor_wrench(w_rotor, self.p)
        v_lin, omega = v[0:3], v[3:6]
        drag = -np.array([self.p[quad.P_DRAG_X], self.p[quad.P_DRAG_Y], self.p[quad.P_DRAG_Z]]) * v_lin
        tau = np.zeros(self.model.nv)
        tau[0:3] = np.array([0.0, 0.0, -T]) + drag
        tau[3:6] = np.array([tx, ty, tz]) - self.p[quad.P_DRAG_W] * omega + np.asarray(tau_ext_frd)
        tau[6:] = joint_torques
        return pin.aba(self.model, self.data, q, v, tau)

    def step(self, q, v, w_rotor, w_cmd, q_sp, dt: float, tau_ext_frd=np.zeros(3)):
        """One RK4 step of (q, v) with the rotor wrench held over it, then the rotors' lag (exact
        for a held command). Returns new (q, v, w_rotor)."""

        def f(q_, v_):
            return v_, self.acceleration(q_, v_, w_rotor, self.servo_torques(q_, v_, q_sp), tau_ext_frd)

        k1q, k1v = f(q, v)
        q2 = pin.integrate(self.model, q, 0.5 * dt * k1q)
        k2q, k2v = f(q2, v + 0.5 * dt * k1v)
        q3 = pin.integrate(self.model, q, 0.5 * dt * k2q)
        k3q, k3v = f(q3, v + 0.5 * dt * k2v)
        q4 = pin.integrate(self.model, q, dt * k3q)
        k4q, k4v = f(q4, v + dt * k3v)
        q_new = pin.integrate(self.model, q, dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q))
        v_new = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        decay = math.exp(-dt / self.p[quad.P_TAU_M])
        w_new = w_cmd + (w_rotor - w_cmd) * decay
        return q_new, v_new, w_new

    def servo_setpoint(self, q_sp: np.ndarray, q_cmd: np.ndarray, dt: float) -> np.ndarray:
        """The servo's internal setpoint moved towards the commanded angles at the rate limit."""
        step = self.servo.rate_max_rad_s * dt
        return q_sp + np.clip(np.asarray(q_cmd) - q_sp, -step, step)

    def rest_on_ground(self, q: np.ndarray, v: np.ndarray, w_rotor: np.ndarray, ground_z_m: float):
        """The platform's landing gear on flat ground (its origin at most at ground_z, NED): as the
        quadrotor's contact, inelastic; at rest (level, still) while the rotors lift less than the
        whole system's weight. The arm itself does not touch the ground (the gear is taller)."""
        if q[2] < ground_z_m:
            return q, v
        q, v = q.copy(), v.copy()
        q[2] = ground_z_m
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        v_ned = R @ v[0:3]
        v_ned[2] = min(v_ned[2], 0.0)
        T = quad.rotor_wrench(w_rotor, self.p)[0]
        if T * R[2, 2] < self.total_mass_kg * float(self.model.gravity.linear[2]):
            yaw = math.atan2(R[1, 0], R[0, 0])
            q[3:7] = [0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)]
            v[0:6] = 0.0
            return q, v
        v[0:3] = R.T @ v_ned
        return q, v

    def vehicle_state(self, q: np.ndarray, v: np.ndarray, w_rotor: np.ndarray) -> np.ndarray:
        """The platform as a `sitl.dynamics.quadrotor` state row (position, NED velocity,
        quaternion w x y z, body rates, rotor speeds), for the sensors, autopilot and logs."""
        x = np.zeros(quad.STATE_SIZE)
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        x[0:3], x[3:6] = q[0:3], R @ v[0:3]
        x[6:10] = (q[6], q[3], q[4], q[5])
        x[10:13], x[13:17] = v[3:6], w_rotor
        return x
