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


def test_square_mission_references_are_the_trajectory_offset_per_vehicle_bit_for_bit():
    """The square mission evaluates the formation's centre once per instant (and `prepare`, the
    companion's work for the next period, ahead of it): each vehicle's reference is still its
    offset trajectory's, to the bit, with a right or a wrong guess of the next instant."""
    from types import SimpleNamespace

    from flightstack.control.base import Reference
    from flightstack.missions import FleetSettings
    from flightstack.missions.square.config import SquareConfig
    from flightstack.missions.square.mission import SquareMission

    holds = [np.array([0.0, 0.0, 0.5]), np.array([3.0, 0.0, 0.4]), np.array([0.0, 3.0, 0.6])]
    vehicles = [SimpleNamespace(index=i, hold=Reference(h, np.zeros(3), np.zeros(3), 0.3 * i)) for i, h in enumerate(holds)]
    mission = SquareMission(SquareConfig(side_m=3.0, altitude_m=2.5, segment_s=3.0, laps=1, hold_s=1.0),
                            FleetSettings(3, 250.0, None), lambda text: None)
    end = mission.start(vehicles, 20.0)
    centre = np.mean(holds, axis=0)
    traj = square(centre, 2.5, 3.0, 3.0, 20.0, 1, 0.0)
    for k, t in enumerate(np.arange(20.0, end + 1.0, 0.004 * 7).tolist()):
        mission.prepare(t if k % 3 else t + 0.004)
        for i, h in enumerate(holds):
            offset = h - centre
            offset[2] = 0.0
            want, got = traj.at(t, offset), mission.reference(i, t)
            for a, b in ((want.position_enu_m, got.position_enu_m), (want.velocity_enu_m_s, got.velocity_enu_m_s),
                         (want.acceleration_enu_m_s2, got.acceleration_enu_m_s2)):
                assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), (i, t)
            assert got.yaw_rad == 0.3 * i
