"""[companion.mission] kind = "manipulator": paper 003's flight (z-up ENU, the mocap origin):
eq. 30's trajectory xi_d = center + A cos(omega t + phase) per axis, eq. 29's joints
theta_i = rate_i t + offset_i."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import ValidationInfo, model_validator

from flightstack.missions.arm_files import checked_arm_file
from flightstack.schema import Real, Schema, Text, described, real, vec3, vector

COMPENSATION = {"off": 0, "filtered": 1, "unfiltered": 2}  # BST_COMP


class ManipulatorConfig(Schema):
    kind: Literal["manipulator"] = "manipulator"
    arm_model: Text = described(doc="an arm file, configs/arms/<arm_model>.toml")
    center_m: vec3(-1e4, 1e4) = described((0.0, 0.0, 3.0), unit="m")
    amplitude_m: vec3(-1e3, 1e3) = described((2.0, 4.0, 3.0), unit="m")
    omega_rad_s: vec3(0.0, 100.0) = described((0.02 * math.pi, 0.02 * math.pi, 0.04 * math.pi), unit="rad/s")
    phase_rad: vec3(-10.0, 10.0) = described((0.0, -0.5 * math.pi, 0.0), unit="rad")
    duration_s: Real = real(100.0, ge=1.0, le=3600.0, unit="s")
    approach_s: Real = real(10.0, ge=0.5, le=600.0, unit="s", doc="from the takeoff hold to xi_d(0)")
    joint_rate_rad_s: vector(-100.0, 100.0) = described(
        (0.01 * math.pi, -0.01 * math.pi, 0.01 * math.pi, 0.02 * math.pi), unit="rad/s", doc="one per joint")
    joint_offset_rad: vector(-100.0, 100.0) = described(
        (-0.5 * math.pi, 0.5 * math.pi, -0.5 * math.pi, 0.0), unit="rad", doc="one per joint")
    compensation: Literal["filtered", "off", "unfiltered"] = described(
        "filtered", doc="the autopilot's (BST_COMP 1, 0, 2) and the position loop's (off: none)")
    thrust_noise_n: Real = real(0.1, ge=1e-4, le=100.0, unit="N", doc="for the grasped-mass estimate")
    cog_rate_hz: Real = real(50.0, ge=1.0, le=500.0, unit="Hz", doc="joint commands and r_G to the autopilot")

    @model_validator(mode="after")
    def _arm(self, info: ValidationInfo) -> "ManipulatorConfig":
        context = info.context or {}
        if context.get("n_vehicles") not in (None, 1):
            raise ValueError(f'kind = "manipulator" flies one vehicle ([[vehicles]] lists {context["n_vehicles"]})')
        if "scenario_dir" not in context:
            return self
        checked_arm_file(self, ("joint_rate_rad_s", "joint_offset_rad"), context["scenario_dir"])
        return self
