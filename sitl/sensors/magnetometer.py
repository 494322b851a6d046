"""Magnetometer: the Earth's field in body FRD, with white noise.

The field is constant over the few kilometres a SITL flies: given by its declination D
(east of north), inclination I (down from horizontal) and strength B, in NED

    m_ned = B [cos I cos D, cos I sin D, sin I]

and measured as m_frd = R(q)^T m_ned + n, n ~ N(0, sigma^2 I) [gauss]. PX4's estimator
checks the field against its world magnetic model at the GPS position and takes the
declination from that model, so the defaults are PX4 v1.16's model at PX4's default home
(47.3977 N, 8.5456 E), measured on PX4 SIH (docs/px4.md): a vehicle flown by PX4 elsewhere
needs the field of that place, or its heading is off by the declination error. Pure: the
generator is an explicit input.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.rotation import Quat, Vec3, q_rotate_inv
from sitl.schema import Real, Schema, real


class MagSettings(Schema):
    """[sensors.mag]"""

    declination_deg: Real = real(3.7, ge=-180.0, le=180.0, unit="deg", doc="east of true north")
    inclination_deg: Real = real(63.15, ge=-90.0, le=90.0, unit="deg", doc="down from the horizontal")
    strength_gauss: Real = real(0.484, ge=0.2, le=0.7, unit="gauss")
    noise_gauss: Real = real(0.005, ge=0.0, le=0.1, unit="gauss", doc="white noise per axis and sample")
    rate_hz: Real = real(100.0, ge=1.0, le=1000.0, unit="Hz")

    @property
    def field_ned_gauss(self) -> Vec3:
        d, i = math.radians(self.declination_deg), math.radians(self.inclination_deg)
        b = self.strength_gauss
        return (b * math.cos(i) * math.cos(d), b * math.cos(i) * math.sin(d), b * math.sin(i))


def magnetometer_frd_gauss(q: Quat, settings: MagSettings, rng: np.random.Generator) -> Vec3:
    """One sample of the field in body FRD at attitude q (body FRD -> NED)."""
    m = q_rotate_inv(q, settings.field_ned_gauss)
    n = rng.standard_normal(3) * settings.noise_gauss
    return (m[0] + n[0], m[1] + n[1], m[2] + n[2])
