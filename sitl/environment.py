"""The world the vehicles fly in: atmosphere, magnetic field (noise-free truth) and wind."""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

# International Standard Atmosphere, troposphere
SEA_LEVEL_PRESSURE_PA = 101325.0
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_K_M = 0.0065
_EXPONENT = 5.25588

#: Earth field near PX4's default SITL home (Zurich), NED [gauss].
MAG_FIELD_NED_GAUSS = (0.2155, 0.0087, 0.4258)


@register_jitable
def pressure_pa(alt_amsl_m: float) -> float:
    """ISA static pressure at an altitude above mean sea level."""
    return SEA_LEVEL_PRESSURE_PA * (1.0 - LAPSE_RATE_K_M * alt_amsl_m / SEA_LEVEL_TEMPERATURE_K) ** _EXPONENT


@register_jitable
def temperature_c(alt_amsl_m: float) -> float:
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_M * alt_amsl_m - 273.15


class DrydenGusts:
    """Dryden turbulence (MIL-F-8785C, MIL-HDBK-1797) as white noise through its shaping filters,
    in the frame of the mean wind: u along its horizontal direction (north when calm), v across
    it, w vertical (down). Spectra, for airspeed V and scale lengths L:

        H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
        H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2   (w alike)

    V is the mean wind's speed (frozen turbulence carried past a hovering vehicle by the mean
    wind; at least 1 m/s). Each filter is discretised exactly over the step (zero-order hold of
    the state transition, Van Loan's integral for the noise), and its output scaled so that its
    stationary standard deviation is sigma: the filters give the shape, sigma the level. One
    gust history for the whole fleet (its vehicles are metres apart, L_u tens of metres).
    Pure: the step and the generator are explicit."""

    def __init__(self, mean_ned_m_s, sigma_h_m_s: float, sigma_v_m_s: float, length_h_m: float, length_v_m: float,
                 dt_s: float, rng):
        from scipy.linalg import cholesky, expm, solve_discrete_lyapunov  # SciPy only for a windy scenario

        self.mean = np.asarray(mean_ned_m_s, float)
        self.rng = rng
        speed = max(math.hypot(self.mean[0], self.mean[1]), 1.0)
        heading = math.atan2(self.mean[1], self.mean[0]) if math.hypot(self.mean[0], self.mean[1]) > 0 else 0.0
        c, s = math.cos(heading), math.sin(heading)
        self.to_ned = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # (u, v, w) -> NED
        self.filters = []
        for sigma, length, order in ((sigma_h_m_s, length_h_m, 1), (sigma_h_m_s, length_h_m, 2),
                                     (sigma_v_m_s, length_v_m, 2)):
            T = length / speed
            if order == 1:
                A, B, C = np.array([[-1.0 / T]]), np.array([[1.0]]), np.array([1.0])
            else:
                A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
                B = np.array([[0.0], [1.0]])
                C = np.array([1.0, math.sqrt(3.0) * T]) / T**2
            n = A.shape[0]
            van_loan = expm(np.block([[-A, B @ B.T], [np.zeros((n, n)), A.T]]) * dt_s)
            Phi = van_loan[n:, n:].T
            Q = Phi @ van_loan[:n, n:]
            P = solve_discrete_lyapunov(Phi, Q)  # the stationary state covariance
            scale = sigma / math.sqrt(float(C @ P @ C)) if sigma > 0 else 0.0
            x0 = cholesky(P, lower=True) @ rng.standard_normal(n)  # start in the stationary state
            self.filters.append([Phi, cholesky(Q + 1e-300 * np.eye(n), lower=True), C * scale, x0])

    def step(self):
        """The wind over the next step, NED [m/s]: the mean plus the gusts."""
        g = np.empty(3)
        for k, f in enumerate(self.filters):
            Phi, L, C, x = f
            f[3] = x = Phi @ x + L @ self.rng.standard_normal(len(x))
            g[k] = C @ x
        return self.mean + self.to_ned @ g
