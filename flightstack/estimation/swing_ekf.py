"""Swing-state estimator: an extended Kalman filter on x = (theta_x, theta_y, theta_x', theta_y').

z-up world. The model is paper 001's eq. 1 (`flightstack.control.swing_dynamics`) driven by
the vehicle's acceleration xi'' (from its IMU, rotated by the vehicle estimate, gravity
added back): predicted by RK4, the transition F = I + A dt + (A dt)^2 / 2 with A = df/dx by
central differences (a second-order exp(A dt): the step is 4 ms against a swing of ~1.5 s). Process
noise: the input's error, independent from sample to sample (`accel_noise_m_s2`, the
standard deviation of one acceleration sample: accelerometer noise and the vehicle
estimate's attitude error), through d theta'' / d xi'' = -M_theta^-1 M_x over the step,
Q = B B^T (sigma_a dt)^2, plus white angular acceleration `swing_noise_rad_s2` (a density:
Q += sigma^2 dt) for what the model leaves out (drag on the payload, a cable that is not
rigid).

Measurements of the cable's unit vector n(theta), vehicle to payload, in the world:
- the cable-direction sensor (DEBUG_VECT CABLE0, body FRD), rotated by the vehicle's
  attitude estimate: noise sigma = its angular noise;
- the payload's motion-capture position with the vehicle's estimated position:
  (p - xi) / |p - xi|, noise sigma = sqrt(sigma_p^2 + sigma_xi^2) / l.
Both as 3-vectors with R = sigma^2 I: the radial component carries no information about
theta (H's columns are orthogonal to n), so the rank of the true noise does not matter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightstack.estimation import swing_dynamics as sd


@dataclass(frozen=True)
class SwingNoise:
    accel_noise_m_s2: float  # the vehicle acceleration's error, driving the swing
    swing_noise_rad_s2: float  # unmodelled angular acceleration of the swing
    initial_angle_rad: float = 0.2
    initial_rate_rad_s: float = 0.5


class SwingEkf:
    def __init__(self, payload_mass_kg: float, cable_length_m: float, noise: SwingNoise):
        self.m, self.l = payload_mass_kg, cable_length_m
        self.noise = noise
        self.x = np.zeros(4)
        self.P = np.diag([noise.initial_angle_rad**2] * 2 + [noise.initial_rate_rad_s**2] * 2)
        self.t_s: float | None = None
        self.initialised = False

    def _f(self, x: np.ndarray, xi_dd: np.ndarray) -> np.ndarray:
        return np.concatenate([x[2:], sd.swing_acceleration(x[:2], x[2:], xi_dd, self.m, self.l)])

    def _step(self, x: np.ndarray, xi_dd: np.ndarray, dt: float) -> np.ndarray:
        k1 = self._f(x, xi_dd)
        k2 = self._f(x + 0.5 * dt * k1, xi_dd)
        k3 = self._f(x + 0.5 * dt * k2, xi_dd)
        k4 = self._f(x + dt * k3, xi_dd)
        return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def predict(self, t_s: float, xi_dd: np.ndarray) -> None:
        """Propagate to t_s with the vehicle's acceleration xi'' (z-up, m/s^2) over the step."""
        if self.t_s is None or not self.initialised:
            self.t_s = t_s
            return
        dt = t_s - self.t_s
        if dt <= 0.0:
            return
        self.t_s = t_s
        eps = 1e-6
        A = np.empty((4, 4))  # df/dx by central differences; F = exp(A dt) to second order
        for j in range(4):
            d = np.zeros(4)
            d[j] = eps
            A[:, j] = (self._f(self.x + d, xi_dd) - self._f(self.x - d, xi_dd)) / (2.0 * eps)
        Adt = A * dt
        F = np.eye(4) + Adt + 0.5 * Adt @ Adt
        B = np.zeros((4, 3))
        B[2:] = -sd.M_x(self.x[:2], self.m, self.l) / np.diag(sd.M_theta(self.x[:2], self.m, self.l))[:, None]
        Q = (self.noise.accel_noise_m_s2 * dt) ** 2 * B @ B.T
        Q[2:, 2:] += np.eye(2) * self.noise.swing_noise_rad_s2**2 * dt
        self.x = self._step(self.x, xi_dd, dt)
        self.P = F @ self.P @ F.T + Q

    def update(self, n_measured: np.ndarray, sigma_rad: float) -> float:
        """A measured cable direction (vehicle to payload, any length), its angular noise;
        returns the normalised innovation squared (its radial part is second order: ~2 dof)."""
        n = np.asarray(n_measured, float) / np.linalg.norm(n_measured)
        if not self.initialised:
            self.x[:2] = sd.swing_angles(n)
            self.initialised = True
            return 0.0
        H = np.zeros((3, 4))
        H[:, :2] = sd.cable_jacobian(self.x[:2])
        y = n - sd.cable_unit_vector(self.x[:2])
        S = H @ self.P @ H.T + sigma_rad**2 * np.eye(3)
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        I_KH = np.eye(4) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + sigma_rad**2 * K @ K.T  # Joseph form
        return float(y @ np.linalg.solve(S, y))

    @property
    def theta(self) -> np.ndarray:
        return self.x[:2].copy()

    @property
    def dtheta(self) -> np.ndarray:
        return self.x[2:].copy()
