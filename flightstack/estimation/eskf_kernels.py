"""The error-state Kalman filter's numeric kernels (`flightstack.estimation.eskf`), compiled.

Every IMU sample costs one prediction of the nominal state and of the 15x15 error
covariance; every pose one correction. In plain Python and filterpy that was ~60 us per
sample and ~150 us per pose, most of it call overhead on small arrays; compiled it is a few
us. These are numba functions; `eskf_aot` builds them ahead of time into one extension module
(what a flight loads), and numba compiles them at their first call where that module is
missing (`cache=True`: compiled on the first run after a change, loaded afterwards). They call
no BLAS or LAPACK (the innovation covariance is solved through its Cholesky factor in loops),
so that the module needs numpy alone.

Arrays, all float64, laid out as `eskf_layout` says (the kernels index them by number): the
nominal state `x`, the error covariance `P`, IMU samples as rows. J. Sola, "Quaternion
kinematics for the error-state Kalman filter" (2017), sec. 5 and 7: see `eskf`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ERROR_SIZE = 15
#: the error state's positions that a pose measures: dp and dtheta
MEASURED = (0, 1, 2, 6, 7, 8)


@njit(cache=True)
def nominal_step(x, f0, f1, f2, w0, w1, w2, dt, g):
    """The nominal kinematics over dt (Sola eq. 260): f is the specific force minus b_a, w the
    rotation over the step (rates minus b_g, times dt); the specific force rotated with the
    mid-step attitude q (x) Exp(w / 2) (second order). x is updated in place."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    mw = qw - 0.25 * (qx * w0 + qy * w1 + qz * w2)
    mx = qx + 0.25 * (qw * w0 + qy * w2 - qz * w1)
    my = qy + 0.25 * (qw * w1 - qx * w2 + qz * w0)
    mz = qz + 0.25 * (qw * w2 + qx * w1 - qy * w0)
    ax = (1 - 2 * (my * my + mz * mz)) * f0 + 2 * (mx * my - mw * mz) * f1 + 2 * (mx * mz + mw * my) * f2
    ay = 2 * (mx * my + mw * mz) * f0 + (1 - 2 * (mx * mx + mz * mz)) * f1 + 2 * (my * mz - mw * mx) * f2
    az = 2 * (mx * mz - mw * my) * f0 + 2 * (my * mz + mw * mx) * f1 + (1 - 2 * (mx * mx + my * my)) * f2 + g
    vx, vy, vz = x[3], x[4], x[5]
    x[0] = x[0] + vx * dt + 0.5 * ax * dt * dt
    x[1] = x[1] + vy * dt + 0.5 * ay * dt * dt
    x[2] = x[2] + vz * dt + 0.5 * az * dt * dt
    x[3], x[4], x[5] = vx + ax * dt, vy + ay * dt, vz + az * dt
    a = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if a < 1e-12:
        dw, s = 1.0, 0.5
    else:
        dw, s = math.cos(0.5 * a), math.sin(0.5 * a) / a
    dx, dy, dz = s * w0, s * w1, s * w2
    nw = qw * dw - qx * dx - qy * dy - qz * dz
    nx = qw * dx + qx * dw + qy * dz - qz * dy
    ny = qw * dy - qx * dz + qy * dw + qz * dx
    nz = qw * dz + qx * dy - qy * dx + qz * dw
    n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    x[6], x[7], x[8], x[9] = nw / n, nx / n, ny / n, nz / n


@njit(cache=True)
def predict_through(x, t_s, samples, first, last, g):
    """Carry the nominal state x (at t_s) through samples[first:last] (the output predictor);
    returns the new time. x is updated in place."""
    for k in range(first, last):
        dt = samples[k, 0] - t_s
        t_s = samples[k, 0]
        nominal_step(x, samples[k, 1] - x[10], samples[k, 2] - x[11], samples[k, 3] - x[12],
                     (samples[k, 4] - x[13]) * dt, (samples[k, 5] - x[14]) * dt, (samples[k, 6] - x[15]) * dt,
                     dt, g)
    return t_s


@njit(cache=True)
def _congruence(A, P, scratch):
    """P <- A P A^T in place (scratch: a work array of P's shape), skipping A's zeros: F, I - K H
    and the reset Jacobian are mostly identity. Each row's nonzero columns are listed in the first
    pass and only they are visited in the second (the same sums in the same order: 2.1 us a call,
    against 4.3 us testing all 15 x 15 x 15 of A's entries there)."""
    n = P.shape[0]
    nonzero = np.empty((n, n), np.int64)  # row i of A: its nonzero columns, ascending
    count = np.zeros(n, np.int64)
    for i in range(n):  # scratch = A P
        for j in range(n):
            scratch[i, j] = 0.0
        for k in range(n):
            a = A[i, k]
            if a != 0.0:
                nonzero[i, count[i]] = k
                count[i] += 1
                for j in range(n):
                    scratch[i, j] += a * P[k, j]
    for i in range(n):  # P = scratch A^T
        for j in range(n):
            s = 0.0
            for m in range(count[j]):
                k = nonzero[j, m]
                s += scratch[i, k] * A[j, k]
            P[i, j] = s


@njit(cache=True)
def propagate(x, P, f0, f1, f2, w0, w1, w2, dt, g, q_density, F, scratch):
    """One prediction of the filter: the nominal state (nominal_step) and P <- F P F^T + Q dt,
    with f and w as measured (biases not yet removed), w the rates [rad/s]. The error dynamics
    (Sola eq. 269): dp' = dv; dv' = -R [f - b_a]x dtheta - R db_a; dtheta' = -[w - b_g]x dtheta
    - db_g, so F = I + those blocks times dt, with Exp(w dt)^T for the attitude's own block.
    q_density: the 15 noise densities squared (per second); F, scratch: 15x15 work arrays."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    fx, fy, fz = f0 - x[10], f1 - x[11], f2 - x[12]
    wx, wy, wz = (w0 - x[13]) * dt, (w1 - x[14]) * dt, (w2 - x[15]) * dt
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    nominal_step(x, fx, fy, fz, wx, wy, wz, dt, g)
    F[:, :] = 0.0
    for i in range(ERROR_SIZE):
        F[i, i] = 1.0
    for i in range(3):
        F[i, 3 + i] = dt
        F[6 + i, 12 + i] = -dt
        # -R [f]x dt, row by row: (R [f]x)_ij = sum_k R_ik [f]x_kj
        F[3 + i, 6] = -dt * (R[i, 1] * fz - R[i, 2] * fy)
        F[3 + i, 7] = -dt * (R[i, 2] * fx - R[i, 0] * fz)
        F[3 + i, 8] = -dt * (R[i, 0] * fy - R[i, 1] * fx)
        for j in range(3):
            F[3 + i, 9 + j] = -dt * R[i, j]
    # Exp(w dt)^T (Rodrigues)
    a2 = wx * wx + wy * wy + wz * wz
    if a2 < 1e-16:
        s, c = 1.0, 0.0
    else:
        a = math.sqrt(a2)
        s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a2
    F[6, 6], F[7, 6], F[8, 6] = 1.0 - c * (wy * wy + wz * wz), -s * wz + c * wx * wy, s * wy + c * wx * wz
    F[6, 7], F[7, 7], F[8, 7] = s * wz + c * wx * wy, 1.0 - c * (wx * wx + wz * wz), -s * wx + c * wy * wz
    F[6, 8], F[7, 8], F[8, 8] = -s * wy + c * wx * wz, s * wx + c * wy * wz, 1.0 - c * (wx * wx + wy * wy)
    _congruence(F, P, scratch)
    for i in range(ERROR_SIZE):
        P[i, i] += q_density[i] * dt


@njit(cache=True)
def _cholesky(S):
    """The lower Cholesky factor L of a symmetric positive-definite S (S = L L^T)."""
    m = S.shape[0]
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(s) if i == j else s / L[j, j]
    return L


@njit(cache=True)
def _forward(L, b, z):
    """z <- L^-1 b (L lower triangular)."""
    for i in range(L.shape[0]):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * z[k]
        z[i] = s / L[i, i]


@njit(cache=True)
def _cholesky_solve(L, b, out):
    """out <- S^-1 b for S = L L^T: forward, then back substitution (no inverse, no BLAS)."""
    _forward(L, b, out)
    for i in range(L.shape[0] - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, L.shape[0]):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def correct(x, P, p_m, q_m, var_p, var_a, scratch):
    """Fuse a pose (position p_m, attitude q_m, variances var_p [m^2], var_a [rad^2]) into x
    and P, Joseph form; returns the NIS. Residual [p_m - p, Log(q^-1 (x) q_m)], H picks dp and
    dtheta; then the error is injected into the nominal state and reset, with the attitude
    error's reset Jacobian G = I - [dtheta / 2]x (Sola sec. 7.2)."""
    n = ERROR_SIZE
    qw, qx, qy, qz = x[6], -x[7], -x[8], -x[9]  # q^-1
    bw, bx, by, bz = q_m[0], q_m[1], q_m[2], q_m[3]
    ew = qw * bw - qx * bx - qy * by - qz * bz
    ex = qw * bx + qx * bw + qy * bz - qz * by
    ey = qw * by - qx * bz + qy * bw + qz * bx
    ez = qw * bz + qx * by - qy * bx + qz * bw
    if ew < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    vn = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = 2.0 if vn < 1e-12 else 2.0 * math.atan2(vn, ew) / vn
    y = np.empty(6)
    for i in range(3):
        y[i] = p_m[i] - x[i]
    y[3], y[4], y[5] = k * ex, k * ey, k * ez
    r = np.empty(6)
    r[0:3] = var_p
    r[3:6] = var_a
    PHT = np.empty((n, 6))
    for i in range(n):
        for j in range(6):
            PHT[i, j] = P[i, MEASURED[j]]
    S = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            S[i, j] = PHT[MEASURED[i], j]
        S[i, i] += r[i]
    L = _cholesky(S)
    K = np.empty((n, 6))  # K = P H^T S^-1, row by row: S k_i = (P H^T)_i
    for i in range(n):
        _cholesky_solve(L, PHT[i], K[i])
    dx = np.zeros(n)
    for i in range(n):
        for m in range(6):
            dx[i] += K[i, m] * y[m]
    z = np.empty(6)
    _forward(L, y, z)
    nis = 0.0  # y^T S^-1 y = |L^-1 y|^2
    for m in range(6):
        nis += z[m] * z[m]
    IKH = np.eye(n)
    for i in range(n):
        for j in range(6):
            IKH[i, MEASURED[j]] -= K[i, j]
    _congruence(IKH, P, scratch)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for m in range(6):
                s += K[i, m] * r[m] * K[j, m]
            P[i, j] += s
    # inject
    for i in range(6):
        x[i] += dx[i]
    t0, t1, t2 = dx[6], dx[7], dx[8]
    a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if a < 1e-12:
        dw, s_ = 1.0, 0.5
    else:
        dw, s_ = math.cos(0.5 * a), math.sin(0.5 * a) / a
    dqx, dqy, dqz = s_ * t0, s_ * t1, s_ * t2
    aw, ax, ay, az = x[6], x[7], x[8], x[9]
    nw = aw * dw - ax * dqx - ay * dqy - az * dqz
    nx = aw * dqx + ax * dw + ay * dqz - az * dqy
    ny = aw * dqy - ax * dqz + ay * dw + az * dqx
    nz = aw * dqz + ax * dqy - ay * dqx + az * dw
    qn = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    x[6], x[7], x[8], x[9] = nw / qn, nx / qn, ny / qn, nz / qn
    for i in range(6):
        x[10 + i] += dx[9 + i]
    # reset: P <- G P G^T
    G = np.eye(n)
    G[6, 7], G[6, 8] = 0.5 * t2, -0.5 * t1
    G[7, 6], G[7, 8] = -0.5 * t2, 0.5 * t0
    G[8, 6], G[8, 7] = 0.5 * t1, -0.5 * t0
    _congruence(G, P, scratch)
    return nis
