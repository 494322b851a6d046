"""Paper 003's position loop with centre-of-gravity compensation (eq. 13-16, gains of §5.2).

z-up world. The commanded acceleration of the platform's origin (eq. 14 as printed, which
works; ERRATA: eq. 13 and 14 disagree):

    U = K_dd xi_d'' + K_d (xi_d' - xi') + K_p (xi_d - xi)     (K_p 0.25, K_d 2, K_dd 0.001)

The thrust accelerates the centre of gravity, r_G from the origin: xi_G'' = xi'' + R (Omega' x
r_G + Omega x (Omega x r_G)), so the force is f = M (U + a + g e3) with a = R (Omega x (Omega
x r_G)) (the paper's a_i of eq. 7 and 17, body-frame terms rotated to the world as ERRATA
says; Omega' x r_G left out, the rates being slow and their derivative noisy; the Coriolis
terms of eq. 17 belong to its body-frame velocities, which a world-frame loop does not use).
M = the arm system's mass plus the estimated grasped mass. f goes to attitude and thrust by
eq. 15-16 (paper 000's eq. 20 is the same map). Uncompensated: a = 0 and M = VEH_MASS, the
known mass without the grasped one's estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightstack.control.base import GRAVITY_M_S2, Reference, VehicleParameters
from flightstack.control.thrust_vector import attitude_thrust, limit_tilt
from flightstack.estimation.eskf import StateEstimate, rotation
from flightstack.topics import AttitudeThrust

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class CogPdGains:
    K_p: tuple[float, float, float] = (0.25, 0.25, 0.25)
    K_d: tuple[float, float, float] = (2.0, 2.0, 2.0)
    K_dd: tuple[float, float, float] = (0.001, 0.001, 0.001)
    tilt_max_deg: float = 35.0


class CogCompensatedPd:
    def __init__(self, gains: CogPdGains, vehicle: VehicleParameters):
        self.g = gains
        self.vehicle = vehicle
        self._K_p, self._K_d, self._K_dd = (np.array(k) for k in (gains.K_p, gains.K_d, gains.K_dd))
        self.compensate = True
        self.r_G_flu_m = np.zeros(3)
        self.mass_kg = vehicle.mass_kg

    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        """No state (the weight is fed forward)."""

    def set_cog(self, r_G_flu_m: np.ndarray, mass_kg: float) -> None:
        self.r_G_flu_m, self.mass_kg = np.asarray(r_G_flu_m, float), mass_kg

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust:
        U = (self._K_dd * reference.acceleration_enu_m_s2
             + self._K_d * (reference.velocity_enu_m_s - estimate.velocity_enu_m_s)
             + self._K_p * (reference.position_enu_m - estimate.position_enu_m))
        a = np.zeros(3)
        if self.compensate:
            w = estimate.rates_flu_rad_s
            a = rotation(estimate.q_enu_flu) @ np.cross(w, np.cross(w, self.r_G_flu_m))
        M = self.mass_kg if self.compensate else self.vehicle.mass_kg
        f = M * (U + a + GRAVITY_M_S2 * E3)
        f = limit_tilt(f, math.radians(self.g.tilt_max_deg), 0.2 * M * GRAVITY_M_S2)
        return attitude_thrust(f, reference.yaw_rad, self.vehicle)
