"""Quaternion and rotation helpers on plain float tuples.

Quaternions are (w, x, y, z), Hamilton convention; `q` rotates body FRD vectors
into NED (as PX4's `vehicle_attitude.q`). Euler angles are ZYX (yaw, pitch,
roll). Plain floats: for 3- and 4-vectors this is several times faster than
numpy, whose per-call overhead dominates at this size. The helpers marked
`register_jitable` are also compiled into the numba kernels that call them (the
per-period sensor kernel): one implementation, the same arithmetic in both, and no
cost to Python callers (the decorator returns the function itself).
"""

from __future__ import annotations

import math

from numba.extending import register_jitable

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


@register_jitable
def q_mul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@register_jitable
def q_conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


@register_jitable
def q_normalize(q: Quat) -> Quat:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@register_jitable
def q_canonical(q: Quat) -> Quat:
    """The representative with w >= 0 (q and -q are the same rotation)."""
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


@register_jitable
def q_rotate(q: Quat, v: Vec3) -> Vec3:
    """R(q) v: a body vector expressed in NED."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 (q_vec x v)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


@register_jitable
def q_rotate_inv(q: Quat, v: Vec3) -> Vec3:
    """R(q)^T v: an NED vector expressed in the body frame."""
    return q_rotate(q_conj(q), v)


def dcm(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """The rotation matrix of q (w, x, y, z), rows."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@register_jitable
def dcm_z(q: Quat) -> Vec3:
    """Third column of R(q): the body z axis in NED (thrust acts along its negative)."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


@register_jitable
def q_from_euler(roll: float, pitch: float, yaw: float) -> Quat:
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@register_jitable
def q_to_euler(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad, ZYX."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, s)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def yaw_of(q: Quat) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@register_jitable
def q_from_two_vectors(a: Vec3, b: Vec3) -> Quat:
    """Shortest rotation taking unit vector a onto unit vector b."""
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if d < -1.0 + 1e-9:
        # opposite vectors: rotate by pi about any axis orthogonal to a
        axis = (0.0, -a[2], a[1]) if abs(a[0]) < 0.9 else (-a[2], 0.0, a[0])
        return q_normalize((0.0, axis[0], axis[1], axis[2]))
    return q_normalize((1.0 + d, cx, cy, cz))


@register_jitable
def q_from_rotation_matrix(x_axis: Vec3, y_axis: Vec3, z_axis: Vec3) -> Quat:
    """Quaternion of the rotation whose columns are the body axes expressed in NED."""
    m00, m10, m20 = x_axis
    m01, m11, m21 = y_axis
    m02, m12, m22 = z_axis
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return q_canonical(q_normalize(q))


@register_jitable
def q_log(q: Quat) -> Vec3:
    """Rotation vector (axis times angle, shortest way) of a unit quaternion."""
    w, x, y, z = q_canonical(q)
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(n, w) / n
    return (k * x, k * y, k * z)


@register_jitable
def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
