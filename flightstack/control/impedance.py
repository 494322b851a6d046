"""Paper 002's task-space impedance for one planar arm (eq. 3-6), giving the joint-space
references that the joint controllers (`flightstack.control.joint_laws`) track.

The task space: paper 002 writes x_i in R^2 (fig. 7: the end effector's x and z) for a
3-joint arm and J in R^(4x4) for two arms, which does not square (a 2x3 Jacobian per arm has
no inverse). Resolved (docs/dual_arm.md): the task is (x, z, phi) in the arm's plane, phi
the tool's angle, so J_i is 3x3 and eq. 6's J^-1 exists away from singular poses; x and z
carry table 1's impedance (M_m, B_m, K_m) and the contact force, phi the same natural
frequency and damping with no force (the pad kept square to the rod).

Eq. 4 is integrated as a reference model (the compliant frame x_c, as position-based
impedance control does; the printed eq. 6 also drops the dots of x_d'' and x_d'):

    x_c'' = x_d'' + M_m^-1 [B_m (x_d' - x_c') + K_m (x_d - x_c) + F_d - F]

F the contact force the end effector exerts on the environment (the wrist sensor's reading
less the pad's weight), F_d its desired value: with F = F_d the arm is at x_d. (Eq. 3 as printed,
"= F - F_d", has the opposite sign to eq. 4: it would push away from a contact that gives less
force than F_d; eq. 4's is the one that regulates.) Then
q_c' = J(q_c)^-1 (x_c' + k_ik (x_c - f(q_c))) (differential inverse kinematics with drift
correction), q_c'' = J^-1 (x_c'' - J' q_c') (eq. 6, J' from the last period's J). With the
joints tracking q_c the arm obeys eq. 3. Frames: the body B (z-up, FLU) of the arm file; x along B's x, z along its z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.estimation.cog import ArmModel, link_frames

IK_GAIN_1_S = 50.0


def task_pose(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """(x, z, phi): the tool point's x and z in B and the angle of the tool's x axis in B's
    x-z plane (from B's x, towards B's -z: a hanging arm's tool points down at phi = pi/2)."""
    return tool_task_pose(link_frames(arm, q)[-1])


def tool_task_pose(T: np.ndarray) -> np.ndarray:
    """task_pose from the tool's 4x4 pose in B."""
    axis = T[:3, 0]
    return np.array([T[0, 3], T[2, 3], np.arctan2(-axis[2], axis[0])])


def task_jacobian(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """d(x, z, phi)/dq from one pass of the kinematics: joint j turns the tool point about its
    axis z_j through its origin p_j (z_j x (p - p_j)) and the tool's x axis a (z_j x a), of
    which phi = atan2(-a_z, a_x) takes the part in B's x-z plane."""
    frames = link_frames(arm, q)
    tool = frames[-1]
    p, a = tool[:3, 3], tool[:3, 0]
    joints = [T for T, link in zip(frames, arm.links) if link.revolute]
    J = np.zeros((3, len(joints)))
    for j, T in enumerate(joints):
        z = T[:3, 2]
        dp, da = np.cross(z, p - T[:3, 3]), np.cross(z, a)
        J[:, j] = (dp[0], dp[2], (-a[0] * da[2] + a[2] * da[0]) / (a[0] ** 2 + a[2] ** 2))
    return J


@dataclass(frozen=True)
class ImpedanceGains:
    """Table 1: M_m, B_m, K_m for (x, z); the tool angle's row the same per unit inertia."""

    M_m: np.ndarray  # (2,)
    B_m: np.ndarray
    K_m: np.ndarray

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, B, K) for (x, z, phi): phi with unit inertia and x's B/M, K/M."""
        M, B, K = (np.asarray(v, float) for v in (self.M_m, self.B_m, self.K_m))
        return np.append(M, 1.0), np.append(B, B[0] / M[0]), np.append(K, K[0] / M[0])


@dataclass(frozen=True)
class JointReference:
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray


class ImpedanceModel:
    """Eq. 4 integrated at the control period, and its joint-space image (eq. 5-6)."""

    def __init__(self, arm: ArmModel, gains: ImpedanceGains, q0: np.ndarray):
        self.arm = arm
        self.M, self.B, self.K = gains.rows()
        self.q_c = np.asarray(q0, float).copy()
        self.q_c_dot = np.zeros_like(self.q_c)
        self.x_c = task_pose(arm, self.q_c)
        self.x_c_dot = np.zeros(3)
        self._J = task_jacobian(arm, self.q_c)

    def step(self, dt_s: float, x_d: np.ndarray, x_d_dot: np.ndarray, x_d_ddot: np.ndarray,
             F: np.ndarray, F_d: np.ndarray) -> JointReference:
        """Advance the compliant frame by dt_s (semi-implicit Euler) under the contact force F
        (x, z; N) and return the joint references."""
        F3, Fd3 = np.append(F, 0.0), np.append(F_d, 0.0)
        x_c_ddot = x_d_ddot + (self.B * (x_d_dot - self.x_c_dot) + self.K * (x_d - self.x_c) + Fd3 - F3) / self.M
        self.x_c_dot = self.x_c_dot + dt_s * x_c_ddot
        self.x_c = self.x_c + dt_s * self.x_c_dot
        J = task_jacobian(self.arm, self.q_c)
        drift = self.x_c - task_pose(self.arm, self.q_c)
        self.q_c_dot = np.linalg.solve(J, self.x_c_dot + IK_GAIN_1_S * drift)
        self.q_c = self.q_c + dt_s * self.q_c_dot
        J_dot = (J - self._J) / dt_s
        self._J = J
        q_ddot = np.linalg.solve(J, x_c_ddot - J_dot @ self.q_c_dot)
        return JointReference(self.q_c.copy(), self.q_c_dot.copy(), q_ddot)
