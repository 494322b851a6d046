"""Multicopter land detector (after PX4 `MulticopterLandDetector`), from the estimate only.

Landed -> in air: the vehicle is more than `AGL_TAKEOFF_M` above its ground
level or climbs faster than `VZ_TAKEOFF_M_S`.
In air -> landed: within `AGL_LANDED_M` of the ground, nearly still, and not
asking for more than `THRUST_LANDED_FRACTION` of hover thrust, for
`LANDED_HOLD_S` seconds: PX4 passes three stages (ground contact, maybe landed, landed);
measured on PX4 v1.16 SIH, "Landing detected" comes 1.6-1.7 s after touchdown from a
0.7 m/s descent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

AGL_TAKEOFF_M = 0.15
VZ_TAKEOFF_M_S = 0.5
AGL_LANDED_M = 0.10
SPEED_LANDED_M_S = 0.2
THRUST_LANDED_FRACTION = 0.9
LANDED_HOLD_S = 1.7


@dataclass
class LandDetector:
    landed: bool = True
    _still_since_us: int | None = None

    def update(self, t_us: int, agl_m: float, velocity_ned_m_s, thrust: float, hover_thrust: float) -> bool:
        """Update and return the landed flag."""
        if self.landed:
            if agl_m > AGL_TAKEOFF_M or -velocity_ned_m_s[2] > VZ_TAKEOFF_M_S:
                self.landed = False
                self._still_since_us = None
            return self.landed
        speed = math.sqrt(sum(v * v for v in velocity_ned_m_s))
        still = agl_m < AGL_LANDED_M and speed < SPEED_LANDED_M_S and thrust < THRUST_LANDED_FRACTION * hover_thrust
        if not still:
            self._still_since_us = None
        elif self._still_since_us is None:
            self._still_since_us = t_us
        elif t_us - self._still_since_us >= LANDED_HOLD_S * 1e6:
            self.landed = True
        return self.landed
