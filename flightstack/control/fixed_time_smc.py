"""Fixed-time integral sliding-mode position control (paper 000 §3.2, eq. 28-32).

z-up ENU world, per vehicle, the tensions unknown (the controller never sees them):

    s    = (r' - v_0 - (v_d - v_d0)) - int_0^t u_0                        (eq. 28)
    u_st = -mu s / |s|^(1/2) - lambda s |s|^(p - 1) - int_0^t eta s / |s|   (eq. 29)
    u_0  = -k1 (sig^a1(e) + sig^a2(e')) - k2 (sig^b1(e) + sig^b2(e'))     (eq. 30)
    u    = m (u_st + u_0 + g e3)                                           (eq. 32)

with e = r - r_d, sig^a(x) = |x|^a sign(x) per axis, a2 = 2 a1 / (a1 + 1), b2 = 2 b1 / (b1 + 1),
0 < a1 < 1 < b1 (eq. 31, ERRATA: "0 <"), v_0, v_d0 the true and desired velocities when
the controller starts. Then s' = u_st + d - r_d'' with the disturbance d = -T q / m: the
super-twisting-like u_st reaches s = 0 within the fixed time of eq. 40 whenever eq. 39
holds (eta > 4 L, mu > sqrt(2 eta), L >= |d' - r_d'''|), after which e'' = u_0, fixed-time
stable by bi-limit homogeneity (eq. 43-44). There is no feed-forward of r_d'' or of the
tensions (ERRATA): the integral of eq. 29 absorbs both. u goes to attitude and thrust by
eq. 20, its tilt limited as the PID's.

Two things the paper leaves out that a vehicle needs (ERRATA: silent): the eta-integral is
the controller's estimate of the disturbance, so `reset(thrust_n)` starts it at what the
vehicle carries at the hand-over (bumpless: -int eta s/|s| = f R e3 / m - g e3, the
cable's horizontal pull included), instead of letting a
vehicle that holds a share of the payload drop until it has integrated it; and it stops
winding up while the command exceeds VEH_THR_MAX: the vehicle cannot deliver u_0, so the
integral of eq. 28 would accumulate what it missed and throw the vehicle past the reference
once out of saturation; instead the sliding mode restarts (s = 0, eta-integral frozen) each
control step that saturated.

Gains: §4.1's, but mu = 3 (ERRATA: §4.1's mu = 1 violates eq. 39, which needs mu > 2 with
eta = 2; mu = 3 satisfies it and tracks better). Discretised at the control rate, both
integrals by forward Euler.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from flightstack.schema import Real, Schema, real
from flightstack.control.base import GRAVITY_M_S2, Reference, VehicleParameters
from flightstack.control.thrust_vector import attitude_thrust, limit_tilt
from flightstack.estimation.eskf import StateEstimate
from flightstack.topics import AttitudeThrust

E3 = np.array([0.0, 0.0, 1.0])


class FixedTimeGains(Schema):
    """[companion.controller] kind = "fixed_time_smc" (eq. 28-32)."""

    kind: Literal["fixed_time_smc"] = "fixed_time_smc"
    mu: Real = real(3.0, ge=0.0, le=1000.0)
    lam: Real = real(1.0, ge=0.0, le=1000.0, alias="lambda", doc="lambda")
    eta: Real = real(2.0, ge=0.0, le=1000.0)
    p: Real = real(1.5, ge=1.01, le=5.0)
    k1: Real = real(2.0, ge=0.0, le=1000.0)
    k2: Real = real(1.0, ge=0.0, le=1000.0)
    alpha1: Real = real(0.5, ge=0.01, le=0.99)
    beta1: Real = real(1.5, ge=1.01, le=5.0)
    tilt_max_deg: Real = real(35.0, ge=5.0, le=80.0, unit="deg")

    @property
    def alpha2(self) -> float:
        return 2.0 * self.alpha1 / (self.alpha1 + 1.0)

    @property
    def beta2(self) -> float:
        return 2.0 * self.beta1 / (self.beta1 + 1.0)

    def meets_eq39(self, L: float) -> bool:
        """Eq. 39: eta > 4 L and mu > sqrt(2 eta), L bounding |d' - r_d'''|."""
        return self.eta > 4.0 * L and self.mu > math.sqrt(2.0 * self.eta)

    def reaching_time_bound_s(self, L: float, n: int = 3) -> float:
        """Eq. 40-42: the time within which s reaches 0, whatever the initial condition."""
        if not self.meets_eq39(L):
            return math.inf
        mu, lam, eta, p = self.mu, self.lam, self.eta, self.p
        kappa = (n**0.25 * mu / lam) ** (2.0 / (2.0 * p + 1.0))  # eq. 42
        M_bar, m_bar = eta + L, eta - L  # eq. 41
        first = 1.0 / (lam * (p - 1.0) * kappa ** (p - 1.0)) + 2.0 * (math.sqrt(n) * kappa) ** 0.5 / mu
        return first * (1.0 + M_bar / (m_bar * (1.0 - math.sqrt(2.0 * eta) / mu)))


def sig(x: float, a: float) -> float:
    """|x|^a sign(x)."""
    return (1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0) * abs(x) ** a


class FixedTimeSmc:
    def __init__(self, gains: FixedTimeGains, vehicle: VehicleParameters):
        if not 0.0 < gains.alpha1 < 1.0 < gains.beta1 or gains.p <= 1.0:
            raise ValueError("eq. 31 needs 0 < alpha1 < 1 < beta1, and eq. 29 p > 1")
        self.g = gains
        self.vehicle = vehicle
        self.reset()

    def reset(self, thrust_enu_n: np.ndarray | None = None) -> None:
        self._int_u0 = [0.0, 0.0, 0.0]
        self._int_eta = [0.0, 0.0, 0.0]
        if thrust_enu_n is not None:
            self._int_eta = (GRAVITY_M_S2 * E3 - np.asarray(thrust_enu_n, float) / self.vehicle.mass_kg).tolist()
        self._saturated = False
        self._v0: list[float] | None = None
        self._vd0: list[float] | None = None
        self._t_prev: float | None = None
        self.s = np.zeros(3)

    def acceleration(self, t_s: float, r: np.ndarray, v: np.ndarray, reference: Reference) -> np.ndarray:
        """u / m - g e3 of eq. 32: the acceleration the controller asks for (also for tests on
        the double integrator). Per axis on Python floats (numpy's 3-vectors cost ~45 us a step
        here), in the vector formulas' order of operations."""
        g = self.g
        dt = 0.0 if self._t_prev is None else max(0.0, t_s - self._t_prev)
        self._t_prev = t_s
        r, v, r_d, v_d = (np.asarray(x, float).tolist() for x in (r, v, reference.position_enu_m,
                                                                   reference.velocity_enu_m_s))
        if self._v0 is None:
            self._v0, self._vd0 = v, v_d
        u0, s = [], []
        for k in range(3):
            e, e_v = r[k] - r_d[k], v[k] - v_d[k]
            u0.append(-g.k1 * (sig(e, g.alpha1) + sig(e_v, g.alpha2)) - g.k2 * (sig(e, g.beta1) + sig(e_v, g.beta2)))
            self._int_u0[k] += u0[k] * dt  # the integrals run up to this step (forward Euler)
            s.append((v[k] - self._v0[k] - (v_d[k] - self._vd0[k])) - self._int_u0[k])  # eq. 28
        if self._saturated:  # restart the sliding mode where saturation leaves the vehicle: s = 0
            self._int_u0 = [i + s_k for i, s_k in zip(self._int_u0, s)]
            s = [0.0, 0.0, 0.0]
        norm = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        if norm > 0.0:
            self._int_eta = [i + g.eta * s_k / norm * dt for i, s_k in zip(self._int_eta, s)]
            root, power = math.sqrt(norm), norm ** (g.p - 1.0)
            u_st = [-g.mu * s_k / root - g.lam * s_k * power - i for s_k, i in zip(s, self._int_eta)]  # eq. 29
        else:
            u_st = [0.0 - i for i in self._int_eta]
        self.s = np.array(s)
        return np.array([a + b for a, b in zip(u_st, u0)])

    def update(self, t_s: float, estimate: StateEstimate, reference: Reference) -> AttitudeThrust:
        a = self.acceleration(t_s, estimate.position_enu_m, estimate.velocity_enu_m_s, reference).tolist()
        m = self.vehicle.mass_kg
        u = [m * (a_k + g_k) for a_k, g_k in zip(a, (0.0, 0.0, GRAVITY_M_S2))]  # eq. 32: m (a + g e3)
        u = limit_tilt(u, math.radians(self.g.tilt_max_deg), 0.2 * m * GRAVITY_M_S2)
        self._saturated = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) > self.vehicle.thrust_max_n
        return attitude_thrust(u, reference.yaw_rad, self.vehicle)
