"""Paper 001's baselines and the position loop its method runs on (§3).

- `HierarchicalGains`: the position loop of the paper's ref. [21] (Liang, Fang, Sun et al.,
  IEEE TIE 2017). Its equations are not among our papers and the search tools did not
  find them; what is built is the structure its gains imply, as the issue directs: a PD
  position loop in force units with gravity and reference-acceleration feed-forward
  (ERRATA: ref. [21] includes (M + m) xi_r''),

      f = -K_p e - K_d e' + (M + m) g e3 + (M + m) xi_r'',   e = xi - xi_r

  (K_p = diag(1.0, 1.0, 1.2) N/m, K_d = diag(2.5, 2.5, 2.8) N s/m), the thrust vector f
  then flown by the geometric SO(3) attitude loop (K_R, K_Omega) in the autopilot
  (MC_ATT_CTRL = 2, sitl/autopilot/geometric_attitude.py). Tracking xi_D of the online
  trajectory correction instead of xi_r is the paper's method (its ablation).
- `SlidingModeGains`: f = -K_s s + (M + m) g e3 + (M + m) xi_r'', s = e' + alpha e (ERRATA: s is
  defined twice; this one), K_s = diag(2, 2, 3) N s/m, alpha = diag(4.5, 4.5, 4.0) 1/s.

Both are one law, `FeedForwardPd` (the sliding mode's -K_s (e' + alpha e) is a PD with
K_p = K_s alpha, K_d = K_s). M + m is the vehicle's and the payload's mass: the loops feed
forward the weight of both.
f goes to attitude and thrust by paper 000's eq. 20, as the other controllers' does.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from flightstack.schema import Real, Schema, described, real, vec3
from flightstack.control.base import GRAVITY_M_S2, Reference, VehicleParameters
from flightstack.control.thrust_vector import attitude_thrust, limit_tilt
from flightstack.estimation.eskf import StateEstimate
from flightstack.topics import AttitudeThrust

E3 = np.array([0.0, 0.0, 1.0])


class HierarchicalGains(Schema):
    """[companion.controller] kind = "hierarchical" (paper 001 §3, ref. [21])."""

    kind: Literal["hierarchical"] = "hierarchical"
    K_p: vec3(0.0, 1000.0) = described((1.0, 1.0, 1.2), unit="N/m")
    K_d: vec3(0.0, 1000.0) = described((2.5, 2.5, 2.8), unit="N s/m")
    tilt_max_deg: Real = real(35.0, ge=5.0, le=80.0, unit="deg")

    def pd(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.K_p), np.array(self.K_d)


class SlidingModeGains(Schema):
    """[companion.controller] kind = "sliding_mode" (paper 001 §3)."""

    kind: Literal["sliding_mode"] = "sliding_mode"
    K_s: vec3(0.0, 1000.0) = described((2.0, 2.0, 3.0), unit="N s/m")
    alpha: vec3(0.0, 1000.0) = described((4.5, 4.5, 4.0), unit="1/s")
    tilt_max_deg: Real = real(35.0, ge=5.0, le=80.0, unit="deg")

    def pd(self) -> tuple[np.ndarray, np.ndarray]:
        """-K_s s = -K_s (e' + alpha e): a PD with K_p = K_s alpha, K_d = K_s."""
        return np.array(self.K_s) * np.array(self.alpha), np.array(self.K_s)


class FeedForwardPd:
    """f = -K_p e - K_d e' + (M + m)(g e3 + xi_r''): the hierarchical loop, or the sliding mode
    through its equivalent gains (`SlidingModeGains.pd`). payload_mass_kg: m, fed forward with
    the vehicle's M."""

    def __init__(self, gains: HierarchicalGains | SlidingModeGains, vehicle: VehicleParameters,
                 payload_mass_kg: float = 0.0):
        self.g = gains
        self.vehicle = vehicle
        self.total_mass_kg = vehicle.mass_kg + payload_mass_kg
        self._K_p, self._K_d = gains.pd()

    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        """No state: the weight of vehicle and payload is fed forward."""

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust:
        e = estimate.position_enu_m - reference.position_enu_m
        e_dot = estimate.velocity_enu_m_s - reference.velocity_enu_m_s
        M = self.total_mass_kg
        f = -self._K_p * e - self._K_d * e_dot + M * (GRAVITY_M_S2 * E3 + reference.acceleration_enu_m_s2)
        f = limit_tilt(f, math.radians(self.g.tilt_max_deg), 0.2 * M * GRAVITY_M_S2)
        return attitude_thrust(f, reference.yaw_rad, self.vehicle)
