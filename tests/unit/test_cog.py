"""Paper 003's arm kinematics, centre of gravity and grasped-mass estimate (pure cores)."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flightstack.estimation.cog import (ArmModel, DhLink, GraspedMassEstimator, GRAVITY_M_S2, centre_of_gravity,
                                        link_frames, load_arm)

ARM = load_arm(Path(__file__).resolve().parents[2] / "configs" / "arms" / "paper003_arm.toml")


def test_the_paper_arm_at_zero_by_hand():
    """q = 0 in J_0 (identity base), worked by hand through table 1: J1 (a0, 0, 0), J2 (a0 + a1, 0, 0),
    J3 (a0 + a1 + a2, 0, 0) turned by pi/2 about z; J4 then sits a3' along y0 and d4' along x0
    (alpha_3 = pi/2 turns z4 onto x0); the tool a4' along x4 = y0 and d5' along z4 = x0."""
    frames = link_frames(replace(ARM, base_rotation=np.eye(3)), np.zeros(4))
    a0, a1, a2, a3, d4, a4, d5 = 0.038, 0.08, 0.089, 0.0011, 0.0785, 0.034, 0.0793
    assert frames[2][:3, 3] == pytest.approx([a0 + a1 + a2, 0.0, 0.0])
    assert frames[3][:3, 3] == pytest.approx([a0 + a1 + a2 + d4, a3, 0.0])
    assert frames[4][:3, 3] == pytest.approx([a0 + a1 + a2 + d4 + d5, a3 + a4, 0.0])
    assert frames[3][:3, 2] == pytest.approx([1.0, 0.0, 0.0])  # z4 = x0
    # in B: through the base rotation (ERRATA's, a proper rotation)
    assert link_frames(ARM, np.zeros(4))[4][:3, 3] == pytest.approx(ARM.base_rotation @ frames[4][:3, 3])
    assert np.linalg.det(ARM.base_rotation) == pytest.approx(1.0)


def test_a_planar_two_link_arm_is_the_textbook_one():
    arm = ArmModel("planar", 1.0, np.eye(3), np.zeros(3), (
        DhLink(0.0, 0.0, 0.0, 0.0, 1.0), DhLink(0.0, 0.7, 0.0, 0.0, 1.0), DhLink(0.0, 0.4, 0.0, 0.0, 0.5, revolute=False)))
    rng = np.random.default_rng(3)
    for q in rng.uniform(-math.pi, math.pi, (20, 2)):
        tool = link_frames(arm, q)[-1][:3, 3]
        assert tool == pytest.approx([0.7 * math.cos(q[0]) + 0.4 * math.cos(q[0] + q[1]),
                                      0.7 * math.sin(q[0]) + 0.4 * math.sin(q[0] + q[1]), 0.0])


def test_centre_of_gravity_is_the_mass_weighted_mean_and_moves_with_the_arm():
    q = np.array([0.3, -0.4, 0.2, 1.0])
    frames = link_frames(ARM, q)
    origins = [f[:3, 3] for f in frames]
    mids = [0.5 * (a + b) for a, b in zip(origins, origins[1:])] + [origins[-1]]
    m = np.array([link.mass_kg for link in ARM.links])
    expected = (m @ np.array(mids)) / (ARM.platform_mass_kg + m.sum())
    assert centre_of_gravity(ARM, q) == pytest.approx(expected)
    with_load = centre_of_gravity(ARM, q, grasped_kg=0.2)
    assert with_load == pytest.approx((expected * ARM.mass_kg + 0.2 * origins[-1]) / (ARM.mass_kg + 0.2))
    # eq. 29's motion moves r_G by centimetres (fig. 4): a real offset for the attitude loop
    path = [centre_of_gravity(ARM, np.array([0.01 * math.pi * (t - 50), 0.01 * math.pi * (50 - t),
                                             0.01 * math.pi * (t - 50), 0.02 * math.pi * t])) for t in range(0, 101, 5)]
    span = np.ptp(np.array(path), axis=0)
    assert 0.01 < span.max() < 0.2
    assert ARM.mass_kg == pytest.approx(0.3161 + 0.1764 + 0.0155 + 0.1144 + 0.0712 + 0.1194)


def test_grasped_mass_least_squares_converges_and_follows_a_load_change():
    """Hover thrust = total weight plus 0.05 N noise at 100 Hz: the estimate is within 3 sigma of
    the attached 0.1 kg and its sigma shrinks as 1/sqrt(k); a second load (0.25 kg) is detected
    and tracked."""
    rng = np.random.default_rng(5)
    est = GraspedMassEstimator(ARM.mass_kg, thrust_noise_n=0.05)
    for k in range(3000):
        m_d = 0.1 if k < 1500 else 0.25
        z_acc = 0.3 * math.sin(0.01 * k)  # a vehicle in motion, not only hover
        est.update((ARM.mass_kg + m_d) * (GRAVITY_M_S2 + z_acc) + rng.normal(0.0, 0.05), 1.0, z_acc)
        if k == 1499:
            assert abs(est.estimate_kg - 0.1) < 3 * est.sigma_kg
            assert est.sigma_kg < 0.05 / GRAVITY_M_S2 / math.sqrt(1000)
    assert est.changes >= 1
    assert abs(est.estimate_kg - 0.25) < 3 * est.sigma_kg + 1e-3


def test_a_reflection_for_a_base_is_refused(tmp_path):
    text = (Path(__file__).resolve().parents[2] / "configs" / "arms" / "paper003_arm.toml").read_text()
    bad = text.replace("[0.0, 0.7071067811865476, -0.7071067811865476]", "[0.0, 0.7071067811865476, 0.7071067811865476]")
    bad = bad.replace("[[0.0, 0.7071067811865476, 0.7071067811865476]", "[[0.0, 0.7071067811865476, -0.7071067811865476]")
    (tmp_path / "a.toml").write_text(bad)
    with pytest.raises(ValueError, match="base_rotation must be a rotation"):
        load_arm(tmp_path / "a.toml")


def test_centre_of_gravity_sigma_is_the_grasped_masss_spread_through_eq9():
    """Monte Carlo: r_G over grasped masses drawn with the estimate's sigma has the spread the
    linearised formula gives (within 5 %)."""
    from flightstack.estimation.cog import centre_of_gravity_sigma

    q, m_d, sigma = np.array([0.4, -0.3, 0.5, 1.0]), 0.1, 0.01
    rng = np.random.default_rng(9)
    samples = np.array([centre_of_gravity(ARM, q, m) for m in rng.normal(m_d, sigma, 4000)])
    assert samples.std(axis=0) == pytest.approx(centre_of_gravity_sigma(ARM, q, m_d, sigma), rel=0.05)
