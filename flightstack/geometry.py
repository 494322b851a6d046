"""The companion's rotation maths in one place: unit quaternions (w, x, y, z), rotation
matrices, rotation vectors. Frame-free: the link layer (`flightstack.link.frames`) says which
frames a quaternion joins; everywhere else they are the papers' z-up ENU world and FLU body.
"""

from __future__ import annotations

import math

import numpy as np


def floats(v) -> list | tuple:
    """A small vector's entries as Python floats (numpy's scalars cost ~3x in arithmetic)."""
    return v.tolist() if isinstance(v, np.ndarray) else v


def quat_product(a, b) -> tuple[float, float, float, float]:
    """The Hamilton product a b of two quaternions given as sequences of floats."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(quat_product(floats(a), floats(b)))


def quat_conj(q: np.ndarray) -> np.ndarray:
    w, x, y, z = floats(q)
    return np.array([w, -x, -y, -z])


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q): body vectors into the world."""
    w, x, y, z = floats(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_exp(theta: np.ndarray) -> np.ndarray:
    """Exp: rotation vector -> unit quaternion."""
    a = math.sqrt(float(theta @ theta))
    if a < 1e-12:
        return np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * theta[0], s * theta[1], s * theta[2]])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Log: unit quaternion -> rotation vector (shortest)."""
    if q[0] < 0.0:
        q = -q
    v = q[1:]
    n = math.sqrt(float(v @ v))
    if n < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(n, q[0]) / n * v


def rotation_of_vector(x: float, y: float, z: float) -> np.ndarray:
    """R(Exp(theta)) for a rotation vector theta = (x, y, z) (Rodrigues)."""
    a2 = x * x + y * y + z * z
    if a2 < 1e-16:
        return np.array([[1.0, -z, y], [z, 1.0, -x], [-y, x, 1.0]])
    a = math.sqrt(a2)
    s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a2
    return np.array([
        [1.0 - c * (y * y + z * z), -s * z + c * x * y, s * y + c * x * z],
        [s * z + c * x * y, 1.0 - c * (x * x + z * z), -s * x + c * y * z],
        [-s * y + c * x * z, s * x + c * y * z, 1.0 - c * (x * x + y * y)],
    ])


def skew(v: np.ndarray) -> np.ndarray:
    x, y, z = floats(v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def quat_from_euler_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """q of Rz(psi) Ry(theta) Rx(phi), (w, x, y, z)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def heading(q_enu_flu: np.ndarray) -> float:
    """ENU yaw of an attitude (0 east, pi/2 north)."""
    R = rotation(q_enu_flu)
    return math.atan2(R[1, 0], R[0, 0])
