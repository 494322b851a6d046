"""[companion.mission] kind = "square"."""

from __future__ import annotations

from typing import Literal

from flightstack.schema import Int, Real, Schema, integer, real


class SquareConfig(Schema):
    kind: Literal["square"] = "square"
    side_m: Real = real(4.0, ge=0.0, le=1000.0, unit="m")
    altitude_m: Real = real(2.5, ge=0.5, le=100.0, unit="m", doc="above the start")
    segment_s: Real = real(4.0, ge=0.5, le=600.0, unit="s", doc="per side (and for the climb)")
    laps: Int = integer(1, ge=0, le=100)
    hold_s: Real = real(2.0, ge=0.0, le=600.0, unit="s", doc="at the end, before landing")
