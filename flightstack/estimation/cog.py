"""Centre of gravity of a multirotor with an arm, and the grasped mass (paper 003 §3, eq. 3, 8-12).

Body frame B z-up (FLU; paper 003's). An arm of n links in modified Denavit-Hartenberg form
(Craig; eq. 3): frame J_i from J_(i-1) by Rx(alpha_(i-1)) Tx(a_(i-1)) Rz(theta_i) Tz(d_i),
theta_i = q_i + theta_offset_i for a revolute link, theta_offset_i for a fixed one (the tool);
J_0 in B by the base transform (eq. 2, ERRATA's fix). Each link has a mass and a centre of
mass in its own frame; a grasped mass m_d sits at the tool (the last frame).

    p_i = R_Ji p_ci + o_Ji                                   (eq. 8, in B)
    r_G = (sum_i m_i p_i + m_d p_T) / (m_0 + sum_i m_i + m_d)   (eq. 9; the platform m_0 at B's origin)

The grasped mass from the collective thrust (eq. 10-11 with ERRATA's g): in hover
u_1 = (m_0 + sum m_i + m_d) g; generalised to a flying vehicle, least squares on
u_1 cos(phi) cos(theta) = M_tot (g + z''), M_tot = M + m_d with M the known mass.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class DhLink:
    alpha_prev_rad: float
    a_prev_m: float
    d_m: float
    theta_offset_rad: float
    mass_kg: float
    com_m: tuple[float, float, float] | None = None  # in the link's frame; None: mid-segment
    revolute: bool = True


@dataclass(frozen=True)
class ArmModel:
    name: str
    platform_mass_kg: float
    base_rotation: np.ndarray  # J_0 in B
    base_position_m: np.ndarray
    links: tuple[DhLink, ...]

    @property
    def n_joints(self) -> int:
        return sum(1 for link in self.links if link.revolute)

    @property
    def mass_kg(self) -> float:
        """m_0 + sum m_i: everything but a grasped load."""
        return self.platform_mass_kg + sum(link.mass_kg for link in self.links)


def dh_transform(alpha_prev: float, a_prev: float, d: float, theta: float) -> np.ndarray:
    """Eq. 3: the 4x4 transform of J_i in J_(i-1)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha_prev), math.sin(alpha_prev)
    return np.array([[ct, -st, 0.0, a_prev],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0.0, 0.0, 0.0, 1.0]])


def link_frames(arm: ArmModel, q: np.ndarray) -> list[np.ndarray]:
    """The 4x4 poses of J_1 .. J_n in B for joint angles q (one per revolute link)."""
    q = np.asarray(q, float)
    if len(q) != arm.n_joints:
        raise ValueError(f"{arm.name} has {arm.n_joints} joints, got {len(q)} angles")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = arm.base_rotation, arm.base_position_m
    frames, k = [], 0
    for link in arm.links:
        theta = link.theta_offset_rad
        if link.revolute:
            theta += q[k]
            k += 1
        T = T @ dh_transform(link.alpha_prev_rad, link.a_prev_m, link.d_m, theta)
        frames.append(T)
    return frames


def link_centres_of_mass(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """p_i (n, 3) in B (eq. 8): the given centre of mass, or the middle of the segment to the
    next frame's origin (the last link's: its own origin, the tool point)."""
    frames = link_frames(arm, q)
    centres = []
    for i, (link, T) in enumerate(zip(arm.links, frames)):
        if link.com_m is not None:
            centres.append(T[:3, :3] @ np.asarray(link.com_m) + T[:3, 3])
        elif i + 1 < len(frames):
            centres.append(0.5 * (T[:3, 3] + frames[i + 1][:3, 3]))
        else:
            centres.append(T[:3, 3])
    return np.array(centres)


def centre_of_gravity(arm: ArmModel, q: np.ndarray, grasped_kg: float = 0.0) -> np.ndarray:
    """r_G in B (eq. 9, 12): the whole system's, with a grasped mass at the tool."""
    p = link_centres_of_mass(arm, q)
    m = np.array([link.mass_kg for link in arm.links])
    tool = link_frames(arm, q)[-1][:3, 3]
    return (m @ p + grasped_kg * tool) / (arm.mass_kg + grasped_kg)


def centre_of_gravity_sigma(arm: ArmModel, q: np.ndarray, grasped_kg: float, grasped_sigma_kg: float) -> np.ndarray:
    """The standard deviation of r_G (per axis, in B) that the grasped mass's uncertainty gives:
    d r_G / d m_d = (p_T - r_G) / (M + m_d) (the joint angles are taken as exact)."""
    tool = link_frames(arm, q)[-1][:3, 3]
    r_G = centre_of_gravity(arm, q, grasped_kg)
    return np.abs(tool - r_G) / (arm.mass_kg + grasped_kg) * grasped_sigma_kg


def load_arm(path: Path) -> ArmModel:
    """An arm file (configs/arms/*.toml), validated."""
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    where = str(path)
    R = np.array(doc.get("base_rotation", np.eye(3).tolist()), float)
    if R.shape != (3, 3) or np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0.0:
        raise ValueError(f"{where}: base_rotation must be a rotation (orthonormal, det +1; ERRATA: eq. 2 is not)")
    links = []
    for i, t in enumerate(doc.get("links", [])):
        mass = float(t["mass_kg"])
        if not 0.0 <= mass <= 100.0:
            raise ValueError(f"{where}: links[{i}].mass_kg = {mass} is out of range (allowed 0 .. 100 kg)")
        links.append(DhLink(float(t["alpha_prev_rad"]), float(t["a_prev_m"]), float(t["d_m"]),
                            float(t.get("theta_offset_rad", 0.0)), mass,
                            tuple(t["com_m"]) if "com_m" in t else None, bool(t.get("revolute", True))))
    if not links:
        raise ValueError(f"{where}: [[links]] must list the arm's links")
    return ArmModel(str(doc.get("name", path.stem)), float(doc["platform_mass_kg"]), R,
                    np.array(doc.get("base_position_m", [0.0, 0.0, 0.0]), float), tuple(links))


class GraspedMassEstimator:
    """m_d by least squares on u_1 cos(phi) cos(theta) = (M + m_d)(g + z''), re-estimated when the
    load changes: a short window's estimate departing from the long one's by more than
    `change_sigmas` of their difference's spread restarts the long one from the short."""

    def __init__(self, known_mass_kg: float, thrust_noise_n: float, short_window: int = 50,
                 change_sigmas: float = 5.0):
        self.M = known_mass_kg
        self.sigma_u = thrust_noise_n
        self.short = short_window
        self.change_sigmas = change_sigmas
        self._w: list[float] = []  # regressors g + z''
        self._y: list[float] = []  # u_1 cos(phi) cos(theta)
        self.changes = 0

    @staticmethod
    def _fit(w: np.ndarray, y: np.ndarray) -> tuple[float, float]:
        ww = float(w @ w)
        return float(w @ y) / ww, 1.0 / ww  # total mass, its variance per sigma_u^2

    def update(self, thrust_n: float, tilt_cos: float, z_acc_m_s2: float = 0.0) -> None:
        self._w.append(GRAVITY_M_S2 + z_acc_m_s2)
        self._y.append(thrust_n * tilt_cos)
        if len(self._w) < 2 * self.short:
            return
        w, y = np.array(self._w), np.array(self._y)
        long_m, long_v = self._fit(w, y)
        short_m, short_v = self._fit(w[-self.short:], y[-self.short:])
        spread = self.sigma_u * math.sqrt(max(short_v - long_v, 1e-30))
        if abs(short_m - long_m) > self.change_sigmas * spread:
            self._w, self._y = self._w[-self.short:], self._y[-self.short:]
            self.changes += 1

    @property
    def estimate_kg(self) -> float:
        """m_d (nan before any sample)."""
        if not self._w:
            return math.nan
        return self._fit(np.array(self._w), np.array(self._y))[0] - self.M

    @property
    def sigma_kg(self) -> float:
        if not self._w:
            return math.inf
        return self.sigma_u * math.sqrt(self._fit(np.array(self._w), np.array(self._y))[1])
