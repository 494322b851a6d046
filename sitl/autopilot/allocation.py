"""Control allocation: collective thrust and body torques -> rotor speed commands.

Inverts the "+" mixer of paper 003 eq. 6 (in FRD, see `sitl.dynamics.quadrotor`):

    a_1 + a_2 + a_3 + a_4 = F / b          (a_i = w_i^2)
    a_1 - a_3             = tau_x / (d b)
    a_2 - a_4             = tau_y / (d b)
    a_1 - a_2 + a_3 - a_4 = tau_z / k

When the solution leaves the rotor range [w_min^2, w_max^2]: roll/pitch is
scaled down only if it cannot fit at all, the collective is shifted to make
room for roll/pitch (PX4 MC_AIRMODE = 1 behaviour), and yaw gets whatever share
fits without moving the collective (yaw never raises the thrust).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from sitl.rotation import Vec3


@dataclass(frozen=True)
class AirframeModel:
    """The autopilot's model of its airframe (VEH_* parameters)."""

    b: float  # VEH_KF
    k: float  # VEH_KM
    d: float  # VEH_ARM_LEN
    w_min: float  # VEH_W_MIN
    w_max: float  # VEH_W_MAX
    thrust_max_n: float  # VEH_THR_MAX


@dataclass(frozen=True)
class Allocation:
    w_cmd: tuple[float, float, float, float]  # rotor speed commands [rad/s]
    limited: tuple[bool, bool, bool]  # roll, pitch, yaw torque could not be delivered in full


def allocate(thrust: float, torque_frd: Vec3, m: AirframeModel) -> Allocation:
    """Rotor speed commands for normalised thrust (0..1) and torques [N m] (compiled: `_allocate`)."""
    w0, w1, w2, w3, limited_rp, limited_y = _allocate(float(thrust), float(torque_frd[0]), float(torque_frd[1]),
                                                      float(torque_frd[2]), m.b, m.d, m.k, m.w_min, m.w_max,
                                                      m.thrust_max_n)
    return Allocation((w0, w1, w2, w3), (limited_rp, limited_rp, limited_y))


@njit(cache=True)
def _allocate(thrust, tx, ty, tz, b, arm, k, w_min, w_max, thrust_max_n):
    lo, hi = w_min * w_min, w_max * w_max
    c = thrust * thrust_max_n / (4.0 * b)  # a_i for zero torque
    rx = tx / (2.0 * arm * b)
    ry = ty / (2.0 * arm * b)
    yz = tz / (4.0 * k)
    rp = (rx, ry, -rx, -ry)  # roll/pitch differential per rotor
    yw = (yz, -yz, yz, -yz)  # yaw differential per rotor
    # 1. roll/pitch scaled down if it alone cannot fit the rotor range
    spread = max(rp) - min(rp)
    s_rp = min(1.0, (hi - lo) / spread) if spread > 0.0 else 1.0
    d = (s_rp * rp[0], s_rp * rp[1], s_rp * rp[2], s_rp * rp[3])
    # 2. collective shifted so that roll/pitch fit (attitude before thrust)
    low, high = c + min(d), c + max(d)
    if low < lo:
        c += lo - low
    elif high > hi:
        c -= high - hi
    # 3. the largest share of yaw that fits without moving the collective
    s_y = 1.0
    for i in range(4):
        a, y = c + d[i], yw[i]
        if y > 0.0:
            s_y = min(s_y, (hi - a) / y)
        elif y < 0.0:
            s_y = min(s_y, (lo - a) / y)
    s_y = max(0.0, s_y)
    w0 = math.sqrt(min(hi, max(lo, c + d[0] + s_y * yw[0])))
    w1 = math.sqrt(min(hi, max(lo, c + d[1] + s_y * yw[1])))
    w2 = math.sqrt(min(hi, max(lo, c + d[2] + s_y * yw[2])))
    w3 = math.sqrt(min(hi, max(lo, c + d[3] + s_y * yw[3])))
    return w0, w1, w2, w3, s_rp < 1.0, s_y < 1.0
