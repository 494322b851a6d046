"""The autopilot's own state estimate: truth plus slowly varying estimation errors.

A real autopilot's EKF output differs from truth by errors that are correlated
in time, not by white noise; each error component is a first-order
Gauss-Markov process with stationary standard deviation sigma and correlation
time tau:

    e(k+1) = exp(-dt/tau) e(k) + sigma sqrt(1 - exp(-2 dt/tau)) N(0, 1)

Position, velocity and attitude (roll, pitch, yaw as a small rotation applied
in the body frame) get one each; body rates are the IMU's gyro reading minus a
bias estimate whose residual is another Gauss-Markov process. What this
produces is what the vehicle's LOCAL_POSITION_NED, ATTITUDE, ... report and
what its own controllers fly on.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.autopilot.inputs import Estimate
from sitl.rotation import Quat, Vec3, q_from_euler, q_mul, q_normalize
from sitl.schema import Real, Schema, real


class EstimateErrors(Schema):
    """[sensors.estimate]: stationary sigma and correlation time of each error."""

    position_sigma_m: Real = real(0.02, ge=0.0, le=10.0, unit="m")
    position_tau_s: Real = real(5.0, ge=0.01, le=1e4, unit="s")
    velocity_sigma_m_s: Real = real(0.02, ge=0.0, le=10.0, unit="m/s")
    velocity_tau_s: Real = real(1.0, ge=0.01, le=1e4, unit="s")
    tilt_sigma_deg: Real = real(0.2, ge=0.0, le=10.0, unit="deg")
    yaw_sigma_deg: Real = real(0.5, ge=0.0, le=30.0, unit="deg")
    attitude_tau_s: Real = real(5.0, ge=0.01, le=1e4, unit="s")
    gyro_bias_residual_rad_s: Real = real(5.0e-4, ge=0.0, le=0.1, unit="rad/s")
    gyro_bias_tau_s: Real = real(20.0, ge=0.01, le=1e4, unit="s")

    @property
    def tilt_sigma_rad(self) -> float:
        return math.radians(self.tilt_sigma_deg)

    @property
    def yaw_sigma_rad(self) -> float:
        return math.radians(self.yaw_sigma_deg)


class EstimateErrorProcess:
    """Error state of one vehicle's autopilot estimate."""

    def __init__(self, cfg: EstimateErrors, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        c = cfg
        self._sigma = np.array(
            [c.position_sigma_m] * 3 + [c.velocity_sigma_m_s] * 3
            + [c.tilt_sigma_rad] * 2 + [c.yaw_sigma_rad] + [c.gyro_bias_residual_rad_s] * 3
        )
        self._tau = np.array(
            [c.position_tau_s] * 3 + [c.velocity_tau_s] * 3 + [c.attitude_tau_s] * 3 + [c.gyro_bias_tau_s] * 3
        )
        self.e = self._sigma * rng.standard_normal(12)  # start in the stationary distribution
        self._dt = None

    def coefficients(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The Gauss-Markov step over dt_s: e <- phi e + gain z, z standard normal."""
        phi = np.exp(-dt_s / self._tau)
        return phi, self._sigma * np.sqrt(1.0 - phi * phi)

    def step(self, dt_s: float) -> None:
        if self._dt != dt_s:
            self._dt = dt_s
            self._phi, self._gain = self.coefficients(dt_s)
        self.e = self._phi * self.e + self._gain * self.rng.standard_normal(12)

    def apply(self, t_us: int, position: Vec3, velocity: Vec3, q: Quat, gyro_unbiased: Vec3) -> Estimate:
        """The estimate for truth (position, velocity, q) and a gyro reading with its true bias removed."""
        e = self.e.tolist()
        dq = q_from_euler(e[6], e[7], e[8])
        return Estimate(
            t_us=t_us,
            position_ned_m=(position[0] + e[0], position[1] + e[1], position[2] + e[2]),
            velocity_ned_m_s=(velocity[0] + e[3], velocity[1] + e[4], velocity[2] + e[5]),
            q=q_normalize(q_mul(q, dq)),
            rates_frd_rad_s=(gyro_unbiased[0] + e[9], gyro_unbiased[1] + e[10], gyro_unbiased[2] + e[11]),
        )
