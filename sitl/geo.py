"""Local NED <-> WGS-84 latitude/longitude about a reference point.

Azimuthal equidistant projection, as PX4's `MapProjection` (lib/geo): exact
enough for the few kilometres a SITL flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba.extending import register_jitable

EARTH_RADIUS_M = 6371000.0


@register_jitable
def project(lat0_rad: float, lon0_rad: float, sin_lat0: float, cos_lat0: float, lat0_deg: float, lon0_deg: float,
            north_m: float, east_m: float) -> tuple[float, float]:
    """(lat_deg, lon_deg) of a point `north_m`, `east_m` from the reference point (lat0, lon0):
    PX4's `MapProjection::reproject` (also compiled, into the telemetry's encoders)."""
    x, y = north_m / EARTH_RADIUS_M, east_m / EARTH_RADIUS_M
    c = math.hypot(x, y)
    if c < 1e-12:
        return lat0_deg, lon0_deg
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * sin_lat0 + x * sin_c * cos_lat0 / c)
    lon = lon0_rad + math.atan2(y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c)
    return math.degrees(lat), math.degrees(lon)


@dataclass(frozen=True)
class GeoReference:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        # `project`'s first six arguments and the altitude (every telemetry period asks)
        lat0 = math.radians(self.lat_deg)
        object.__setattr__(self, "row", (lat0, math.radians(self.lon_deg), math.sin(lat0), math.cos(lat0),
                                         self.lat_deg, self.lon_deg, self.alt_amsl_m))

    def to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a point `north_m`, `east_m` from the reference."""
        return project(*self.row[:6], north_m, east_m)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north_m, east_m) of a latitude/longitude: the inverse of `to_global` (PX4's
        `MapProjection::project`)."""
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        cos_d_lon = math.cos(lon - lon0)
        arg = max(-1.0, min(1.0, math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_d_lon))
        c = math.acos(arg)
        k = c / math.sin(c) if abs(c) > 1e-12 else 1.0
        north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_d_lon) * EARTH_RADIUS_M
        east = k * math.cos(lat) * math.sin(lon - lon0) * EARTH_RADIUS_M
        return north, east


@dataclass(frozen=True)
class LocalFrame:
    """One vehicle's local NED frame: origin at its start point (`origin_ned_m` from the
    scenario's reference, as PX4's EKF origin), altitude 0 at the reference's."""

    reference: GeoReference
    origin_ned_m: tuple[float, float, float]
    home_alt_amsl_m: float

    def to_local(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        n, e = self.reference.to_local(lat_deg, lon_deg)
        return n - self.origin_ned_m[0], e - self.origin_ned_m[1], self.reference.alt_amsl_m - alt_amsl_m

    def to_global(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        lat, lon = self.reference.to_global(north_m + self.origin_ned_m[0], east_m + self.origin_ned_m[1])
        return lat, lon, self.reference.alt_amsl_m - down_m
