"""An arm's description (`configs/arms/*.toml`, modified DH in the arm's base frame FLU) and its
servos' limits: data, read without the multibody library (`sitl.dynamics.manipulator` builds
the model from it)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np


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
