"""An arm's description (`configs/arms/*.toml`, modified DH in the arm's base frame FLU) and its
servos' limits: data, read without the multibody library (`sitl.dynamics.manipulator` builds
the Pinocchio model from it, `sitl.dynamics.aerial_arms` the MuJoCo one), and the geometry
both take from it."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])  # the arm files' body frame (z-up) to the SITL's
MIN_LINK_INERTIA_KG_M2 = 1e-6


@dataclass(frozen=True)
class ServoLimits:
    kp_nm_rad: float = 20.0  # stiff: the arm's own gravity torque (up to ~0.7 N m) sags it < 2 deg
    kd_nm_s_rad: float = 0.5
    torque_max_nm: float = 1.5
    rate_max_rad_s: float = 2.0
    # the motor's inertia seen through the gearbox (a hobby servo: ~1e-7 kg m^2 times a ~250:1
    # reduction squared): it dominates the light links' and keeps the servo loop well posed
    armature_kg_m2: float = 5e-3


@dataclass(frozen=True)
class ArmLink:
    alpha_prev_rad: float
    a_prev_m: float
    d_m: float
    theta_offset_rad: float
    mass_kg: float
    com_flu_m: tuple[float, float, float] | None
    revolute: bool


def dh_placement(link: "ArmLink") -> tuple[np.ndarray, np.ndarray]:
    """Rx(alpha) Tx(a) Rz(theta_offset) Tz(d): J_i's rotation and origin in J_(i-1) at zero
    joint angle (modified DH, Craig)."""
    ca, sa = math.cos(link.alpha_prev_rad), math.sin(link.alpha_prev_rad)
    ct, st = math.cos(link.theta_offset_rad), math.sin(link.theta_offset_rad)
    R = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]) @ np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
    return R, np.array([link.a_prev_m, 0.0, 0.0]) + R @ np.array([0.0, 0.0, link.d_m])


def rod_inertia_kg_m2(mass_kg: float, length_m: float) -> float:
    """A link as a slender rod of its segment's length about its centre, the same about every
    axis (a floor keeps the multibody algorithms regular)."""
    return max(mass_kg * length_m * length_m / 12.0, MIN_LINK_INERTIA_KG_M2)


@dataclass(frozen=True)
class Arm:
    name: str
    base_rotation_flu: np.ndarray
    base_position_flu_m: np.ndarray
    links: tuple[ArmLink, ...]


def load_arm(path: Path) -> Arm:
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    R = np.array(doc["base_rotation"], float)
    if R.shape != (3, 3) or np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0.0:
        raise ValueError(f"{path}: base_rotation must be a rotation (orthonormal, det +1)")
    links = tuple(ArmLink(float(t["alpha_prev_rad"]), float(t["a_prev_m"]), float(t["d_m"]),
                          float(t.get("theta_offset_rad", 0.0)), float(t["mass_kg"]),
                          tuple(t["com_m"]) if "com_m" in t else None, bool(t.get("revolute", True)))
                  for t in doc["links"])
    return Arm(str(doc.get("name", path.stem)), R, np.array(doc.get("base_position_m", [0, 0, 0]), float), links)


@dataclass(frozen=True)
class CableDrive:
    """Paper 002 eq. 1's cable drive per joint (an arm file's [drive] table): the motor side
    (I_m, D_m) coupled to the link side by the cables' stiffness K and damping D_k; the motor's
    torque limit; the position hold it falls back to without torque commands."""

    motor_inertia_kg_m2: tuple[float, ...]
    motor_damping_n_m_s_rad: tuple[float, ...]
    stiffness_n_m_rad: tuple[float, ...]
    spring_damping_n_m_s_rad: tuple[float, ...]
    torque_max_n_m: tuple[float, ...]
    command_timeout_s: float = 0.1
    hold_kp_n_m_rad: float = 150.0
    hold_kd_n_m_s_rad: float = 30.0


@dataclass(frozen=True)
class Pad:
    """The gripper's pad (an arm file's [pad] table): a box behind the tool point, its face there."""

    half_size_m: tuple[float, float, float] = (0.005, 0.03, 0.03)
    friction: float = 0.6
    # a compliant wrist: the pad on a slide along its normal, sprung (0: rigid)
    stiffness_n_m: float = 0.0
    damping_n_s_m: float = 0.0
    travel_m: float = 0.02


@dataclass(frozen=True)
class CableDrivenArm:
    arm: Arm
    drive: CableDrive
    pad: Pad

    @property
    def n_joints(self) -> int:
        return sum(1 for link in self.arm.links if link.revolute)


def load_cable_driven_arm(path: Path) -> CableDrivenArm:
    """An arm file with a [drive] table (paper 002), checked: one positive value per joint."""
    arm = load_arm(path)
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    if "drive" not in doc:
        raise ValueError(f"{path}: [drive] is missing (an arm driven through cables needs it)")
    n = sum(1 for link in arm.links if link.revolute)
    t = dict(doc["drive"])
    per_joint = ("motor_inertia_kg_m2", "motor_damping_n_m_s_rad", "stiffness_n_m_rad",
                 "spring_damping_n_m_s_rad", "torque_max_n_m")
    for key in per_joint:
        values = t.get(key)
        low = 0.0 if "damping" in key else 1e-9  # dampings may be 0; inertia, stiffness and limit not
        if not isinstance(values, list) or len(values) != n or not all(low <= float(v) <= 1e6 for v in values):
            raise ValueError(f"{path}: drive.{key} = {values!r}: must list {n} values in [{low:g}, 1e6]")
        t[key] = tuple(float(v) for v in values)
    for key in ("command_timeout_s", "hold_kp_n_m_rad", "hold_kd_n_m_s_rad"):
        if key in t and not 0.0 < float(t[key]) <= 1e6:
            raise ValueError(f"{path}: drive.{key} = {t[key]!r}: allowed (0, 1e6]")
    unknown = set(t) - set(CableDrive.__dataclass_fields__)
    if unknown:
        raise ValueError(f"{path}: drive: unknown keys {sorted(unknown)}")
    p = doc.get("pad", {})
    pad = Pad(tuple(float(v) for v in p.get("half_size_m", Pad.half_size_m)), float(p.get("friction", Pad.friction)),
              *(float(p.get(k, getattr(Pad, k))) for k in ("stiffness_n_m", "damping_n_s_m", "travel_m")))
    if len(pad.half_size_m) != 3 or min(pad.half_size_m) <= 0.0 or not 0.0 < pad.friction <= 5.0 or not (
            0.0 <= pad.stiffness_n_m <= 1e6 and 0.0 <= pad.damping_n_s_m <= 1e4 and 0.0 < pad.travel_m <= 0.5):
        raise ValueError(f"{path}: pad: half_size_m must be 3 positive lengths, friction in (0, 5], stiffness_n_m "
                         "in [0, 1e6], damping_n_s_m in [0, 1e4], travel_m in (0, 0.5]")
    return CableDrivenArm(arm, CableDrive(**t), pad)
