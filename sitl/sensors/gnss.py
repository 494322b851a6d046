"""GNSS receiver: position and velocity fixes of the true state, with noise, at a rate.

Each fix is the truth plus noise: horizontal and vertical position errors are first-order
Gauss-Markov processes (correlation time tau, standard deviations sigma_h, sigma_v, the slow
wander of a real receiver rather than white jumps), velocity errors are white. The receiver
reports the accuracy it was configured with (eph, epv), as a receiver reports its estimate.
Pure: the generator is an explicit input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.rotation import Vec3
from sitl.schema import Int, Real, Schema, integer, real


class GnssSettings(Schema):
    """[sensors.gnss]"""

    rate_hz: Real = real(10.0, ge=1.0, le=50.0, unit="Hz")
    horizontal_sigma_m: Real = real(0.1, ge=0.0, le=10.0, unit="m")
    vertical_sigma_m: Real = real(0.15, ge=0.0, le=10.0, unit="m")
    correlation_time_s: Real = real(10.0, ge=0.1, le=1000.0, unit="s", doc="of the position error")
    velocity_sigma_m_s: Real = real(0.03, ge=0.0, le=5.0, unit="m/s")
    eph_m: Real = real(0.5, ge=0.01, le=100.0, unit="m", doc="reported horizontal accuracy")
    epv_m: Real = real(0.8, ge=0.01, le=100.0, unit="m", doc="reported vertical accuracy")
    satellites: Int = integer(12, ge=0, le=40)


@dataclass(frozen=True)
class GnssFix:
    position_ned_m: Vec3  # world NED about the scenario's reference
    velocity_ned_m_s: Vec3


class Gnss:
    """The position error state of one receiver."""

    def __init__(self, settings: GnssSettings, rng: np.random.Generator):
        self.settings = settings
        self.rng = rng
        s = settings
        self.error_m = rng.standard_normal(3) * (s.horizontal_sigma_m, s.horizontal_sigma_m, s.vertical_sigma_m)

    def fix(self, position_ned_m: Vec3, velocity_ned_m_s: Vec3, dt_s: float) -> GnssFix:
        """The fix of the true position and velocity, dt_s after the previous one."""
        s = self.settings
        a = math.exp(-dt_s / s.correlation_time_s)
        sigma = np.array((s.horizontal_sigma_m, s.horizontal_sigma_m, s.vertical_sigma_m))
        z = self.rng.standard_normal(6)
        self.error_m = a * self.error_m + math.sqrt(1.0 - a * a) * sigma * z[:3]
        p = tuple(float(x + e) for x, e in zip(position_ned_m, self.error_m))
        v = tuple(float(x + s.velocity_sigma_m_s * n) for x, n in zip(velocity_ned_m_s, z[3:]))
        return GnssFix(p, v)
