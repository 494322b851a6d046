"""The compiled filter algebra (`eskf_kernels`) equals the textbook one, built with numpy and
filterpy's KalmanFilter (what the filter ran on before it was compiled), on random states,
covariances and measurements."""

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from flightstack.estimation import eskf_kernels as kernels
from flightstack.geometry import quat_conj, quat_exp, quat_log, quat_mul, rotation, rotation_of_vector, skew

G = -9.80665


def random_case(rng):
    q = rng.standard_normal(4)
    x = np.concatenate([rng.standard_normal(3) * 5, rng.standard_normal(3), q / np.linalg.norm(q),
                        rng.standard_normal(3) * 0.05, rng.standard_normal(3) * 0.005])
    A = rng.standard_normal((15, 15)) * 0.1
    P = A @ A.T + np.eye(15) * 1e-4
    return x, P


def reference_predict(x, P, f, w, dt, q_density):
    """The nominal step and F P F^T + Q of Sola (2017) eq. 260 and 269, with numpy and filterpy."""
    p, v, q, ba, bg = x[0:3], x[3:6], x[6:10], x[10:13], x[13:16]
    fb, wb = f - ba, (w - bg) * dt
    R = rotation(q)
    q_mid = quat_mul(q, np.concatenate([[1.0], 0.25 * wb]))  # second order, as the filter
    a = rotation(q_mid) @ fb + np.array([0.0, 0.0, G])
    q_new = quat_mul(q, quat_exp(wb))
    nominal = np.concatenate([p + v * dt + 0.5 * a * dt * dt, v + a * dt, q_new / np.linalg.norm(q_new), ba, bg])
    F = np.eye(15)
    F[0:3, 3:6] = np.eye(3) * dt
    F[3:6, 6:9] = -R @ skew(fb) * dt
    F[3:6, 9:12] = -R * dt
    F[6:9, 6:9] = rotation_of_vector(*wb).T
    F[6:9, 12:15] = -np.eye(3) * dt
    kf = KalmanFilter(dim_x=15, dim_z=6)
    kf.P, kf.F, kf.Q = P.copy(), F, np.diag(q_density * dt)
    kf.predict()
    return nominal, kf.P


def reference_correct(x, P, p_m, q_m, var_p, var_a):
    H = np.zeros((6, 15))
    H[0:3, 0:3] = H[3:6, 6:9] = np.eye(3)
    kf = KalmanFilter(dim_x=15, dim_z=6)
    kf.P, kf.x = P.copy(), np.zeros(15)
    z = np.concatenate([p_m - x[0:3], quat_log(quat_mul(quat_conj(x[6:10]), q_m))])
    kf.update(z, R=np.diag([var_p] * 3 + [var_a] * 3), H=H)
    nis = float(kf.y @ np.linalg.solve(kf.S, kf.y))
    dx = kf.x
    q = quat_mul(x[6:10], quat_exp(dx[6:9]))
    out = np.concatenate([x[0:6] + dx[0:6], q / np.linalg.norm(q), x[10:16] + dx[9:15]])
    Gr = np.eye(15)
    Gr[6:9, 6:9] = np.eye(3) - skew(0.5 * dx[6:9])
    return out, Gr @ kf.P @ Gr.T, nis


@pytest.mark.parametrize("seed", range(20))
def test_predict_equals_the_reference(seed):
    rng = np.random.default_rng(seed)
    x, P = random_case(rng)
    f, w, dt = rng.standard_normal(3) * 5 + [0, 0, 9.8], rng.standard_normal(3), 0.004 * (1 + seed % 3)
    q_density = rng.uniform(0, 1e-3, 15)
    q_density[0:3] = 0.0
    want_x, want_P = reference_predict(x, P, f, w, dt, q_density)
    got_x, got_P = x.copy(), P.copy()
    kernels.propagate(got_x, got_P, *f, *w, dt, G, q_density, np.zeros((15, 15)), np.zeros((15, 15)))
    np.testing.assert_allclose(got_x, want_x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_P, want_P, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("seed", range(20))
def test_correct_equals_the_reference(seed):
    rng = np.random.default_rng(100 + seed)
    x, P = random_case(rng)
    p_m = x[0:3] + rng.standard_normal(3) * 0.05
    q_m = quat_mul(x[6:10], quat_exp(rng.standard_normal(3) * 0.05 * (seed % 2)))  # even seeds: q_m = q
    var_p, var_a = rng.uniform(1e-6, 1e-2), rng.uniform(1e-6, 1e-2)
    want_x, want_P, want_nis = reference_correct(x, P, p_m, q_m, var_p, var_a)
    got_x, got_P = x.copy(), P.copy()
    nis = kernels.correct(got_x, got_P, p_m, q_m, var_p, var_a, np.zeros((15, 15)))
    np.testing.assert_allclose(got_x, want_x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_P, want_P, rtol=1e-9, atol=1e-14)
    assert math.isclose(nis, want_nis, rel_tol=1e-9)


def test_the_output_predictor_is_the_nominal_step_sample_by_sample():
    rng = np.random.default_rng(7)
    x, P = random_case(rng)
    samples = np.array([[0.004 * (k + 1), *(rng.standard_normal(3) + [0, 0, 9.8]), *rng.standard_normal(3)]
                        for k in range(5)])
    want = x.copy()
    t = 0.0
    for s in samples:
        want, _ = reference_predict(want, P, s[1:4], s[4:7], s[0] - t, np.zeros(15))
        t = s[0]
    got = x.copy()
    assert kernels.predict_through(got, 0.0, samples, 0, 5, G) == samples[-1, 0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
