"""[companion.mission] kind = "dual_arm": paper 002's two flights and its three controllers.

task = "step" (§3.1): one arm, every joint stepped to step_target_rad from where it is, for
step_s. task = "transport" (§3.2): two vehicles facing each other along the world's north
(the rod's axis) move beside the rod for approach_s, their pads close on it for grip_s, then
the paper's 15 s: rise
(rise_s, up rise_m), cruise (cruise_s, north cruise_m), descent (descend_s, down
descend_m), under the task-space impedance with the contact force F_d. Gains default to
table 1's; what the paper does not give (M_bar, the sharing weight) is marked so."""

from __future__ import annotations

import math
import tomllib
from typing import Literal

from pydantic import ValidationInfo, model_validator

from flightstack.missions.arm_files import checked_arm_file
from flightstack.schema import Real, Schema, Text, described, real, vec3, vector

METHODS = ("nftsm", "pid", "smc")
STEP_20_DEG = (math.radians(20.0),) * 3
PER_JOINT = ("step_target_rad", "pid_kp", "pid_ki", "pid_kd", "smc_lambda", "smc_gamma_n_m", "nftsm_k1", "nftsm_k2",
             "nftsm_alpha", "nftsm_beta", "nftsm_c1", "nftsm_c2", "nftsm_h", "M_bar_kg_m2")


def torque_limits(arm_file) -> tuple[float, ...]:
    """The arm file's drive.torque_max_n_m: what controls = +-1 stands for on the wire."""
    with open(arm_file, "rb") as f:
        return tuple(float(v) for v in tomllib.load(f)["drive"]["torque_max_n_m"])


def pad_stiffness(arm_file) -> float:
    """The arm file's pad.stiffness_n_m (its compliant wrist; 0: rigid)."""
    with open(arm_file, "rb") as f:
        return float(tomllib.load(f).get("pad", {}).get("stiffness_n_m", 0.0))


class DualArmConfig(Schema):
    kind: Literal["dual_arm"] = "dual_arm"
    arm_model: Text = described(doc="a cable-driven arm file, configs/arms/<arm_model>.toml (with [drive])")
    task: Literal["step", "transport"] = described("transport", doc="§3.1's joint step or §3.2's transport")
    method: Literal["nftsm", "pid", "smc"] = described(
        "nftsm", doc="the joint controller: eq. 14 (with the impedance, eq. 15), PID eq. 22, saturated SMC eq. 23")
    # §3.1
    step_target_rad: vector(-math.pi, math.pi) = described(STEP_20_DEG, unit="rad", doc="theta(t) = 20 deg")
    step_s: Real = real(10.0, ge=1.0, le=600.0, unit="s")
    # table 1, controller 1 (eq. 22)
    pid_kp: vector(0.0, 1e4) = described((250.0, 200.0, 150.0), unit="N m/rad")
    pid_ki: vector(0.0, 1e4) = described((0.01, 0.01, 0.01), unit="N m/(rad s)")
    pid_kd: vector(0.0, 1e4) = described((50.0, 80.0, 75.0), unit="N m s/rad")
    # table 1, controller 2 (eq. 23)
    smc_lambda: vector(0.0, 1e3) = described((2.0, 2.0, 1.0), unit="1/s")
    smc_gamma_n_m: vector(0.0, 1e4) = described((10.0, 10.0, 8.0), unit="N m")
    smc_boundary: Real = real(0.5, ge=1e-4, le=100.0, unit="rad/s", doc="Delta, the boundary layer")
    # table 1, this paper's controller (eq. 8-15)
    nftsm_k1: vector(1e-6, 1e3) = described((0.3, 0.3, 0.2))
    nftsm_k2: vector(1e-6, 1e3) = described((0.2, 0.2, 0.1))
    nftsm_alpha: vector(1.0, 10.0) = described((2.0, 2.0, 2.0))
    nftsm_beta: vector(1.0, 2.0) = described((1.5, 1.5, 1.5), doc="1 < beta < 2")
    nftsm_c1: vector(0.0, 1e4) = described((0.5, 0.5, 0.4), unit="1/s^2")
    nftsm_c2: vector(0.0, 1e4) = described((1.0, 1.0, 1.0))
    nftsm_h: vector(0.0, 1.0) = described((0.1, 0.1, 0.1), doc="0 < h < 1")
    fal_p: Real = real(0.5, ge=0.01, le=0.99, doc="eq. 13's power on e' (= 2 - beta)")
    fal_delta: Real = real(0.1, ge=1e-4, le=0.99, doc="eq. 13's linear zone")
    impedance_M: vector(1e-3, 1e4) = described((10.0, 10.0), unit="kg", doc="M_m for (x, z)")
    impedance_B: vector(0.0, 1e5) = described((200.0, 200.0), unit="N s/m", doc="B_m")
    impedance_K: vector(0.0, 1e6) = described((1000.0, 1000.0), unit="N/m", doc="K_m")
    contact_force_n: Real = real(10.0, ge=0.0, le=200.0, unit="N", doc="F_d, along each pad's normal (§3.2)")
    # not in the paper (docs/dual_arm.md)
    M_bar_kg_m2: vector(1e-6, 1e3) = described((0.6, 0.6, 0.6), unit="kg m^2",
                                               doc="eq. 2's M_bar (not given): the drive's I_m")
    pad_reach_m: Real = real(0.12, ge=0.0, le=1.0, unit="m",
                             doc="how far from its start pose (x, z in the body) a pad's x_d may go to make "
                             "up for its vehicle's errors")
    release_s: Real | None = described(None, unit="s", doc="the paper's t at which the pads let go (F_d = 0, "
                                       "back to their start pose): the contact check (the rod must drop)")
    # §3.2's profile, after the approach and the grip (the paper starts with the pads on the rod)
    approach_s: Real = real(3.0, ge=0.5, le=600.0, unit="s",
                            doc="the vehicles move beside the rod (their formation), the arms held still")
    grip_s: Real = real(3.0, ge=0.1, le=60.0, unit="s", doc="the pads close on the rod, before the paper's t = 0")
    rise_s: Real = real(5.0, ge=0.5, le=600.0, unit="s")
    rise_m: Real = real(1.0, ge=0.0, le=100.0, unit="m")
    cruise_s: Real = real(5.0, ge=0.5, le=600.0, unit="s")
    cruise_m: Real = real(2.0, ge=-1e3, le=1e3, unit="m", doc="north, along the rod")
    descend_s: Real = real(5.0, ge=0.5, le=600.0, unit="s")
    descend_m: Real = real(1.0, ge=0.0, le=100.0, unit="m")
    rod_length_m: Real = real(0.8, ge=0.05, le=10.0, unit="m", doc="what the companion knows of the rod")
    rod_centre_enu_m: vec3(-1e4, 1e4) = described((0.0, 0.0, 1.0), unit="m",
                                                  doc="where the rod rests (the mocap frame): the task's pick-up point")

    @property
    def duration_s(self) -> float:
        """From the paper's t = 0 to the end."""
        return self.step_s if self.task == "step" else self.rise_s + self.cruise_s + self.descend_s

    @model_validator(mode="after")
    def _checks(self, info: ValidationInfo) -> "DualArmConfig":
        context = info.context or {}
        n_vehicles = context.get("n_vehicles")
        if self.task == "transport" and n_vehicles not in (None, 2):
            raise ValueError(f'task = "transport" carries the rod with 2 vehicles ([[vehicles]] lists {n_vehicles})')
        if "scenario_dir" not in context:
            return self
        path = checked_arm_file(self, PER_JOINT, context["scenario_dir"])
        try:
            torque_limits(path)
        except (KeyError, ValueError) as exc:
            raise ValueError(f"arm_model = {self.arm_model!r}: {path} has no [drive] torque_max_n_m ({exc})") from None
        return self
