"""Reference trajectories are smooth and pass their waypoints at rest."""

import numpy as np
import pytest

from flightstack.reference import min_jerk, square


def test_min_jerk_boundary_conditions_and_derivatives():
    p0, p1, T = np.array([0.0, 1.0, 2.0]), np.array([3.0, -1.0, 2.5]), 2.0
    for t, want in ((0.0, p0), (T, p1)):
        p, v, a = min_jerk(p0, p1, T, t)
        assert p == pytest.approx(want) and v == pytest.approx(np.zeros(3)) and a == pytest.approx(np.zeros(3))
    h = 1e-5
    for t in (0.3, 1.0, 1.7):
        p_plus, v_plus, _ = min_jerk(p0, p1, T, t + h)
        p_minus, v_minus, _ = min_jerk(p0, p1, T, t - h)
        _, v, a = min_jerk(p0, p1, T, t)
        assert (p_plus - p_minus) / (2 * h) == pytest.approx(v, abs=1e-6)
        assert (v_plus - v_minus) / (2 * h) == pytest.approx(a, abs=1e-5)


def test_square_visits_the_corners():
    traj = square(np.array([1.0, 2.0, 0.3]), 2.5, 6.0, 3.0, 10.0, 1, 1.57)
    assert traj.at(10.0).position_enu_m == pytest.approx([1.0, 2.0, 0.3])
    assert traj.at(13.0).position_enu_m == pytest.approx([1.0, 2.0, 2.5])
    assert traj.at(16.0).position_enu_m == pytest.approx([7.0, 2.0, 2.5])
    assert traj.at(19.0).position_enu_m == pytest.approx([7.0, 8.0, 2.5])
    assert traj.at(traj.end_s + 5).position_enu_m == pytest.approx([1.0, 2.0, 2.5])
    assert traj.at(14.5, offset=np.array([0.0, -2.0, 0.0])).position_enu_m[1] == pytest.approx(0.0)
