"""[companion.mission] kind = "swing": paper 001's transport by one vehicle (z-up ENU, the mocap
origin): xi_r = start + A (1 - exp(-c t^2)) per axis (simulations 1-3)."""

from __future__ import annotations

from typing import Literal

from pydantic import ValidationInfo, model_validator

from flightstack.control.trajectory_correction import CorrectionGains
from flightstack.estimation.swing_ekf import SwingNoise
from flightstack.schema import Bool, Int, Real, Schema, described, integer, real, vec3


class SwingConfig(Schema):
    kind: Literal["swing"] = "swing"
    payload_mass_kg: Real = real(ge=0.001, le=100.0, unit="kg", doc="m")
    cable_length_m: Real = real(ge=0.05, le=20.0, unit="m", doc="l")
    start_m: vec3(-1e4, 1e4) = described(unit="m", doc="xi_r(0)")
    amplitude_m: vec3(-1e3, 1e3) = described(unit="m", doc="A = xi_r(inf) - xi_r(0)")
    rate_per_s2: vec3(0.001, 100.0) = described(unit="1/s^2", doc="c of 1 - exp(-c t^2)")
    duration_s: Real = real(20.0, ge=1.0, le=3600.0, unit="s", doc="of the paper's reference, from t = 0")
    approach_s: Real = real(4.0, ge=0.5, le=600.0, unit="s", doc="from the takeoff hold to xi_r(0)")
    settle_s: Real = real(6.0, ge=0.0, le=600.0, unit="s",
                          doc="at xi_r(0), the swing damped by the correction, before t = 0")
    correction: Bool = described(True, doc="track the corrected xi_D (eq. 4-8) after t = 0")
    gamma_x: Real = real(1.0, ge=0.01, le=100.0)
    gamma_theta: Real = real(4.0, ge=0.0, le=100.0)
    cable_noise_deg: Real = real(0.5, ge=0.01, le=30.0, unit="deg", doc="the cable-direction sensor's")
    payload_sys_id: Int = integer(0, ge=0, le=255, doc="0: N + 1")
    swing_accel_noise_m_s2: Real = real(0.3, ge=0.0, le=100.0, unit="m/s^2")
    swing_noise_rad_s2: Real = real(0.5, ge=0.0, le=100.0, unit="rad/s^2")

    @property
    def correction_gains(self) -> CorrectionGains:
        return CorrectionGains(self.gamma_x, self.gamma_theta)

    @property
    def swing_noise(self) -> SwingNoise:
        return SwingNoise(self.swing_accel_noise_m_s2, self.swing_noise_rad_s2)

    @model_validator(mode="after")
    def _one_vehicle(self, info: ValidationInfo) -> "SwingConfig":
        n = (info.context or {}).get("n_vehicles")
        if n is not None and n != 1:
            raise ValueError(f'kind = "swing" flies one vehicle ([[vehicles]] lists {n})')
        return self
