"""Quadrotor rigid-body dynamics in NED/FRD, integrated with fixed-step RK4.

Pure and deterministic: every function takes the state, inputs and parameters
explicitly and returns new values; the numba kernels compile to the same
floating-point operations on every run (no fastmath), so a run is repeatable
bit for bit.

State of one vehicle, a float64 vector of length `STATE_SIZE`:

====== ============ ========================================================
index  symbol       meaning
====== ============ ========================================================
0:3    p_ned        position of the centre of mass in the local NED frame [m]
3:6    v_ned        velocity in NED [m/s]
6:10   q            unit quaternion (w, x, y, z) rotating body FRD -> NED
10:13  omega_frd    body angular rate in FRD [rad/s]
13:17  w            rotor speeds w_1..w_4 [rad/s]
====== ============ ========================================================

Equations (body FRD, world NED, gravity +z):

    m v'      = R(q) [0, 0, -T] + m g e3 - R(q) D R(q)^T v + f_ext
    q'        = 1/2 q (x) [0, omega]
    I omega'  = tau - omega x (I omega) - c_w omega + tau_ext
    w_i'      = (w_cmd_i - w_i) / tau_m               (first-order motor lag)

with rotor forces and drag torques f_i = b w_i^2, g_i = k w_i^2 (paper 003 eq. 5)
and the "+" mixer of paper 003 eq. 6. Paper 003 writes eq. 6 in a z-up body
frame (FLU); in FRD the roll row is unchanged and the pitch and yaw rows change
sign, so with rotor 1 left, 2 front, 3 right, 4 rear (1 and 3 counter-clockwise
seen from above):

    T     = b (w_1^2 + w_2^2 + w_3^2 + w_4^2)            (= u_1)
    tau_x = d b (w_1^2 - w_3^2)                          (=  u_2)
    tau_y = d b (w_2^2 - w_4^2)                          (= -u_3)
    tau_z = k (w_1^2 - w_2^2 + w_3^2 - w_4^2)            (= -u_4)

Rotor gyroscopic and inflow effects are neglected.

Ground contact (flat ground; the CoM rests at z = `ground_z`): after each RK4
step, a vehicle below the ground is put back on it and its downward velocity
removed (a perfectly inelastic touchdown: no bounce, no sinking). While it is on
the ground and the net vertical force (weight, thrust, external force) does not
lift it, it rests: velocity and body rates are zero and the landing gear holds
it level (yaw kept). It leaves the ground as soon as thrust exceeds the load.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

STATE_SIZE = 17
# the state's parts, for code outside the kernels: X[i, QUAT] is vehicle i's attitude
POS, VEL, QUAT, RATES, ROTORS = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 17)

# Parameter vector layout (see `pack_params`).
P_MASS, P_IXX, P_IYY, P_IZZ, P_D, P_B, P_K, P_TAU_M = 0, 1, 2, 3, 4, 5, 6, 7
P_W_MIN, P_W_MAX, P_DRAG_X, P_DRAG_Y, P_DRAG_Z, P_DRAG_W, P_GROUND_Z, P_G = 8, 9, 10, 11, 12, 13, 14, 15
PARAM_SIZE = 16


def pack_params(model, gravity_m_s2: float = 9.80665, ground_z_m: float = 0.0) -> np.ndarray:
    """Parameter vector of one vehicle from a `VehicleModel`."""
    p = np.zeros(PARAM_SIZE)
    p[P_MASS] = model.mass_kg
    p[P_IXX], p[P_IYY], p[P_IZZ] = model.inertia_kg_m2
    p[P_D] = model.arm_length_m
    p[P_B] = model.thrust_coef_n_s2
    p[P_K] = model.torque_coef_n_m_s2
    p[P_TAU_M] = model.motor_time_constant_s
    p[P_W_MIN] = model.rotor_speed_min_rad_s
    p[P_W_MAX] = model.rotor_speed_max_rad_s
    p[P_DRAG_X], p[P_DRAG_Y], p[P_DRAG_Z] = model.linear_drag_n_s_m
    p[P_DRAG_W] = model.angular_drag_n_m_s
    p[P_GROUND_Z] = ground_z_m
    p[P_G] = gravity_m_s2
    return p


def initial_state(p_ned=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> np.ndarray:
    """A vehicle at rest, level, rotors stopped."""
    x = np.zeros(STATE_SIZE)
    x[0:3] = p_ned
    x[6] = math.cos(0.5 * yaw_rad)
    x[9] = math.sin(0.5 * yaw_rad)
    return x


@njit(cache=True, error_model="numpy")
def _rotation(w, x, y, z):
    """Entries of R(q), row by row, for q = (w, x, y, z) (no allocation)."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )


@njit(cache=True, error_model="numpy")
def rotation_matrix(q):
    """R(q): body FRD -> NED for q = (w, x, y, z), as a 3x3 array."""
    return np.array(_rotation(q[0], q[1], q[2], q[3])).reshape(3, 3)


@njit(cache=True, error_model="numpy", inline="always")
def derivative_into(x, w_cmd, p, f_ext_ned, tau_ext_frd, dx):
    """Write x' for one vehicle into dx; see the module docstring for the equations."""
    m = p[P_MASS]
    Ixx, Iyy, Izz = p[P_IXX], p[P_IYY], p[P_IZZ]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = _rotation(qw, qx, qy, qz)
    vn, ve, vd = x[3], x[4], x[5]
    # body-frame velocity v_b = R^T v
    vbx = R00 * vn + R10 * ve + R20 * vd
    vby = R01 * vn + R11 * ve + R21 * vd
    vbz = R02 * vn + R12 * ve + R22 * vd
    b, k, d = p[P_B], p[P_K], p[P_D]
    w1, w2, w3, w4 = x[13] * x[13], x[14] * x[14], x[15] * x[15], x[16] * x[16]
    T = b * (w1 + w2 + w3 + w4)
    tau_x = d * b * (w1 - w3)
    tau_y = d * b * (w2 - w4)
    tau_z = k * (w1 - w2 + w3 - w4)
    # body force: thrust along -z plus linear drag
    fbx = -p[P_DRAG_X] * vbx
    fby = -p[P_DRAG_Y] * vby
    fbz = -T - p[P_DRAG_Z] * vbz
    dx[0] = vn
    dx[1] = ve
    dx[2] = vd
    dx[3] = (R00 * fbx + R01 * fby + R02 * fbz + f_ext_ned[0]) / m
    dx[4] = (R10 * fbx + R11 * fby + R12 * fbz + f_ext_ned[1]) / m
    dx[5] = (R20 * fbx + R21 * fby + R22 * fbz + f_ext_ned[2]) / m + p[P_G]
    # quaternion kinematics q' = 1/2 q (x) (0, omega)
    wx, wy, wz = x[10], x[11], x[12]
    dx[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dx[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    dx[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    dx[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    # Euler's equations with diagonal inertia
    c = p[P_DRAG_W]
    dx[10] = (tau_x - (Izz - Iyy) * wy * wz - c * wx + tau_ext_frd[0]) / Ixx
    dx[11] = (tau_y - (Ixx - Izz) * wz * wx - c * wy + tau_ext_frd[1]) / Iyy
    dx[12] = (tau_z - (Iyy - Ixx) * wx * wy - c * wz + tau_ext_frd[2]) / Izz
    # rotor lag
    inv_tau = 1.0 / p[P_TAU_M]
    for i in range(4):
        dx[13 + i] = (w_cmd[i] - x[13 + i]) * inv_tau


@njit(cache=True, error_model="numpy")
def rotor_wrench(w, p):
    """Collective thrust T [N] and FRD torques [N m] of rotor speeds w (paper 003 eq. 5-6)."""
    b, k, d = p[P_B], p[P_K], p[P_D]
    w1, w2, w3, w4 = w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]
    return b * (w1 + w2 + w3 + w4), d * b * (w1 - w3), d * b * (w2 - w4), k * (w1 - w2 + w3 - w4)


@njit(cache=True, error_model="numpy")
def _ground_contact(x, p, f_ext_ned):
    """Inelastic, non-penetrating ground contact applied after a step (in place); True if it acted."""
    ground_z = p[P_GROUND_Z]
    if x[2] < ground_z:
        return False
    x[2] = ground_z
    if x[5] > 0.0:
        x[5] = 0.0
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    R22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    T = rotor_wrench(x[13:17], p)[0]
    net_down_n = p[P_MASS] * p[P_G] - T * R22 + f_ext_ned[2]
    if net_down_n >= 0.0:
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[3] = 0.0
        x[4] = 0.0
        x[5] = 0.0
        x[6] = math.cos(0.5 * yaw)
        x[7] = 0.0
        x[8] = 0.0
        x[9] = math.sin(0.5 * yaw)
        x[10] = 0.0
        x[11] = 0.0
        x[12] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _rk4_into(x, w_cmd, p, f_ext_ned, tau_ext_frd, dt, contact, scratch):
    """One RK4 step of x in place; scratch is a (5, STATE_SIZE) work array."""
    k1, k2, k3, k4, xs = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    n = x.shape[0]
    derivative_into(x, w_cmd, p, f_ext_ned, tau_ext_frd, k1)
    for j in range(n):
        xs[j] = x[j] + 0.5 * dt * k1[j]
    derivative_into(xs, w_cmd, p, f_ext_ned, tau_ext_frd, k2)
    for j in range(n):
        xs[j] = x[j] + 0.5 * dt * k2[j]
    derivative_into(xs, w_cmd, p, f_ext_ned, tau_ext_frd, k3)
    for j in range(n):
        xs[j] = x[j] + dt * k3[j]
    derivative_into(xs, w_cmd, p, f_ext_ned, tau_ext_frd, k4)
    for j in range(n):
        x[j] += (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    norm = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for j in range(6, 10):
        x[j] /= norm
    if contact:
        _ground_contact(x, p, f_ext_ned)


@njit(cache=True, error_model="numpy")
def step_fleet(X, W_cmd, P, F_ext, Tau_ext, dt, n_steps):
    """Advance every vehicle (rows of X) by n_steps RK4 steps of dt, in place.

    Inputs (rotor commands, external wrenches) are held over the n_steps.
    """
    scratch = np.empty((5, STATE_SIZE))
    for _ in range(n_steps):
        for i in range(X.shape[0]):
            _rk4_into(X[i], W_cmd[i], P[i], F_ext[i], Tau_ext[i], dt, True, scratch)
