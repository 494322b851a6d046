"""Position PID with gravity feed-forward, through paper 000 eq. 20 to attitude and thrust.

    e = r_d - r,  e_v = r_d' - r'
    a = r_d'' + K_p e + K_d e_v + K_i int(e)             (anti-windup: integrate only within
                                                          `integral_zone_m` of the reference, clamped)
    u = m (a + g e3)                                      (paper 000 eq. 2 without the tether term)
    (q_d, f_d) = eq. 20 (u, psi_d),  thrust = f_d / VEH_THR_MAX

The gravity feed-forward m g makes hover thrust equal the weight without the
integrator; the integral absorbs model errors and (later) cable tensions.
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


class PidGains(Schema):
    """[companion.controller] kind = "position_pid"."""

    kind: Literal["position_pid"] = "position_pid"
    kp: vec3(0.0, 100.0) = described((4.0, 4.0, 6.0), unit="1/s^2")
    kd: vec3(0.0, 100.0) = described((3.0, 3.0, 4.0), unit="1/s")
    ki: vec3(0.0, 100.0) = described((0.5, 0.5, 1.0), unit="1/s^3")
    integral_limit_m_s2: Real = real(3.0, ge=0.0, le=20.0, unit="m/s^2")
    integral_zone_m: Real = real(0.3, ge=0.0, le=100.0, unit="m", doc="the integral acts within this error")
    tilt_max_deg: Real = real(35.0, ge=5.0, le=80.0, unit="deg")


class PositionPid:
    def __init__(self, gains: PidGains, vehicle: VehicleParameters):
        self.g = gains
        self.vehicle = vehicle
        self._gains = tuple(zip(gains.kp, gains.kd, gains.ki))  # per axis (k_p, k_d, k_i)
        self._tilt_max_rad = math.radians(gains.tilt_max_deg)
        self.reset()

    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        self._integral = [0.0, 0.0, 0.0]
        if thrust_enu_n is not None:
            lim = self.g.integral_limit_m_s2
            self._integral = np.clip(np.asarray(thrust_enu_n, float) / self.vehicle.mass_kg - GRAVITY_M_S2 * E3,
                                     -lim, lim).tolist()
        self._t_prev: float | None = None

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust:
        """One control step, per axis on Python floats (numpy's 3-vectors cost ~30 us a step here;
        the arithmetic, and its order, is the vector formula's, to the bit)."""
        dt = 0.0 if self._t_prev is None else max(0.0, t_s - self._t_prev)
        self._t_prev = t_s
        lim, zone = self.g.integral_limit_m_s2, self.g.integral_zone_m
        m = self.vehicle.mass_kg
        r_d, v_d, a_d, r, v = (np.asarray(x, float).tolist() for x in (
            reference.position_enu_m, reference.velocity_enu_m_s, reference.acceleration_enu_m_s2,
            estimate.position_enu_m, estimate.velocity_enu_m_s))
        u = []
        for k, (k_p, k_d, k_i) in enumerate(self._gains):
            e, e_v = r_d[k] - r[k], v_d[k] - v[k]
            near = 1.0 if abs(e) < zone else 0.0
            self._integral[k] = min(max(self._integral[k] + near * k_i * e * dt, -lim), lim)
            a = a_d[k] + k_p * e + k_d * e_v + self._integral[k]
            u.append(m * (a + (GRAVITY_M_S2 if k == 2 else 0.0)))  # u = m (a + g e3)
        u = limit_tilt(u, self._tilt_max_rad, 0.2 * m * GRAVITY_M_S2)
        return attitude_thrust(u, reference.yaw_rad, self.vehicle)
