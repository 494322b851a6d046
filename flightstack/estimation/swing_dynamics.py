"""The swing of a cable-suspended payload under one vehicle (paper 001 §1, eq. 1, 5, 6).

z-up world (the paper's). theta = (theta_x, theta_y): theta_x the angle between the cable's
projection on the X-Z plane and the Z axis, theta_y the angle between the cable and that
projection; so the unit vector from the vehicle to the payload is

    n(theta) = (S_x C_y, S_y, -C_x C_y)

(the payload at xi + l n), which is what the paper's M_x = m l (dn/dtheta)^T implies. The
swing dynamics (eq. 1), with the vehicle's acceleration xi'' as input:

    M_x xi'' + M_theta theta'' + V_c theta' + G = 0

V_c with ERRATA's correction (its (1,2) entry holds theta_x', so that M_theta' - 2 V_c is
skew), and h_theta of eq. 5 with ERRATA's first component m l S_x C_y, for which
h_theta = m (p - xi + l e3) and h_theta' = M_x^T theta' (eq. 6) hold.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_M_S2 = 9.80665


def cable_unit_vector(theta: np.ndarray) -> np.ndarray:
    """n(theta): the unit vector from the vehicle to the payload."""
    Sx, Cx, Sy, Cy = math.sin(theta[0]), math.cos(theta[0]), math.sin(theta[1]), math.cos(theta[1])
    return np.array([Sx * Cy, Sy, -Cx * Cy])


def cable_jacobian(theta: np.ndarray) -> np.ndarray:
    """dn/dtheta (3 x 2); M_x = m l J^T."""
    Sx, Cx, Sy, Cy = math.sin(theta[0]), math.cos(theta[0]), math.sin(theta[1]), math.cos(theta[1])
    return np.array([[Cx * Cy, -Sx * Sy], [0.0, Cy], [Sx * Cy, Cx * Sy]])


def swing_angles(n: np.ndarray) -> np.ndarray:
    """theta from a vector along the cable, vehicle to payload (any length)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    return np.array([math.atan2(n[0], -n[2]), math.asin(max(-1.0, min(1.0, n[1])))])


def M_x(theta: np.ndarray, m: float, l: float) -> np.ndarray:
    return m * l * cable_jacobian(theta).T


def M_theta(theta: np.ndarray, m: float, l: float) -> np.ndarray:
    Cy = math.cos(theta[1])
    return m * l * l * np.diag([Cy * Cy, 1.0])


def V_c(theta: np.ndarray, dtheta: np.ndarray, m: float, l: float) -> np.ndarray:
    SyCy = math.sin(theta[1]) * math.cos(theta[1])
    return m * l * l * np.array([[-SyCy * dtheta[1], -SyCy * dtheta[0]], [SyCy * dtheta[0], 0.0]])


def G(theta: np.ndarray, m: float, l: float, g: float = GRAVITY_M_S2) -> np.ndarray:
    Sx, Cx, Sy, Cy = math.sin(theta[0]), math.cos(theta[0]), math.sin(theta[1]), math.cos(theta[1])
    return m * g * l * np.array([Sx * Cy, Cx * Sy])


def h_theta(theta: np.ndarray, m: float, l: float) -> np.ndarray:
    """Eq. 5 (ERRATA): m l (S_x C_y, S_y, 1 - C_x C_y)."""
    Sx, Cx, Sy, Cy = math.sin(theta[0]), math.cos(theta[0]), math.sin(theta[1]), math.cos(theta[1])
    return m * l * np.array([Sx * Cy, Sy, 1.0 - Cx * Cy])


def swing_acceleration(theta: np.ndarray, dtheta: np.ndarray, xi_dd: np.ndarray, m: float, l: float,
                       g: float = GRAVITY_M_S2) -> np.ndarray:
    """theta'' from eq. 1 (xi'' the vehicle's acceleration, z-up)."""
    rhs = M_x(theta, m, l) @ xi_dd + V_c(theta, dtheta, m, l) @ dtheta + G(theta, m, l, g)
    return -rhs / np.diag(M_theta(theta, m, l))  # M_theta is diagonal


def potential_energy(theta: np.ndarray, m: float, l: float, g: float = GRAVITY_M_S2) -> float:
    """E_b of eq. 10: m g l (1 - C_x C_y)."""
    return m * g * l * (1.0 - math.cos(theta[0]) * math.cos(theta[1]))
