"""Paper 001's swing model, trajectory correction and swing estimator (pure cores)."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from flightstack.estimation import swing_dynamics as sd
from flightstack.control.base import Reference
from flightstack.control.trajectory_correction import CorrectionGains, TrajectoryCorrection
from flightstack.estimation.swing_ekf import SwingEkf, SwingNoise

m, l = 0.075, 0.535  # simulation 1


def rk4_swing(theta, dtheta, xi_dd, dt, mass=m, length=l):
    x = np.concatenate([theta, dtheta])

    def f(x):
        return np.concatenate([x[2:], sd.swing_acceleration(x[:2], x[2:], xi_dd, mass, length)])

    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:2], x[2:]


def reference_1(t):
    """Simulation 1: xi_r = start + A (1 - exp(-c t^2)), and its derivatives."""
    start, A, c = np.array([-0.5, 1.3, 1.0]), np.array([0.5, 0.6, 0.3]), 0.4
    e = math.exp(-c * t * t)
    return Reference(start + A * (1 - e), A * 2 * c * t * e, A * (2 * c - 4 * c * c * t * t) * e, 0.0)


def test_the_model_is_the_payload_point_of_a_rigid_cable():
    """Eq. 1 against Newton for the payload point p = xi + l n(theta): with the vehicle
    accelerating, the cable force along n balances m (p'' + g e3) (no force across it)."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        theta, dtheta = rng.uniform(-1.0, 1.0, 2), rng.uniform(-2.0, 2.0, 2)
        xi_dd = rng.uniform(-5.0, 5.0, 3)
        ddtheta = sd.swing_acceleration(theta, dtheta, xi_dd, m, l)
        h = 1e-5  # p'' by differentiating n twice along the motion
        n = lambda s: sd.cable_unit_vector(theta + s * dtheta + 0.5 * s * s * ddtheta)  # noqa: E731
        n_dd = (n(h) - 2 * n(0.0) + n(-h)) / (h * h)
        p_dd = xi_dd + l * n_dd
        force = m * (p_dd + sd.GRAVITY_M_S2 * np.array([0.0, 0.0, 1.0]))
        across = force - (force @ n(0.0)) * n(0.0)
        assert np.linalg.norm(across) < 1e-4 * (1 + np.linalg.norm(force))


def test_h_theta_rate_is_M_x_transpose_theta_rate_along_a_run():
    """Eq. 6 with ERRATA's h_theta, numerically along a simulated swing under simulation 1's
    reference acceleration."""
    theta, dtheta, dt = np.array([0.3, -0.2]), np.array([0.0, 0.5]), 1e-3
    for k in range(4000):
        h0 = sd.h_theta(theta, m, l)
        rate = sd.M_x(theta, m, l).T @ dtheta
        theta1, dtheta1 = rk4_swing(theta, dtheta, reference_1(k * dt).acceleration_enu_m_s2, dt)
        h1 = sd.h_theta(theta1, m, l)
        rate1 = sd.M_x(theta1, m, l).T @ dtheta1
        assert (h1 - h0) / dt == pytest.approx(0.5 * (rate + rate1), abs=2e-6)
        theta, dtheta = theta1, dtheta1


def fly_corrected(seconds, correction: bool, dt=1e-3, theta0=(0.0, 0.0)):
    """The vehicle on the corrected trajectory exactly (xi'' = xi_D''), as Theorem 1 assumes;
    returns times, V of eq. 11, eps and the angles."""
    g = CorrectionGains(gamma_x=1.0, gamma_theta=4.0)
    lam2 = g.gamma_x**2 / g.gamma_theta**2  # lambda^2 gamma_theta^2 = gamma_x^2
    tc = TrajectoryCorrection(g, m, l)
    theta, dtheta = np.array(theta0, float), np.zeros(2)
    out = []
    for k in range(int(seconds / dt)):
        t = k * dt
        ref = reference_1(t)
        ref_D = tc.correct(t, ref, theta, dtheta) if correction else ref
        V = 0.5 * dtheta @ sd.M_theta(theta, m, l) @ dtheta + 0.5 * lam2 * tc.eps_dot @ tc.eps_dot \
            + sd.potential_energy(theta, m, l)
        out.append((t, V, tc.eps.copy(), theta.copy()))
        theta, dtheta = rk4_swing(theta, dtheta, ref_D.acceleration_enu_m_s2, dt)
    return out


def test_lyapunov_function_does_not_increase_after_t_f_and_eps_returns_to_zero():
    """Theorem 1 (eq. 15): once xi_r rests (t_f: xi_r'' below 1e-6 m/s^2, ~9 s for
    simulation 1), V does not increase; at rest eps_x -> 0 (eq. 32). Without the
    correction the swing keeps its energy."""
    run = fly_corrected(40.0, True, theta0=(0.2, -0.1))
    t_f = 9.0
    after = [(t, V) for t, V, _, _ in run if t >= t_f]
    increases = [b[1] - a[1] for a, b in zip(after, after[1:])]
    assert max(increases) < 1e-9 * after[0][1]  # discretisation only
    assert after[-1][1] < 1e-3 * after[0][1]
    assert np.linalg.norm(run[-1][2]) < 1e-3
    plain = fly_corrected(40.0, False, theta0=(0.2, -0.1))
    E = [sd.potential_energy(th, m, l) for t, _, _, th in plain if t > 30.0]
    assert max(E) > 0.5 * sd.potential_energy(np.array([0.2, -0.1]), m, l)


def test_swing_ekf_is_consistent_on_a_simulated_swing():
    """NEES of the 4-state estimate on average inside its 99 % chi-square band (made wider
    by 50 %: successive samples are correlated) over a 20 s swing, with an IMU-like input
    (0.3 m/s^2 per 250 Hz sample) and 0.5 deg cable-direction measurements at 125 Hz."""
    rng = np.random.default_rng(7)
    noise = SwingNoise(accel_noise_m_s2=0.3, swing_noise_rad_s2=0.02)
    ekf = SwingEkf(m, l, noise)
    theta, dtheta, dt = np.array([0.25, -0.15]), np.array([0.0, 0.3]), 0.004
    sigma = math.radians(0.5)
    nees, nis = [], []
    for k in range(int(20.0 / dt)):
        t = k * dt
        xi_dd = reference_1(t).acceleration_enu_m_s2 + 0.5 * np.array([math.sin(1.3 * t), math.cos(0.7 * t), 0.0])
        ekf.predict(t, xi_dd + rng.normal(0.0, noise.accel_noise_m_s2, 3))
        if k % 2 == 0:  # a direction rotated by sigma in each of the two directions across it
            n = sd.cable_unit_vector(theta)
            a, b = np.linalg.svd(n[None, :])[2][1:]
            n_meas = n + sigma * rng.normal() * a + sigma * rng.normal() * b
            nis.append(ekf.update(n_meas, sigma))
        if t > 2.0:
            err = ekf.x - np.concatenate([theta, dtheta])
            nees.append(err @ np.linalg.solve(ekf.P, err))
        theta, dtheta = rk4_swing(theta, dtheta, xi_dd, dt)
    k = len(nees)
    lo, hi = chi2.ppf([0.005, 0.995], 4 * k) / k
    assert lo / 1.5 < np.mean(nees) < hi * 1.5, np.mean(nees)
    assert 1.5 < np.mean(nis[100:]) < 2.5  # two informative dimensions


def test_formation_damping_takes_the_energy_out_of_a_long_pendulum():
    """Paper 001's correction on a formation (tether10's 7 m, 5 kg): with the apex following
    eps exactly, a 0.3 rad swing loses 90 % of its energy within 30 s; without it none. And
    eps settles at (gamma_theta / gamma_x)^2 h for a constant h."""
    from flightstack.control.formation_damping import FormationDamping

    mp, L, dt = 5.0, 7.09, 0.004
    damping = FormationDamping(CorrectionGains(gamma_x=1.0, gamma_theta=0.5), mp)
    for k in range(5000):
        damping.update(k * dt, np.array([0.1, 0.0, 0.0]), np.zeros(3))
    assert damping.eps == pytest.approx([0.25 * mp * 0.1, 0.0, 0.0], rel=1e-6)

    def energy_after(gamma_theta):
        d = FormationDamping(CorrectionGains(gamma_x=1.0, gamma_theta=gamma_theta), mp)
        theta, dtheta, eps_dot_prev = np.array([0.3, 0.0]), np.zeros(2), np.zeros(3)
        for k in range(int(30.0 / dt)):
            pivot = d.eps  # the formation's apex follows its shifted reference exactly
            payload = pivot + L * sd.cable_unit_vector(theta)
            d.update(k * dt, payload, pivot - np.array([0.0, 0.0, L]))
            xi_dd = (d.eps_dot - eps_dot_prev) / dt if k else np.zeros(3)
            eps_dot_prev = d.eps_dot.copy()
            theta, dtheta = rk4_swing(theta, dtheta, xi_dd, dt, mp, L)
        return 0.5 * dtheta @ sd.M_theta(theta, mp, L) @ dtheta + sd.potential_energy(theta, mp, L)

    E0 = sd.potential_energy(np.array([0.3, 0.0]), mp, L)
    assert energy_after(0.5) < 0.1 * E0
    assert energy_after(0.0) > 0.95 * E0

