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
from typing import Literal, Protocol

import numpy as np

from flightstack.schema import Real, Schema, described, real, vec3
from flightstack.control.base import GRAVITY_M_S2, Reference, VehicleParameters
from flightstack.control.thrust_vector import attitude_thrust, limit_tilt
from flightstack.estimation.eskf import StateEstimate
from flightstack.geometry import rotation
from flightstack.topics import AttitudeThrust

E3 = np.array([0.0, 0.0, 1.0])


class CogPdGains(Schema):
    """[companion.controller] kind = "cog_pd" (paper 003 eq. 14-16, §5.2's gains)."""

    kind: Literal["cog_pd"] = "cog_pd"
    K_p: vec3(0.0, 1000.0) = described((0.25, 0.25, 0.25), unit="1/s^2")
    K_d: vec3(0.0, 1000.0) = described((2.0, 2.0, 2.0), unit="1/s")
    K_dd: vec3(0.0, 1000.0) = described((0.001, 0.001, 0.001))
    tilt_max_deg: Real = real(35.0, ge=5.0, le=80.0, unit="deg")


class CogSource(Protocol):
    """Where the loop reads, at each update, the centre of gravity (body FLU, from the
    platform's origin) and the mass it carries: the arm's estimate (eq. 9-11)."""

    @property
    def r_G_flu_m(self) -> np.ndarray: ...

    @property
    def total_mass_kg(self) -> float: ...


class CogCompensatedPd:
    """compensate: False is the uncompensated loop (a = 0, M = VEH_MASS). cog: read at every
    update; without one, `set_cog` gives r_G and the mass."""

    def __init__(self, gains: CogPdGains, vehicle: VehicleParameters, cog: CogSource | None = None,
                 compensate: bool = True):
        self.g = gains
        self.vehicle = vehicle
        self._K_p, self._K_d, self._K_dd = (np.array(k) for k in (gains.K_p, gains.K_d, gains.K_dd))
        self.compensate = compensate
        self.cog = cog
        self.r_G_flu_m = np.zeros(3)
        self.mass_kg = vehicle.mass_kg

    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        """No state (the weight is fed forward)."""

    def set_cog(self, r_G_flu_m: np.ndarray, mass_kg: float) -> None:
        self.r_G_flu_m, self.mass_kg = np.asarray(r_G_flu_m, float), mass_kg

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust:
        if self.cog is not None:
            self.set_cog(self.cog.r_G_flu_m, self.cog.total_mass_kg)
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
