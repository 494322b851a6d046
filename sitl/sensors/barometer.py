"""Barometer: static pressure of the ICAO standard atmosphere at the true altitude, with noise.

Troposphere (below 11 km), as PX4's simulators and estimator assume:

    p = p0 (1 - L h / T0)^(g M / (R L)),   T = T0 - L h

with p0 = 101325 Pa, T0 = 288.15 K, L = 0.0065 K/m, g M / (R L) = 5.25588, h the altitude
above mean sea level [m]. Measured p + n, n ~ N(0, sigma^2). Pure: the generator is an
explicit input.
"""

from __future__ import annotations

import numpy as np

from sitl.schema import Real, Schema, real

P0_PA = 101325.0
T0_K = 288.15
LAPSE_K_M = 0.0065
EXPONENT = 5.25588


class BaroSettings(Schema):
    """[sensors.baro]"""

    noise_pa: Real = real(1.0, ge=0.0, le=100.0, unit="Pa", doc="white noise per sample")
    rate_hz: Real = real(50.0, ge=1.0, le=1000.0, unit="Hz")


def pressure_pa(alt_amsl_m: float) -> float:
    """ISA static pressure at an altitude above mean sea level."""
    return P0_PA * (1.0 - LAPSE_K_M * alt_amsl_m / T0_K) ** EXPONENT


def pressure_altitude_m(p_pa: float) -> float:
    """The altitude at which the ISA pressure is p_pa (the inverse of `pressure_pa`)."""
    return T0_K / LAPSE_K_M * (1.0 - (p_pa / P0_PA) ** (1.0 / EXPONENT))


def temperature_c(alt_amsl_m: float) -> float:
    return T0_K - LAPSE_K_M * alt_amsl_m - 273.15


def barometer_pa(alt_amsl_m: float, settings: BaroSettings, rng: np.random.Generator) -> float:
    """One pressure sample [Pa] at the true altitude."""
    return pressure_pa(alt_amsl_m) + settings.noise_pa * float(rng.standard_normal())
