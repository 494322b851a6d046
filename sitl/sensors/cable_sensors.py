"""Sensors on the cables: the direction each cable leaves its vehicle, and an optional load cell.

Cable direction (as an encoder gimbal or a downward camera on the vehicle would give):
the unit vector from the attach point towards the payload, in the vehicle's body
frame (FRD), turned by a small random rotation of `noise_rad` per axis. It reads the
geometry whether the cable is taut or slack, as a camera tracking the payload would.
Load cell (off by default: paper 000's vehicles have none): the cable tension [N] plus
white noise, for diagnostics. On the wire see docs/payload.md.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.schema import Bool, Real, Schema, described, real
from sitl.rotation import Quat, Vec3, q_rotate_inv


class CableSensorSettings(Schema):
    """[sensors.cable]: each cable's direction sensor."""

    rate_hz: Real = real(100.0, ge=1.0, le=1000.0, unit="Hz")
    noise_deg: Real = real(0.5, ge=0.0, le=30.0, unit="deg")

    @property
    def noise_rad(self) -> float:
        return math.radians(self.noise_deg)


class LoadCellSettings(Schema):
    """[sensors.load_cell]"""

    enabled: Bool = described(False)
    rate_hz: Real = real(50.0, ge=1.0, le=1000.0, unit="Hz")
    noise_n: Real = real(0.02, ge=0.0, le=100.0, unit="N")


def cable_direction_frd(q_vehicle: Quat, attach_ned: Vec3, payload_ned: Vec3, noise_rad: float,
                        rng: np.random.Generator) -> Vec3:
    """Unit vector attach point -> payload in the vehicle's FRD frame, with angular noise."""
    d = (payload_ned[0] - attach_ned[0], payload_ned[1] - attach_ned[1], payload_ned[2] - attach_ned[2])
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    ux, uy, uz = q_rotate_inv(q_vehicle, (d[0] / n, d[1] / n, d[2] / n))
    if noise_rad > 0.0:
        ex, ey, ez = noise_rad * rng.standard_normal(3)
        # small rotation: u + e x u, renormalised
        ux, uy, uz = ux + ey * uz - ez * uy, uy + ez * ux - ex * uz, uz + ex * uy - ey * ux
        m = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / m, uy / m, uz / m
    return (ux, uy, uz)


def load_cell_n(tension_n: float, noise_n: float, rng: np.random.Generator) -> float:
    return tension_n + (noise_n * rng.standard_normal() if noise_n > 0.0 else 0.0)
