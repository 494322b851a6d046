"""The world the vehicles fly in: atmosphere and magnetic field (noise-free truth)."""

from __future__ import annotations

# International Standard Atmosphere, troposphere
SEA_LEVEL_PRESSURE_PA = 101325.0
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_K_M = 0.0065
_EXPONENT = 5.25588

#: Earth field near PX4's default SITL home (Zurich), NED [gauss].
MAG_FIELD_NED_GAUSS = (0.2155, 0.0087, 0.4258)


def pressure_pa(alt_amsl_m: float) -> float:
    """ISA static pressure at an altitude above mean sea level."""
    return SEA_LEVEL_PRESSURE_PA * (1.0 - LAPSE_RATE_K_M * alt_amsl_m / SEA_LEVEL_TEMPERATURE_K) ** _EXPONENT


def temperature_c(alt_amsl_m: float) -> float:
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_M * alt_amsl_m - 273.15
