"""Paper 002's joint laws and impedance against hand-worked values and their defining
properties: the power function (eq. 13), the sliding surface (eq. 8), NFTSM's finite-time
reaching on the nominal model, time-delay estimation of H_0, the impedance's equilibria."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flightstack.control.impedance import ImpedanceGains, ImpedanceModel, task_jacobian, task_pose
from flightstack.control.joint_laws import (NftsmGains, TimeDelayEstimator, fal, nftsm_surface, nftsm_torque,
                                            smc_torque)
from flightstack.estimation.cog import load_arm

ARM = load_arm(Path(__file__).resolve().parents[2] / "configs" / "arms" / "paper002_arm.toml")
POSE = np.radians([0.0, 60.0, 30.0])


def table1(h: float = 0.1) -> NftsmGains:
    return NftsmGains(k1=np.array([0.3, 0.3, 0.2]), k2=np.array([0.2, 0.2, 0.1]), alpha=np.full(3, 2.0),
                      beta=np.full(3, 1.5), c1=np.array([0.5, 0.5, 0.4]), c2=np.ones(3), h=np.full(3, h),
                      p=0.5, delta=0.1)


def test_the_power_function_by_hand():
    assert fal(np.array([0.5]), 0.5, 0.1)[0] == pytest.approx(math.sqrt(0.5))
    assert fal(np.array([0.05]), 0.5, 0.1)[0] == pytest.approx(0.05 / math.sqrt(0.1))  # linear inside delta
    assert fal(np.array([-0.2]), 0.1, 0.1)[0] == pytest.approx(-(0.2 ** 0.1))
    at, inside = fal(np.array([0.1, 0.1 - 1e-12]), 0.3, 0.1)
    assert at == pytest.approx(inside, abs=1e-9)  # continuous at delta


def test_the_sliding_surface_by_hand():
    g = table1()
    s = nftsm_surface(np.array([0.2, -0.5, 0.0]), np.array([-0.3, 0.0, 0.4]), g)
    assert s == pytest.approx([0.2 + 0.3 * 0.04 - 0.2 * 0.3 ** 1.5, -0.5 - 0.3 * 0.25, 0.1 * 0.4 ** 1.5])


def fly_nominal(g: NftsmGains, seconds: float, dt: float = 5e-4) -> tuple[np.ndarray, np.ndarray]:
    """The nominal model M_bar q'' = tau - H_0 (H_0 known) from §3.1's step: q_d = 20 deg."""
    M_bar, H0 = np.full(3, 0.6), np.array([0.3, -0.2, 0.1])
    q, q_dot, q_d = np.radians([0.0, 60.0, 30.0]), np.zeros(3), np.radians([20.0] * 3)
    s_log, e_log = [], []
    for _ in range(round(seconds / dt)):
        e, e_dot = q - q_d, q_dot
        tau = nftsm_torque(e, e_dot, np.zeros(3), H0, M_bar, g, smooth=False)
        q_dot = q_dot + dt * (tau - H0) / M_bar
        q = q + dt * q_dot
        s_log.append(nftsm_surface(q - q_d, q_dot, g))
        e_log.append(q - q_d)
    return np.abs(np.array(s_log)), np.abs(np.array(e_log))


def test_nftsm_reaches_the_surface_in_finite_time_on_the_nominal_model():
    s, e = fly_nominal(table1(), 15.0)
    reached = np.argmax(s < 1e-4, axis=0)  # the first sample on the surface, per joint
    assert (s[0] > 0.1).all() and (reached > 0).all()
    # table 1's small reaching gains (c1 = 0.4-0.5, c2 = 1) take 5.9, 10.2 and 13.4 s here
    assert (reached * 5e-4 < 14.5).all()
    # on it, it stays (to the step's resolution), and the error follows it to zero
    for j in range(3):
        assert s[reached[j]:, j].max() < 2e-3
    assert (e[-1] < 1e-3).all()
    # an exponential reaching law (h = 1) is still away from the surface then: the finite time
    # is the fractional power's
    s_exp, _ = fly_nominal(table1(h=1.0), 15.0)
    assert (s_exp[reached, range(3)] > 0.05).all()


def test_time_delay_estimation_recovers_a_constant_disturbance():
    M_bar, H0 = np.full(3, 0.6), np.array([0.3, -0.2, 0.1])
    tde = TimeDelayEstimator(M_bar)
    rate, dt, estimates, tau = np.zeros(3), 0.004, [], np.zeros(3)
    for k in range(5):
        estimates.append(tde.estimate(k * dt, rate, tau))
        tau = np.array([1.0, -0.5, 0.2]) * math.cos(k)
        rate = rate + dt * (tau - H0) / M_bar  # the plant M_bar theta'' = tau - H_0
    assert estimates[0] == pytest.approx(np.zeros(3))
    for est in estimates[1:]:
        assert est == pytest.approx(H0)


def test_saturated_smc_is_its_boundary_layer():
    M_bar, lam, Gamma = np.full(3, 0.6), np.array([2.0, 2.0, 1.0]), np.array([10.0, 10.0, 8.0])
    e, e_dot = np.array([1.0, 0.1, -0.2]), np.array([0.0, -0.1, 0.0])
    tau = smc_torque(e, e_dot, np.zeros(3), np.zeros(3), M_bar, lam, Gamma, 0.5)
    # by hand: s1 = (2, 0.1, -0.2); sat(s1 / 0.5) = (1, 0.2, -0.4); M_bar lambda e' = (0, -0.12, 0)
    assert tau == pytest.approx([10.0, -0.12 + 2.0, -3.2])
    assert tau[0] == pytest.approx(10.0)  # saturated outside the layer


def test_the_task_jacobian_matches_the_kinematics():
    J = task_jacobian(ARM, POSE)
    dq = np.array([1e-4, -2e-4, 1.5e-4])
    assert task_pose(ARM, POSE + dq) - task_pose(ARM, POSE) == pytest.approx(J @ dq, abs=1e-7)
    x, z, phi = task_pose(ARM, POSE)
    # at [0, 60, 30] deg: link 1 hangs, link 2 at 60 deg, link 3 level and forward (arm file)
    assert x == pytest.approx(0.15 * math.sin(math.radians(60)) + 0.12)
    assert z == pytest.approx(-0.06 - 0.15 - 0.15 * math.cos(math.radians(60)))
    assert phi == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("contact_n", [0.0, 10.0])
def test_the_impedance_settles_where_eq_3_puts_it(contact_n):
    gains = ImpedanceGains(np.array([10.0, 10.0]), np.array([200.0, 200.0]), np.array([1000.0, 1000.0]))
    model = ImpedanceModel(ARM, gains, POSE)
    x_d = task_pose(ARM, POSE)
    F_d = np.array([10.0, 0.0])  # push 10 N forward
    for _ in range(1000):
        ref = model.step(0.004, x_d, np.zeros(3), np.zeros(3), np.array([contact_n, 0.0]), F_d)
    # K (x - x_d) = F_d - F: in free space 1 cm beyond x_d; with F = F_d at x_d
    expected = x_d + np.array([(10.0 - contact_n) / 1000.0, 0.0, 0.0])
    assert task_pose(ARM, ref.q) == pytest.approx(expected, abs=1e-6)
    assert np.abs(ref.q_dot).max() < 1e-6
