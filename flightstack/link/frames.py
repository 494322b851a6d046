"""NED/FRD (MAVLink, PX4) <-> ENU/FLU (the papers' z-up frames): the only place they meet.

The companion works in a z-up world frame as the papers do. We take ENU
(x east, y north, z up) for the world and FLU (x forward, y left, z up) for the
body, as MAVROS does. Conversions:

    p_enu = (p_ned.y, p_ned.x, -p_ned.z)          (the same for velocities)
    v_flu = (v_frd.x, -v_frd.y, -v_frd.z)         (body vectors: accelerations, rates)
    R_enu_flu = R_enu_ned R_ned_frd R_frd_flu,  R_enu_ned = [[0,1,0],[1,0,0],[0,0,-1]],
                                                 R_frd_flu = diag(1, -1, -1)

Both R_enu_ned and R_frd_flu are rotations by pi (about (1,1,0)/sqrt2 and about
x), so the attitude conversion is a quaternion product on each side.
Quaternions are (w, x, y, z) numpy arrays rotating body vectors into the world.
A heading (yaw) of 0 in NED (nose north) is pi/2 in ENU.
"""

from __future__ import annotations

import math

import numpy as np

from flightstack.geometry import floats, quat_conj, quat_product

_S = math.sqrt(0.5)
Q_ENU_NED = np.array([0.0, _S, _S, 0.0])  # rotation taking NED coordinates to ENU
Q_FRD_FLU = np.array([0.0, 1.0, 0.0, 0.0])  # rotation taking FLU coordinates to FRD


def ned_to_enu(v) -> np.ndarray:
    return np.array([v[1], v[0], -v[2]], dtype=float)


def enu_to_ned(v) -> np.ndarray:
    return np.array([v[1], v[0], -v[2]], dtype=float)


def frd_to_flu(v) -> np.ndarray:
    return np.array([v[0], -v[1], -v[2]], dtype=float)


flu_to_frd = frd_to_flu  # the same sign flip both ways


_Q_ENU_NED = tuple(Q_ENU_NED.tolist())
_Q_FRD_FLU = tuple(Q_FRD_FLU.tolist())
_Q_NED_ENU = tuple(quat_conj(Q_ENU_NED).tolist())
_Q_FLU_FRD = tuple(quat_conj(Q_FRD_FLU).tolist())


def _between(world, q, body) -> tuple[float, float, float, float]:
    """world q body, w >= 0: on floats (every pose and setpoint; a third of numpy's cost)."""
    p = quat_product(quat_product(world, floats(q)), body)
    return p if p[0] >= 0.0 else (-p[0], -p[1], -p[2], -p[3])


def q_ned_frd_to_enu_flu(q_ned_frd) -> np.ndarray:
    return np.array(_between(_Q_ENU_NED, q_ned_frd, _Q_FRD_FLU))


def q_enu_flu_to_ned_frd(q_enu_flu) -> tuple[float, float, float, float]:
    """As floats: on its way to the wire."""
    return _between(_Q_NED_ENU, q_enu_flu, _Q_FLU_FRD)


def yaw_ned_to_enu(yaw_ned: float) -> float:
    return math.atan2(math.cos(yaw_ned), math.sin(yaw_ned))  # pi/2 - yaw, wrapped


yaw_enu_to_ned = yaw_ned_to_enu  # the map psi -> pi/2 - psi is its own inverse
