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

Cables only pull (the switching rule). Every cable is taut or slack, a state kept by
the integrator:
- a taut cable takes part in the solve; if its multiplier comes out negative (it would
  push), it is dropped for that evaluation (active-set iteration on the most negative
  multiplier), and after a step whose final evaluation drops it, it becomes slack; a
  taut cable shorter than L - `SLACK_GAP_M` also becomes slack;
- a slack cable exerts nothing; when, after a step, its length reaches L while it is
  stretching, it becomes taut through an inelastic jerk: impulses mu_hat >= 0 along the
  cables (and the ground) such that every constraint at its limit stops separating,
  K mu_hat = -g'_minus, u_plus = u_minus + M^-1 J^T mu_hat. The impulses are internal
  (equal and opposite on vehicle and payload), so total momentum is conserved. The
  overshoot of that step (at most the closing speed times dt) is removed by moving the
  two ends along the cable, weighted by mass so that their centre of mass stays put.
The payload on the ground is the same kind of constraint: it leaves the ground when the
normal force would pull it down, and touches down with the same inelastic impulse; while
resting it has viscous ground friction.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.dynamics import quadrotor as quad

# payload state: position (3), velocity (3), world NED
PAYLOAD_STATE_SIZE = 6
# payload parameters
PP_MASS, PP_DRAG, PP_GROUND_Z, PP_G, PP_FRICTION, PP_ALPHA, PP_BETA = 0, 1, 2, 3, 4, 5, 6
PAYLOAD_PARAM_SIZE = 7
SLACK_GAP_M = 1e-3  # a taut cable shorter than L by more than this is slack
MAX_CONSTRAINTS = 64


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


@njit(cache=True)
def _attach(x, o):
    """Attach point a = r + R o, its velocity a' = v + R (w x o), and R (w x (w x o)), R o."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    R[0, 1] = 2.0 * (qx * qy - qw * qz)
    R[0, 2] = 2.0 * (qx * qz + qw * qy)
    R[1, 0] = 2.0 * (qx * qy + qw * qz)
    R[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    R[1, 2] = 2.0 * (qy * qz - qw * qx)
    R[2, 0] = 2.0 * (qx * qz - qw * qy)
    R[2, 1] = 2.0 * (qy * qz + qw * qx)
    R[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)
    wx, wy, wz = x[10], x[11], x[12]
    wo = np.array([wy * o[2] - wz * o[1], wz * o[0] - wx * o[2], wx * o[1] - wy * o[0]])
    wwo = np.array([wy * wo[2] - wz * wo[1], wz * wo[0] - wx * wo[2], wx * wo[1] - wy * wo[0]])
    a = x[0:3] + R @ o
    da = x[3:6] + R @ wo
    return a, da, R @ wwo, R


@njit(cache=True)
def _rows(X, P, Xp, Pp, cv, cl, co, use, n_rows):
    """For the constraints in `use` (cable indices, -1 = ground): per row the vehicle index,
    the world-frame d (cable) and body lever, g, g' and c. Returns arrays of length n_rows."""
    veh = np.full(n_rows, -1)
    D = np.zeros((n_rows, 3))  # d_k (world)
    Lb = np.zeros((n_rows, 3))  # 2 [o]x^T R^T d, the rotational Jacobian (body), per unit mu
    g = np.zeros(n_rows)
    dg = np.zeros(n_rows)
    c = np.zeros(n_rows)
    for r in range(n_rows):
        k = use[r]
        if k < 0:  # ground: g = z_ground - z_p
            g[r] = Pp[PP_GROUND_Z] - Xp[2]
            dg[r] = -Xp[5]
            continue
        i = cv[k]
        a, da, rwwo, R = _attach(X[i], co[k])
        d = a - Xp[0:3]
        dd = da - Xp[3:6]
        veh[r] = i
        D[r] = d
        g[r] = cl[k] * cl[k] - (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        dg[r] = -2.0 * (d[0] * dd[0] + d[1] * dd[1] + d[2] * dd[2])
        c[r] = -2.0 * (dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]) - 2.0 * (d @ rwwo)
        # J_k on w_i: 2 d^T R [o]x  ->  as a body vector: 2 [o]x^T R^T d = -2 o x (R^T d)
        bd = R.T @ d
        o = co[k]
        Lb[r, 0] = -2.0 * (o[1] * bd[2] - o[2] * bd[1])
        Lb[r, 1] = -2.0 * (o[2] * bd[0] - o[0] * bd[2])
        Lb[r, 2] = -2.0 * (o[0] * bd[1] - o[1] * bd[0])
    return veh, D, Lb, g, dg, c


@njit(cache=True)
def _apply(P, Pp, veh, D, Lb, mu, n_rows, n_veh, dv, dw, dvp):
    """Accumulate M^-1 J^T mu into vehicle (dv world, dw body) and payload (dvp) accelerations."""
    mp = Pp[PP_MASS]
    for r in range(n_rows):
        i = veh[r]
        m = mu[r]
        if i < 0:
            dvp[2] -= m / mp  # ground pushes up (NED -z)
            continue
        d = D[r]
        inv_m = 1.0 / P[i, quad.P_MASS]
        for j in range(3):
            dv[i, j] += -2.0 * d[j] * m * inv_m
            dvp[j] += 2.0 * d[j] * m / mp
        dw[i, 0] += Lb[r, 0] * m / P[i, quad.P_IXX]
        dw[i, 1] += Lb[r, 1] * m / P[i, quad.P_IYY]
        dw[i, 2] += Lb[r, 2] * m / P[i, quad.P_IZZ]


@njit(cache=True)
def _delivery_matrix(P, Pp, veh, D, Lb, n_rows):
    """K = J M^-1 J^T for the rows."""
    K = np.zeros((n_rows, n_rows))
    mp = Pp[PP_MASS]
    for a in range(n_rows):
        for b in range(a, n_rows):
            ia, ib = veh[a], veh[b]
            s = 0.0
            # payload block: J_p = +2 d (cable) or (0, 0, -1) (ground)
            if ia < 0 and ib < 0:
                s += 1.0 / mp
            elif ia < 0:
                s += -2.0 * D[b, 2] / mp
            elif ib < 0:
                s += -2.0 * D[a, 2] / mp
            else:
                s += 4.0 * (D[a, 0] * D[b, 0] + D[a, 1] * D[b, 1] + D[a, 2] * D[b, 2]) / mp
                if ia == ib:
                    s += 4.0 * (D[a, 0] * D[b, 0] + D[a, 1] * D[b, 1] + D[a, 2] * D[b, 2]) / P[ia, quad.P_MASS]
                    s += (Lb[a, 0] * Lb[b, 0] / P[ia, quad.P_IXX] + Lb[a, 1] * Lb[b, 1] / P[ia, quad.P_IYY]
                          + Lb[a, 2] * Lb[b, 2] / P[ia, quad.P_IZZ])
            K[a, b] = s
            K[b, a] = s
    return K


@njit(cache=True)
def _J_times(veh, D, Lb, n_rows, dv, dw, dvp):
    """J u' for the rows, with u' = (dv, dw, dvp)."""
    out = np.zeros(n_rows)
    for r in range(n_rows):
        i = veh[r]
        if i < 0:
            out[r] = -dvp[2]
            continue
        d = D[r]
        out[r] = (-2.0 * (d[0] * dv[i, 0] + d[1] * dv[i, 1] + d[2] * dv[i, 2])
                  + Lb[r, 0] * dw[i, 0] + Lb[r, 1] * dw[i, 1] + Lb[r, 2] * dw[i, 2]
                  + 2.0 * (d[0] * dvp[0] + d[1] * dvp[1] + d[2] * dvp[2]))
    return out


@njit(cache=True)
def _solve_nonnegative(K, rhs, n):
    """mu >= 0 with K mu = rhs on the rows kept: drop the most negative, solve again."""
    keep = np.ones(n, dtype=np.bool_)
    mu = np.zeros(n)
    for _ in range(n + 1):
        idx = np.nonzero(keep)[0]
        m = idx.shape[0]
        if m == 0:
            return mu
        Ks = np.empty((m, m))
        rs = np.empty(m)
        for a in range(m):
            rs[a] = rhs[idx[a]]
            for b in range(m):
                Ks[a, b] = K[idx[a], idx[b]]
        sol = np.linalg.solve(Ks, rs)
        worst, worst_val = -1, 0.0
        for a in range(m):
            if sol[a] < worst_val:
                worst_val, worst = sol[a], idx[a]
        if worst < 0:
            mu[:] = 0.0
            for a in range(m):
                mu[idx[a]] = sol[a]
            return mu
        keep[worst] = False
    return mu


@njit(cache=True)
def coupled_derivative(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground, F_ext, dX, dXp, mu_out):
    """x' of vehicles and payload with the constraint forces of the taut cables and the ground.

    mu_out[k] receives cable k's multiplier (0 if slack or dropped), mu_out[K] the ground's.
    """
    n = X.shape[0]
    zero3 = np.zeros(3)
    for i in range(n):
        quad.derivative_into(X[i], W[i], P[i], F_ext[i], zero3, dX[i])
    mp = Pp[PP_MASS]
    dXp[0:3] = Xp[3:6]
    dXp[3] = -Pp[PP_DRAG] * Xp[3] / mp
    dXp[4] = -Pp[PP_DRAG] * Xp[4] / mp
    dXp[5] = -Pp[PP_DRAG] * Xp[5] / mp + Pp[PP_G]
    if on_ground:
        dXp[3] -= Pp[PP_FRICTION] * Xp[3] / mp
        dXp[4] -= Pp[PP_FRICTION] * Xp[4] / mp
    n_cables = cv.shape[0]
    mu_out[:] = 0.0
    use = np.empty(n_cables + 1, dtype=np.int64)
    n_rows = 0
    for k in range(n_cables):
        if taut[k]:
            use[n_rows] = k
            n_rows += 1
    if on_ground:
        use[n_rows] = -1
        n_rows += 1
    if n_rows == 0:
        return
    veh, D, Lb, g, dg, c = _rows(X, P, Xp, Pp, cv, cl, co, use, n_rows)
    dv = dX[:, 3:6].copy()
    dw = dX[:, 10:13].copy()
    dvp = dXp[3:6].copy()
    K = _delivery_matrix(P, Pp, veh, D, Lb, n_rows)
    alpha, beta = Pp[PP_ALPHA], Pp[PP_BETA]
    rhs = -c - 2.0 * alpha * dg - beta * beta * g - _J_times(veh, D, Lb, n_rows, dv, dw, dvp)
    mu = _solve_nonnegative(K, rhs, n_rows)
    dv2 = np.zeros((n, 3))
    dw2 = np.zeros((n, 3))
    dvp2 = np.zeros(3)
    _apply(P, Pp, veh, D, Lb, mu, n_rows, n, dv2, dw2, dvp2)
    for i in range(n):
        for j in range(3):
            dX[i, 3 + j] += dv2[i, j]
            dX[i, 10 + j] += dw2[i, j]
    for j in range(3):
        dXp[3 + j] += dvp2[j]
    for r in range(n_rows):
        k = use[r]
        mu_out[n_cables if k < 0 else k] = mu[r]


@njit(cache=True)
def _impact(X, P, Xp, Pp, cv, cl, co, taut, on_ground):
    """Inelastic jerk: impulses >= 0 that stop every constraint at its limit from separating."""
    n_cables = cv.shape[0]
    use = np.empty(n_cables + 1, dtype=np.int64)
    n_rows = 0
    for k in range(n_cables):
        if taut[k]:
            use[n_rows] = k
            n_rows += 1
    if on_ground:
        use[n_rows] = -1
        n_rows += 1
    if n_rows == 0:
        return
    veh, D, Lb, g, dg, c = _rows(X, P, Xp, Pp, cv, cl, co, use, n_rows)
    K = _delivery_matrix(P, Pp, veh, D, Lb, n_rows)
    # constraints whose g' < 0 are separating past their limit: bring g' to 0
    rhs = np.zeros(n_rows)
    for r in range(n_rows):
        rhs[r] = -dg[r] if dg[r] < 0.0 else 0.0
    mu = _solve_nonnegative(K, rhs, n_rows)
    n = X.shape[0]
    dv = np.zeros((n, 3))
    dw = np.zeros((n, 3))
    dvp = np.zeros(3)
    _apply(P, Pp, veh, D, Lb, mu, n_rows, n, dv, dw, dvp)
    for i in range(n):
        for j in range(3):
            X[i, 3 + j] += dv[i, j]
            X[i, 10 + j] += dw[i, j]
    for j in range(3):
        Xp[3 + j] += dvp[j]


@njit(cache=True)
def _project_onto_length(X, P, Xp, Pp, cv, cl, co, k):
    """A cable that overshot L in the step it tightened is brought back to L by moving the
    vehicle and the payload along it, weighted by mass so that their centre of mass stays."""
    i = cv[k]
    a, da, rwwo, R = _attach(X[i], co[k])
    d = a - Xp[0:3]
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    over = n - cl[k]
    if over <= 0.0:
        return
    mv, mp = P[i, quad.P_MASS], Pp[PP_MASS]
    for j in range(3):
        q = d[j] / n
        X[i, j] -= q * over * mp / (mv + mp)
        Xp[j] += q * over * mv / (mv + mp)


@njit(cache=True)
def _cable_length(X, Xp, cv, co, k):
    a, da, rwwo, R = _attach(X[cv[k]], co[k])
    d = a - Xp[0:3]
    return math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


@njit(cache=True)
def step_coupled(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground_arr, F_ext, dt, n_steps, tension_out):
    """Advance vehicles and payload by n_steps RK4 steps of dt, in place, switching cables
    and ground contact between steps (module docstring). tension_out[k]: cable k's tension [N]
    at the end; tension_out[K]: the ground's normal force on the payload."""
    n = X.shape[0]
    n_cables = cv.shape[0]
    dX = np.empty((4, n, quad.STATE_SIZE))
    dXp = np.empty((4, PAYLOAD_STATE_SIZE))
    mu = np.empty(n_cables + 1)
    Xs = np.empty_like(X)
    Xps = np.empty(PAYLOAD_STATE_SIZE)
    for _ in range(n_steps):
        on_ground = on_ground_arr[0]
        coupled_derivative(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground, F_ext, dX[0], dXp[0], mu)
        for s, h in ((1, 0.5), (2, 0.5), (3, 1.0)):
            Xs[:, :] = X + (h * dt) * dX[s - 1]
            Xps[:] = Xp + (h * dt) * dXp[s - 1]
            coupled_derivative(Xs, W, P, Xps, Pp, cv, cl, co, taut, on_ground, F_ext, dX[s], dXp[s], mu)
        X += (dt / 6.0) * (dX[0] + 2.0 * dX[1] + 2.0 * dX[2] + dX[3])
        Xp += (dt / 6.0) * (dXp[0] + 2.0 * dXp[1] + 2.0 * dXp[2] + dXp[3])
        for i in range(n):
            q = X[i, 6:10]
            X[i, 6:10] = q / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        # switching: the final state's multipliers decide which taut constraints let go
        coupled_derivative(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground, F_ext, dX[0], dXp[0], mu)
        newly = False
        for k in range(n_cables):
            length = _cable_length(X, Xp, cv, co, k)
            if taut[k]:
                if mu[k] <= 0.0 or length < cl[k] - SLACK_GAP_M:
                    taut[k] = False
            elif length >= cl[k]:
                taut[k] = True
                newly = True
                _project_onto_length(X, P, Xp, Pp, cv, cl, co, k)
        if on_ground and mu[n_cables] <= 0.0 and Xp[2] < Pp[PP_GROUND_Z] + 1e-9:
            on_ground_arr[0] = False
        elif not on_ground and Xp[2] >= Pp[PP_GROUND_Z]:
            on_ground_arr[0] = True
            newly = True
        if newly:
            _impact(X, P, Xp, Pp, cv, cl, co, taut, on_ground_arr[0])
        if on_ground_arr[0] and Xp[2] > Pp[PP_GROUND_Z]:
            Xp[2] = Pp[PP_GROUND_Z]  # never below the ground
        for i in range(n):
            quad._ground_contact(X[i], P[i], F_ext[i])
    coupled_derivative(X, W, P, Xp, Pp, cv, cl, co, taut, on_ground_arr[0], F_ext, dX[0], dXp[0], mu)
    for k in range(n_cables):
        tension_out[k] = 2.0 * _cable_length(X, Xp, cv, co, k) * mu[k]
    tension_out[n_cables] = mu[n_cables]
