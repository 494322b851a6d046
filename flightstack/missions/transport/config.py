"""[companion.mission] kind = "transport": paper 000's cooperative transport (z-up ENU, the
mocap origin). Cable i hangs from vehicle i, in [[vehicles]] order; the plan is made at
start-up for the vehicle mass and thrust given here, which the vehicles' VEH_MASS and
VEH_THR_MAX must match."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import ValidationInfo, field_validator, model_validator

from flightstack.control.trajectory_correction import CorrectionGains
from flightstack.schema import Int, Real, Schema, bounded, described, integer, real, vec3

Direction = vec3(-1.0, 1.0)
Point = vec3(-1e4, 1e4)


class TransportConfig(Schema):
    kind: Literal["transport"] = "transport"
    payload_mass_kg: Real = real(ge=0.001, le=1000.0, unit="kg")
    cable_lengths_m: tuple[bounded(0.05, 100.0), ...] = described(unit="m", doc="one per vehicle")
    initial_directions: tuple[Direction, ...] = described(
        doc="one unit vector per vehicle, from the payload up its cable (z > 0)")
    waypoints_m: tuple[Point, ...] = described(unit="m", doc="the payload's, ENU")
    waypoint_times_s: tuple[bounded(0.0, 1e5), ...] = described(unit="s", doc="one per waypoint, increasing")
    vehicle_mass_kg: Real = real(1.0, ge=0.01, le=1000.0, unit="kg", doc="what the plan assumes (VEH_MASS)")
    thrust_max_n: Real = real(18.0, ge=0.1, le=1e5, unit="N", doc="f_imax of eq. 8 (VEH_THR_MAX)")
    tension_min_n: Real = real(0.1, ge=0.0, le=1e4, unit="N")
    tension_max_n: Real = real(10.0, ge=1e-3, le=1e4, unit="N", doc="at least tension_min_n")
    min_cable_angle_deg: Real = real(60.0, ge=0.0, le=120.0, unit="deg", doc="between any two cables")
    min_spread_deg: Real = real(0.0, ge=0.0, le=60.0, unit="deg",
                                doc="every cable at least this far off the payload's force axis (0: off)")
    sample_hz: Real = real(20.0, ge=1.0, le=200.0, unit="Hz", doc="of the tension distribution along the plan")
    approach_s: Real = real(0.0, ge=0.0, le=600.0, unit="s",
                            doc="from where the payload hangs to the first waypoint (0: the plan starts at once)")
    hold_s: Real = real(3.0, ge=0.0, le=600.0, unit="s", doc="at the last waypoint")
    put_down_s: Real = real(4.0, ge=0.5, le=600.0, unit="s")
    damping_gamma_x: Real = real(1.0, ge=0.01, le=100.0, doc="paper 001's correction on the formation")
    damping_gamma_theta: Real = real(0.0, ge=0.0, le=100.0, doc="0: off (paper 000 as printed)")
    payload_sys_id: Int = integer(0, ge=0, le=255, doc="the payload's motion-capture body (0: N + 1)")
    load_sharing_m_per_n: Real = real(0.0, ge=0.0, le=1.0, unit="m/N",
                                      doc="internal tensions brought to the plan's, N > 3 (0: off, as printed)")

    @property
    def damping(self) -> CorrectionGains:
        return CorrectionGains(self.damping_gamma_x, self.damping_gamma_theta)

    @field_validator("cable_lengths_m", "initial_directions")
    @classmethod
    def _one_per_vehicle(cls, value: tuple, info: ValidationInfo) -> tuple:
        n = (info.context or {}).get("n_vehicles")
        if n is not None and len(value) != n:
            raise ValueError(f"must list one per vehicle ({n}), not {len(value)}")
        return value

    @field_validator("initial_directions")
    @classmethod
    def _unit_and_up(cls, value: tuple) -> tuple:
        for q in value:
            if abs(math.hypot(*q) - 1.0) > 1e-3 or q[2] <= 0.0:
                raise ValueError(f"{list(q)} must be a unit vector pointing up (z > 0)")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> "TransportConfig":
        times = self.waypoint_times_s
        if len(times) != len(self.waypoints_m) or len(times) < 2:
            raise ValueError("waypoint_times_s must give one time per waypoint (>= 2)")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError("waypoint_times_s must increase")
        if self.tension_max_n < self.tension_min_n:
            raise ValueError(f"tension_max_n = {self.tension_max_n:g} is below tension_min_n = {self.tension_min_n:g}")
        return self
