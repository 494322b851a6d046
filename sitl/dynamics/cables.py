"""A point-mass payload hung from N vehicles by massless inextensible cables (paper 000 §3.1).

Frames: world NED, body FRD. Generalised velocities u = (v_1, w_1, ..., v_N, w_N, v_p):
each vehicle's CoM velocity (world) and body rate (body), the payload's velocity.
Mass matrix M = blockdiag(m_1 I, J_1, ..., m_N I, J_N, m_p I).

Constraints. Cable k joins vehicle i at the attach point a_k = r_i + R_i o_k (o_k the
body-frame offset, zero by default) to the payload r_p. With d_k = a_k - r_p we write it
as a unilateral constraint

    g_k = L_k^2 - |d_k|^2 >= 0          (paper 000 eq. 21, with the sign giving "slack" > 0)

and, while the payload rests on the ground, g_0 = z_ground - z_p >= 0 (NED: z down).
Differentiating twice (paper 000 eq. 22-23; ERRATA: the payload block -2 d^T belongs to A):

    g_k'' = J_k u' + c_k,   J_k u' = -2 d_k^T v_i' + 2 d_k^T R_i [o_k]x w_i' + 2 d_k^T v_p'
    c_k = -2 |d_k'|^2 - 2 d_k^T R_i (w_i x (w_i x o_k)),   d_k' = v_i + R_i (w_i x o_k) - v_p

Udwadia-Kalaba (paper 000 eq. 24, ERRATA: the circled operator is the Kronecker product
M (x) I_3): with the unconstrained accelerations a = M^-1 Q (thrust, drag, gravity,
rotor torques: what `quadrotor.derivative_into` gives without external force), the
constrained ones are

    u' = a + M^-1/2 (J M^-1/2)^+ (b - J a),  b = -c - 2 alpha g' - beta^2 g

where the Baumgarte term (paper 000 eq. 26-27; eq. 25 means g and g') replaces the
target g'' = 0 by g'' = -2 alpha g' - beta^2 g, so that drift decays instead of growing.
For independent constraints this is u' = a + M^-1 J^T mu with the multipliers
K mu = b - J a, K = J M^-1 J^T. The constraint force of cable k is J_k^T mu_k: on the
vehicle -2 d_k mu_k at the attach point (pulling it towards the payload), on the payload
+2 d_k mu_k; its tension is T_k = 2 |d_k| mu_k. The ground's is an upward normal force mu_0.

Cables only pull (the switching rule). Every cable is taut or slack, and the payload
rests on the ground or not; the integrator keeps these flags and revises them after every
step (`_contacts`):
- the candidates are the taut cables (unless shorter than L - `SLACK_GAP_M`), the slack
  cables whose length has reached L, and the ground if the payload rests on it or reached it;
- over the coming step none of them may end stretching (or sinking): with the free
  accelerations a, find impulses mu_hat >= 0 with w = g' + dt (J a + c) + K mu_hat >= 0 and
  mu_hat w = 0, the velocity-level contact problem of time-stepping schemes (Moreau,
  Stewart-Trinkle). A candidate with mu_hat > 0 is taut (resting), the others are slack.
  Including the step's force impulse dt (J a + c) matters: a jerk on one cable sets its
  neighbours apart at speeds of the order of a dt, which the pull of their vehicles undoes
  within the step; deciding on velocities alone makes rigid cables chatter at the step rate;
- a constraint that has come into action tightens through an inelastic jerk: first the
  overshoot of the step (at most the closing speed times dt) is removed from every acting
  constraint at once by the smallest mass-weighted displacement (J dx = -g,
  dx = M^-1 J^T lam), which leaves the centre of mass where it was; then the impulses
  K mu_hat = -g' stop every acting constraint from stretching or separating,
  u_plus = u_minus + M^-1 J^T mu_hat. They are internal (equal and opposite on vehicle and
  payload), so total momentum is kept, and being the M-orthogonal projection of the
  velocities they never add kinetic energy;
- within the step, the taut cables take part in the solve above; one whose multiplier comes
  out negative (it would push) is dropped for that step (active-set iteration on the most
  negative multiplier); the reported tensions, 2 |d_k| mu_k, are never negative.
The payload on the ground is the same kind of constraint, with viscous ground friction
while it rests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.dynamics import quadrotor as quad

# payload state: position (3), velocity (3), world NED
PAYLOAD_STATE_SIZE = 6
PAYLOAD_POS, PAYLOAD_VEL = slice(0, 3), slice(3, 6)  # the payload state's parts (position, velocity NED)
# payload parameters
PP_MASS, PP_DRAG, PP_GROUND_Z, PP_G, PP_FRICTION, PP_ALPHA, PP_BETA = 0, 1, 2, 3, 4, 5, 6
PP_WIND = slice(7, 10)  # the air's velocity, NED [m/s]: the drag is on the payload's velocity through it
PAYLOAD_PARAM_SIZE = 10
SLACK_GAP_M = 1e-3  # a taut cable shorter than L by more than this is slack
REDUNDANT_PIVOT = 1e-9  # a Cholesky pivot this small (relative) marks a redundant constraint
ZERO3 = np.zeros(3)


def pack_payload_params(mass_kg: float, drag_n_s_m: float, ground_z_m: float, gravity_m_s2: float,
                        baumgarte_alpha: float, baumgarte_beta: float, ground_friction_n_s_m: float | None = None):
    p = np.zeros(PAYLOAD_PARAM_SIZE)
    p[PP_MASS] = mass_kg
    p[PP_DRAG] = drag_n_s_m
    p[PP_GROUND_Z] = ground_z_m
    p[PP_G] = gravity_m_s2
    p[PP_FRICTION] = 10.0 * mass_kg if ground_friction_n_s_m is None else ground_friction_n_s_m
    p[PP_ALPHA] = baumgarte_alpha
    p[PP_BETA] = baumgarte_beta
    return p


@njit(cache=True, error_model="numpy", inline="always")
def _attach(x, o):
    """For vehicle state x and body offset o: attach point a = r + R o, its velocity
    a' = v + R (w x o), the term R (w x (w x o)), and R (row-major, 9 scalars)."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    ox, oy, oz = o[0], o[1], o[2]
    wx, wy, wz = x[10], x[11], x[12]
    wox, woy, woz = wy * oz - wz * oy, wz * ox - wx * oz, wx * oy - wy * ox
    wwx, wwy, wwz = wy * woz - wz * woy, wz * wox - wx * woz, wx * woy - wy * wox
    ax = x[0] + r00 * ox + r01 * oy + r02 * oz
    ay = x[1] + r10 * ox + r11 * oy + r12 * oz
    az = x[2] + r20 * ox + r21 * oy + r22 * oz
    dax = x[3] + r00 * wox + r01 * woy + r02 * woz
    day = x[4] + r10 * wox + r11 * woy + r12 * woz
    daz = x[5] + r20 * wox + r21 * woy + r22 * woz
    cx = r00 * wwx + r01 * wwy + r02 * wwz
    cy = r10 * wwx + r11 * wwy + r12 * wwz
    cz = r20 * wwx + r21 * wwy + r22 * wwz
    return (ax, ay, az), (dax, day, daz), (cx, cy, cz), (r00, r01, r02, r10, r11, r12, r20, r21, r22)


@njit(cache=True, error_model="numpy", inline="always")
def _rows(X, Xp, Pp, cv, cl, co, use, n_rows, veh, D, Lb, g, dg, c):
    """Fill, for the constraints in `use` (cable indices, -1 = ground), the vehicle index,
    the world-frame d (cables), the body-frame rotational Jacobian per unit multiplier,
    and g, g', c of the module docstring."""
    for r in range(n_rows):
        k = use[r]
        if k < 0:  # ground: g = z_ground - z_p
            veh[r] = -1
            g[r] = Pp[PP_GROUND_Z] - Xp[2]
            dg[r] = -Xp[5]
            c[r] = 0.0
            continue
        i = cv[k]
        a, da, rwwo, R = _attach(X[i], co[k])
        dx, dy, dz = a[0] - Xp[0], a[1] - Xp[1], a[2] - Xp[2]
        ddx, ddy, ddz = da[0] - Xp[3], da[1] - Xp[4], da[2] - Xp[5]
        veh[r] = i
        D[r, 0], D[r, 1], D[r, 2] = dx, dy, dz
        g[r] = cl[k] * cl[k] - (dx * dx + dy * dy + dz * dz)
        dg[r] = -2.0 * (dx * ddx + dy * ddy + dz * ddz)
        c[r] = -2.0 * (ddx * ddx + ddy * ddy + ddz * ddz) - 2.0 * (dx * rwwo[0] + dy * rwwo[1] + dz * rwwo[2])
        # J_k on w_i: 2 d^T R [o]x, as a body vector 2 [o]x^T R^T d = -2 o x (R^T d)
        bx = R[0] * dx + R[3] * dy + R[6] * dz
        by = R[1] * dx + R[4] * dy + R[7] * dz
        bz = R[2] * dx + R[5] * dy + R[8] * dz
        o = co[k]
        Lb[r, 0] = -2.0 * (o[1] * bz - o[2] * by)
        Lb[r, 1] = -2.0 * (o[2] * bx - o[0] * bz)
        Lb[r, 2] = -2.0 * (o[0] * by - o[1] * bx)


@njit(cache=True, error_model="numpy", inline="always")
def _delivery_matrix(P, Pp, veh, D, Lb, n_rows, K):
    """K = J M^-1 J^T for the rows."""
    mp = Pp[PP_MASS]
    for a in range(n_rows):
        for b in range(a, n_rows):
            ia, ib = veh[a], veh[b]
            if ia < 0 and ib < 0:
                s = 1.0 / mp
            elif ia < 0:
                s = -2.0 * D[b, 2] / mp  # payload block: J_p = +2 d (cable) or (0, 0, -1) (ground)
            elif ib < 0:
                s = -2.0 * D[a, 2] / mp
            else:
                dd = D[a, 0] * D[b, 0] + D[a, 1] * D[b, 1] + D[a, 2] * D[b, 2]
                s = 4.0 * dd / mp
                if ia == ib:
                    s += 4.0 * dd / P[ia, quad.P_MASS]
                    s += (Lb[a, 0] * Lb[b, 0] / P[ia, quad.P_IXX] + Lb[a, 1] * Lb[b, 1] / P[ia, quad.P_IYY]
                          + Lb[a, 2] * Lb[b, 2] / P[ia, quad.P_IZZ])
            K[a, b] = s
            K[b, a] = s


@njit(cache=True, error_model="numpy", inline="always")
def _J_times(veh, D, Lb, n_rows, dX, dXp, out):
    """out = J u' for the rows, u' read from the derivative arrays."""
    for r in range(n_rows):
        i = veh[r]
        if i < 0:
            out[r] = -dXp[5]
            continue
        out[r] = (-2.0 * (D[r, 0] * dX[i, 3] + D[r, 1] * dX[i, 4] + D[r, 2] * dX[i, 5])
                  + Lb[r, 0] * dX[i, 10] + Lb[r, 1] * dX[i, 11] + Lb[r, 2] * dX[i, 12]
                  + 2.0 * (D[r, 0] * dXp[3] + D[r, 1] * dXp[4] + D[r, 2] * dXp[5]))


@njit(cache=True, error_model="numpy", inline="always")
def _apply(P, Pp, veh, D, Lb, mu, n_rows, X_vel, Xp_vel, w_off, v_off):
    """Add M^-1 J^T mu to the vehicles' velocity-like entries (linear at v_off, body rate at
    w_off of each row of X_vel) and to the payload's (Xp_vel[3:6])."""
    mp = Pp[PP_MASS]
    for r in range(n_rows):
        i = veh[r]
        m = mu[r]
        if i < 0:
            Xp_vel[5] -= m / mp  # ground pushes up (NED -z)
            continue
        inv_m = m / P[i, quad.P_MASS]
        for j in range(3):
            X_vel[i, v_off + j] -= 2.0 * D[r, j] * inv_m
            Xp_vel[3 + j] += 2.0 * D[r, j] * m / mp
        X_vel[i, w_off] += Lb[r, 0] * m / P[i, quad.P_IXX]
        X_vel[i, w_off + 1] += Lb[r, 1] * m / P[i, quad.P_IYY]
        X_vel[i, w_off + 2] += Lb[r, 2] * m / P[i, quad.P_IZZ]


@njit(cache=True, error_model="numpy", inline="always")
def _cholesky_solve(K, rhs, idx, m, Lw, out):
    """Solve K[idx, idx] x = rhs[idx] by Cholesky; x into out[:m]. Returns -1, or the position
    of a row that depends on the rows before it (a redundant constraint, e.g. the ground under
    a payload that three taut cables already hold): the caller removes it and solves again,
    which is what the pseudo-inverse of Udwadia-Kalaba does with redundant constraints."""
    for a in range(m):
        for b in range(a + 1):
            s = K[idx[a], idx[b]]
            for k in range(b):
                s -= Lw[a, k] * Lw[b, k]
            if a == b:
                if s <= REDUNDANT_PIVOT * K[idx[a], idx[a]]:
                    return a
                Lw[a, a] = math.sqrt(s)
            else:
                Lw[a, b] = s / Lw[b, b]
    for a in range(m):  # forward
        s = rhs[idx[a]]
        for k in range(a):
            s -= Lw[a, k] * out[k]
        out[a] = s / Lw[a, a]
    for a in range(m - 1, -1, -1):  # backward
        s = out[a]
        for k in range(a + 1, m):
            s -= Lw[k, a] * out[k]
        out[a] = s / Lw[a, a]
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def _solve_nonnegative(K, rhs, n, mu, idx, Lw, sol, nonnegative):
    """mu >= 0 with K mu = rhs on the rows kept: drop the most negative, solve again
    (with nonnegative False: the plain solve of all rows)."""
    m = n
    for a in range(n):
        idx[a] = a
    for a in range(n):
        mu[a] = 0.0
    while m > 0:
        redundant = _cholesky_solve(K, rhs, idx, m, Lw, sol)
        if redundant >= 0:
            for a in range(redundant, m - 1):
                idx[a] = idx[a + 1]
            m -= 1
            continue
        worst, worst_val = -1, 0.0
        for a in range(m):
            if sol[a] < worst_val:
                worst_val, worst = sol[a], a
        if worst < 0 or not nonnegative:
            for a in range(m):
                mu[idx[a]] = sol[a]
            return
        for a in range(worst, m - 1):
            idx[a] = idx[a + 1]
        m -= 1


@njit(cache=True, error_model="numpy", inline="always")
def _star_well_conditioned(P, Pp, veh, D, n_rows):
    """Woodbury inverts the vehicles' own terms (~4 L^2 / m_i): fine while they are not tiny
    next to the payload coupling (~4 L^2 / m_p), i.e. while m_i / m_p stays below ~100; a
    vehicle far heavier than its payload (a test's "prescribed motion") goes the general way."""
    mp = Pp[PP_MASS]
    for r in range(n_rows):
        if P[veh[r], quad.P_MASS] > 100.0 * mp:
            return False
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _solve_nonnegative_star(P, Pp, veh, D, Lb, rhs, n, mu, keep, lam, y, nonnegative):
    """The same as `_solve_nonnegative` when every row is a cable on its own vehicle (no ground):
    then K = Lambda + (4/m_p) D D^T (each vehicle's own term on the diagonal, the payload
    coupling of rank 3), solved by the Woodbury identity in O(n) instead of O(n^3)."""
    mp = Pp[PP_MASS]
    for r in range(n):
        i = veh[r]
        dd = D[r, 0] * D[r, 0] + D[r, 1] * D[r, 1] + D[r, 2] * D[r, 2]
        lam[r] = (4.0 * dd / P[i, quad.P_MASS] + Lb[r, 0] * Lb[r, 0] / P[i, quad.P_IXX]
                  + Lb[r, 1] * Lb[r, 1] / P[i, quad.P_IYY] + Lb[r, 2] * Lb[r, 2] / P[i, quad.P_IZZ])
        keep[r] = True
    for _ in range(n + 1):
        # S = I + (4/m_p) D^T Lambda^-1 D,  t = (4/m_p) D^T Lambda^-1 r
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        t0 = t1 = t2 = 0.0
        for r in range(n):
            if not keep[r]:
                continue
            y[r] = rhs[r] / lam[r]
            a0, a1, a2 = D[r, 0], D[r, 1], D[r, 2]
            w = 4.0 / (mp * lam[r])
            s00 += w * a0 * a0
            s01 += w * a0 * a1
            s02 += w * a0 * a2
            s11 += w * a1 * a1
            s12 += w * a1 * a2
            s22 += w * a2 * a2
            t0 += 4.0 / mp * a0 * y[r]
            t1 += 4.0 / mp * a1 * y[r]
            t2 += 4.0 / mp * a2 * y[r]
        s00 += 1.0
        s11 += 1.0
        s22 += 1.0
        # z = S^-1 t (3x3, symmetric positive definite)
        c00 = s11 * s22 - s12 * s12
        c01 = s02 * s12 - s01 * s22
        c02 = s01 * s12 - s02 * s11
        det = s00 * c00 + s01 * c01 + s02 * c02
        c11 = s00 * s22 - s02 * s02
        c12 = s01 * s02 - s00 * s12
        c22 = s00 * s11 - s01 * s01
        z0 = (c00 * t0 + c01 * t1 + c02 * t2) / det
        z1 = (c01 * t0 + c11 * t1 + c12 * t2) / det
        z2 = (c02 * t0 + c12 * t1 + c22 * t2) / det
        worst, worst_val = -1, 0.0
        for r in range(n):
            if keep[r]:
                mu[r] = y[r] - (D[r, 0] * z0 + D[r, 1] * z1 + D[r, 2] * z2) / lam[r]
                if mu[r] < worst_val:
                    worst_val, worst = mu[r], r
            else:
                mu[r] = 0.0
        if worst < 0 or not nonnegative:
            return
        keep[worst] = False


@njit(cache=True, error_model="numpy")
def workspace(rows):
    """Work arrays for `rows` constraints: use, veh, D, Lb, g, g', c, K, rhs, mu, idx, L, sol, keep, lam,
    and the constraints held within a step with their count."""
    return (np.empty(rows, dtype=np.int64), np.empty(rows, dtype=np.int64), np.zeros((rows, 3)), np.zeros((rows, 3)),
            np.empty(rows), np.empty(rows), np.empty(rows), np.empty((rows, rows)), np.empty(rows), np.empty(rows),
            np.empty(rows, dtype=np.int64), np.zeros((rows, rows)), np.empty(rows), np.empty(rows, dtype=np.bool_),
            np.empty(rows), np.empty(rows, dtype=np.int64), np.zeros(1, dtype=np.int64))


@njit(cache=True, error_model="numpy", inline="always")
def _active(taut, on_ground, use):
    n_rows = 0
    for k in range(taut.shape[0]):
        if taut[k]:
            use[n_rows] = k
            n_rows += 1
    if on_ground:
        use[n_rows] = -1
        n_rows += 1
    return n_rows


@njit(cache=True, error_model="numpy", inline="always")
def _free_derivative(X, W, P, Xp, Pp, on_ground, F_ext, dX, dXp):
    """x' of vehicles and payload without the constraint forces: a = M^-1 Q."""
    for i in range(X.shape[0]):
        quad.derivative_into(X[i], W[i], P[i], F_ext[i], ZERO3, dX[i])
    mp = Pp[PP_MASS]
    dXp[0], dXp[1], dXp[2] = Xp[3], Xp[4], Xp[5]
    dXp[3] = -Pp[PP_DRAG] * (Xp[3] - Pp[7]) / mp
    dXp[4] = -Pp[PP_DRAG] * (Xp[4] - Pp[8]) / mp
    dXp[5] = -Pp[PP_DRAG] * (Xp[5] - Pp[9]) / mp + Pp[PP_G]
    if on_ground:
        dXp[3] -= Pp[PP_FRICTION] * Xp[3] / mp
        dXp[4] -= Pp[PP_FRICTION] * Xp[4] / mp


@njit(cache=True, error_model="numpy", inline="always")
def _solve(P, Pp, ws, n_rows, star, nonnegative):
    """The multipliers mu of the rows in ws for the right-hand side in ws (K mu = rhs, with
    nonnegative: mu >= 0 by dropping rows), by Woodbury where the structure allows."""
    use, veh, D, Lb, g, dg, c, K, rhs, mu, idx, Lw, sol, keep, lam, held, n_held = ws
    ground_row = use[n_rows - 1] < 0  # the ground, when it acts, is the last row
    if star and not ground_row and _star_well_conditioned(P, Pp, veh, D, n_rows):
        _solve_nonnegative_star(P, Pp, veh, D, Lb, rhs, n_rows, mu, keep, lam, sol, nonnegative)
    else:
        _delivery_matrix(P, Pp, veh, D, Lb, n_rows, K)
        _solve_nonnegative(K, rhs, n_rows, mu, idx, Lw, sol, nonnegative)


@njit(cache=True, error_model="numpy", inline="always")
def _constrain(X, P, Xp, Pp, cv, cl, co, taut, on_ground, dX, dXp, mu_out, ws, star, decide):
    """Add the constraint forces of the taut cables and the ground (Udwadia-Kalaba with
    Baumgarte, module docstring) to the free derivative in dX, dXp.

    mu_out[k] receives cable k's multiplier (0 if slack or dropped), mu_out[K] the ground's.
    ws: the work arrays of `workspace`; star: every cable on a vehicle of its own.
    decide: the multipliers must be >= 0 (a row that would push is dropped) and the rows that
    pull are held in ws; otherwise (the inner RK4 stages) the held rows are solved as
    equalities, so that within one step the right-hand side is smooth.
    """
    use, veh, D, Lb, g, dg, c, K, rhs, mu, idx, Lw, sol, keep, lam, held, n_held = ws
    n_cables = cv.shape[0]
    for k in range(n_cables + 1):
        mu_out[k] = 0.0
    if decide:
        n_rows = _active(taut, on_ground, use)
    else:
        n_rows = n_held[0]
        for r in range(n_rows):
            use[r] = held[r]
    if n_rows > 0:
        _rows(X, Xp, Pp, cv, cl, co, use, n_rows, veh, D, Lb, g, dg, c)
        _J_times(veh, D, Lb, n_rows, dX, dXp, rhs)
        alpha, beta = Pp[PP_ALPHA], Pp[PP_BETA]
        for r in range(n_rows):
            rhs[r] = -c[r] - 2.0 * alpha * dg[r] - beta * beta * g[r] - rhs[r]
        _solve(P, Pp, ws, n_rows, star, decide)
        _apply(P, Pp, veh, D, Lb, mu, n_rows, dX, dXp, 10, 3)
    kept = 0
    for r in range(n_rows):
        k = use[r]
        mu_out[n_cables if k < 0 else k] = mu[r]
        if decide and mu[r] > 0.0:
            held[kept] = k
            kept += 1
    if decide:
        n_held[0] = kept


@njit(cache=True, error_model="numpy", inline="always")
def _contacts(X, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, dX, dXp, dt, ws, star):
    """Decide, after a step, which cables are taut and whether the payload rests on the
    ground: the velocity-level contact problem of the module docstring, with the free
    accelerations a in dX, dXp. A candidate with mu_hat > 0 acts, the others are slack.
    Returns whether a constraint came into action (it needs the jerk)."""
    use, veh, D, Lb, g, dg, c, K, rhs, mu, idx, Lw, sol, keep, lam, held, n_held = ws
    n_cables = cv.shape[0]
    n_rows = 0
    for k in range(n_cables):
        length = _cable_length(X, Xp, cv, co, k)
        if length >= cl[k] or (taut[k] and length >= cl[k] - SLACK_GAP_M):
            use[n_rows] = k
            n_rows += 1
    was_on_ground = on_ground_arr[0]
    if was_on_ground or Xp[2] >= Pp[PP_GROUND_Z]:
        use[n_rows] = -1
        n_rows += 1
    newly = False
    if n_rows > 0:
        _rows(X, Xp, Pp, cv, cl, co, use, n_rows, veh, D, Lb, g, dg, c)
        _J_times(veh, D, Lb, n_rows, dX, dXp, rhs)
        for r in range(n_rows):
            rhs[r] = -(dg[r] + dt * (rhs[r] + c[r]))
        _solve(P, Pp, ws, n_rows, star, True)
    for k in range(n_cables):
        taut_before = taut[k]
        taut[k] = False
        for r in range(n_rows):
            if use[r] == k and mu[r] > 0.0:
                taut[k] = True
                newly |= not taut_before
    on_ground_arr[0] = False
    if n_rows > 0 and use[n_rows - 1] < 0 and mu[n_rows - 1] > 0.0:
        on_ground_arr[0] = True
        newly |= not was_on_ground
    return newly


@njit(cache=True, error_model="numpy")
def _jerk(X, P, Xp, Pp, cv, cl, co, taut, on_ground, ws):
    """Inelastic jerk: the impulses along the acting constraints that leave none of them
    stretching or separating (g' = 0), K mu_hat = -g'. This is the M-orthogonal projection of
    the velocities onto the constraints: momentum is kept, kinetic energy can only fall."""
    use, veh, D, Lb, g, dg, c, K, rhs, mu, idx, Lw, sol, keep, lam, held, n_held = ws
    n_rows = _active(taut, on_ground, use)
    if n_rows == 0:
        return
    _rows(X, Xp, Pp, cv, cl, co, use, n_rows, veh, D, Lb, g, dg, c)
    _delivery_matrix(P, Pp, veh, D, Lb, n_rows, K)
    for r in range(n_rows):
        rhs[r] = -dg[r]
    _solve_nonnegative(K, rhs, n_rows, mu, idx, Lw, sol, False)
    _apply(P, Pp, veh, D, Lb, mu, n_rows, X, Xp, 10, 3)


@njit(cache=True, error_model="numpy")
def _project_positions(X, P, Xp, Pp, cv, cl, co, taut, on_ground, ws):
    """Bring every active constraint back to its limit (g = 0) after a tightening step, by the
    smallest mass-weighted displacement: dx = M^-1 J^T lam with K lam = -g (Gauss-Newton, twice).
    The displacements are internal, so the centre of mass does not move."""
    use, veh, D, Lb, g, dg, c, K, rhs, mu, idx, Lw, sol, keep, lam, held, n_held = ws
    n_rows = _active(taut, on_ground, use)
    if n_rows == 0:
        return
    for _ in range(2):
        _rows(X, Xp, Pp, cv, cl, co, use, n_rows, veh, D, Lb, g, dg, c)
        _delivery_matrix(P, Pp, veh, D, Lb, n_rows, K)
        for r in range(n_rows):
            rhs[r] = -g[r]
        _solve_nonnegative(K, rhs, n_rows, mu, idx, Lw, sol, False)  # lam, in mu
        mp = Pp[PP_MASS]
        for r in range(n_rows):
            i, m = veh[r], mu[r]
            if i < 0:
                Xp[2] -= m / mp
                continue
            for j in range(3):
                X[i, j] -= 2.0 * D[r, j] * m / P[i, quad.P_MASS]
                Xp[j] += 2.0 * D[r, j] * m / mp
            # a small body rotation Lb m / I: q <- q (x) (1, theta / 2), renormalised
            tx, ty, tz = (0.5 * Lb[r, 0] * m / P[i, quad.P_IXX], 0.5 * Lb[r, 1] * m / P[i, quad.P_IYY],
                          0.5 * Lb[r, 2] * m / P[i, quad.P_IZZ])
            qw, qx, qy, qz = X[i, 6], X[i, 7], X[i, 8], X[i, 9]
            X[i, 6] = qw - qx * tx - qy * ty - qz * tz
            X[i, 7] = qx + qw * tx + qy * tz - qz * ty
            X[i, 8] = qy + qw * ty - qx * tz + qz * tx
            X[i, 9] = qz + qw * tz + qx * ty - qy * tx
            nq = math.sqrt(X[i, 6] ** 2 + X[i, 7] ** 2 + X[i, 8] ** 2 + X[i, 9] ** 2)
            for j in range(6, 10):
                X[i, j] /= nq


@njit(cache=True, error_model="numpy", inline="always")
def _cable_length(X, Xp, cv, co, k):
    a, da, rwwo, R = _attach(X[cv[k]], co[k])
    dx, dy, dz = a[0] - Xp[0], a[1] - Xp[1], a[2] - Xp[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, error_model="numpy", inline="always")
def _end_of_step(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, on_ground, F_ext, dX, dXp, dt, ws, star):
    """The RK4 combination of the four stages into X, Xp, then the switching (module docstring):
    which constraints act over the next step, with the free derivative at the new X in dX[0],
    dXp[0] (on_ground: the payload's ground contact over the step just taken)."""
    n = X.shape[0]
    for i in range(n):
        for j in range(quad.STATE_SIZE):
            X[i, j] += (dt / 6.0) * (dX[0, i, j] + 2.0 * dX[1, i, j] + 2.0 * dX[2, i, j] + dX[3, i, j])
        nq = math.sqrt(X[i, 6] ** 2 + X[i, 7] ** 2 + X[i, 8] ** 2 + X[i, 9] ** 2)
        for j in range(6, 10):
            X[i, j] /= nq
    for j in range(PAYLOAD_STATE_SIZE):
        Xp[j] += (dt / 6.0) * (dXp[0, j] + 2.0 * dXp[1, j] + 2.0 * dXp[2, j] + dXp[3, j])
    _free_derivative(X, W, P, Xp, Pp, on_ground, F_ext, dX[0], dXp[0])
    moved = _contacts(X, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, dX[0], dXp[0], dt, ws, star)
    if moved:
        _project_positions(X, P, Xp, Pp, cv, cl, co, taut, on_ground_arr[0], ws)
        _jerk(X, P, Xp, Pp, cv, cl, co, taut, on_ground_arr[0], ws)
    if on_ground_arr[0] and Xp[2] > Pp[PP_GROUND_Z]:
        Xp[2] = Pp[PP_GROUND_Z]  # never below the ground
        moved = True
    for i in range(n):
        moved |= quad._ground_contact(X[i], P[i], F_ext[i])
    # the free derivative just computed is still that of X unless something above moved it
    if moved or on_ground_arr[0] != on_ground:
        _free_derivative(X, W, P, Xp, Pp, on_ground_arr[0], F_ext, dX[0], dXp[0])


@njit(cache=True, error_model="numpy")
def step_coupled(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, F_ext, dt, n_steps, tension_out):
    """Advance vehicles and payload by n_steps RK4 steps of dt, in place, switching cables
    and ground contact between steps (module docstring). tension_out[k]: cable k's tension [N]
    at the end; tension_out[K]: the ground's normal force on the payload."""
    n = X.shape[0]
    n_cables = cv.shape[0]
    rows = n_cables + 1
    ws = workspace(rows)
    dX = np.empty((4, n, quad.STATE_SIZE))
    dXp = np.empty((4, PAYLOAD_STATE_SIZE))
    mu_all = np.empty(rows)
    # each cable on a vehicle of its own: the constraint matrix has the cheap "star" structure
    star = True
    for k in range(n_cables):
        for k2 in range(k):
            if cv[k] == cv[k2]:
                star = False
    Xs = np.empty_like(X)
    Xps = np.empty(PAYLOAD_STATE_SIZE)
    # Each step is four evaluations of the constrained derivative: the three inner RK4 stages
    # (at Xs), then, after the step and its switching, the end of the step (at X: the next step's
    # k1, and the multipliers, the tensions, at its end); k1 of the first step is one such end
    # before any step. The constraint solve is called in one place for all of them: numba
    # inlines it with everything it calls, at every place it is called from (with three, the
    # k1 before the steps, the stages and the end of a step, this kernel's cold compile took
    # 66 s; with one, 43 s; the same operations in the same order).
    for m in range(n_steps + 1):
        on_ground = on_ground_arr[0]  # the payload's ground contact over this step
        for s in range(4 if m == 0 else 1, 5):
            if s < 4:  # an inner stage
                h = dt if s == 3 else 0.5 * dt
                for i in range(n):
                    for j in range(quad.STATE_SIZE):
                        Xs[i, j] = X[i, j] + h * dX[s - 1, i, j]
                for j in range(PAYLOAD_STATE_SIZE):
                    Xps[j] = Xp[j] + h * dXp[s - 1, j]
                _free_derivative(Xs, W, P, Xps, Pp, on_ground, F_ext, dX[s], dXp[s])
                Xa, Xpa, dXa, dXpa, ground, decide = Xs, Xps, dX[s], dXp[s], on_ground, False
            else:  # the end of a step (m > 0), or the start (m == 0)
                if m == 0:
                    _free_derivative(X, W, P, Xp, Pp, on_ground, F_ext, dX[0], dXp[0])
                else:
                    _end_of_step(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, on_ground, F_ext, dX, dXp, dt,
                                 ws, star)
                Xa, Xpa, dXa, dXpa, ground, decide = X, Xp, dX[0], dXp[0], on_ground_arr[0], True
            _constrain(Xa, P, Xpa, Pp, cv, cl, co, taut, ground, dXa, dXpa, mu_all, ws, star, decide)
    for k in range(n_cables):
        tension_out[k] = 2.0 * _cable_length(X, Xp, cv, co, k) * mu_all[k]
    tension_out[n_cables] = mu_all[n_cables]
