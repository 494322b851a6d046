"""Paper 000's planning: min-snap QP (eq. 12-14), wrench space and tension margin (eq. 8-11)."""

import math

import numpy as np
import pytest

from flightstack.planning import minsnap, wrench
from flightstack.planning.minsnap import DEGREE, min_snap, plan_feasible

G = wrench.GRAVITY_M_S2
WAYPOINTS = np.array([[0, 0, 1], [10, 0, 1], [10, 10, 1], [0, 10, 1]], float)  # paper 000 §4.1, z-up
TIMES = np.array([0.0, 5.0, 10.0, 15.0])
TETHER3_Q = np.array([[0, 1 / math.sqrt(3), math.sqrt(2 / 3)], [-0.5, -1 / (2 * math.sqrt(3)), math.sqrt(2 / 3)],
                      [0.5, -1 / (2 * math.sqrt(3)), math.sqrt(2 / 3)]])


def test_min_snap_meets_every_waypoint_and_continuity_constraint():
    plan = min_snap(WAYPOINTS, TIMES)
    for w, t in zip(WAYPOINTS, TIMES):
        assert plan.derivative(t) == pytest.approx(w, abs=1e-6)
    for t in (TIMES[0], TIMES[-1]):  # rest at both ends: velocity to jerk
        for r in range(1, minsnap.REST_DERIVATIVES + 1):
            assert plan.derivative(t, r) == pytest.approx(np.zeros(3), abs=1e-6)
    for t in TIMES[1:-1]:
        for r in range(1, 6):
            assert plan.derivative(t - 1e-9, r) == pytest.approx(plan.derivative(t + 1e-9, r), abs=1e-5)
    assert np.linalg.norm(plan.derivative(5.0, 1)) > 1.0  # it flies through, not stopping at, the waypoints


def kkt_min_snap(waypoints, times):
    """The same QP by a direct KKT solve, the closed form of an equality-constrained QP."""
    m, n1 = len(times) - 1, DEGREE + 1
    T = np.diff(times)
    H = np.zeros((m * n1, m * n1))
    for j in range(m):
        H[j * n1:(j + 1) * n1, j * n1:(j + 1) * n1] = minsnap._cost_block(T[j])
    H /= np.abs(H).max()
    rows, rhs = [], []
    for j in range(m):
        for s, w in ((0.0, waypoints[j]), (1.0, waypoints[j + 1])):
            row = np.zeros(m * n1)
            row[j * n1:(j + 1) * n1] = minsnap._derivative_row(0, s, T[j])
            rows.append(row)
            rhs.append(w)
    for j in range(m - 1):
        for r in range(1, 6):
            row = np.zeros(m * n1)
            row[j * n1:(j + 1) * n1] = minsnap._derivative_row(r, 1.0, T[j])
            row[(j + 1) * n1:(j + 2) * n1] = -minsnap._derivative_row(r, 0.0, T[j + 1])
            rows.append(row)
            rhs.append(np.zeros(3))
    for r in range(1, minsnap.REST_DERIVATIVES + 1):
        for j, s in ((0, 0.0), (m - 1, 1.0)):
            row = np.zeros(m * n1)
            row[j * n1:(j + 1) * n1] = minsnap._derivative_row(r, s, T[j])
            rows.append(row)
            rhs.append(np.zeros(3))
    A, b = np.array(rows), np.array(rhs)
    K = np.block([[H, A.T], [A, np.zeros((len(A), len(A)))]])
    sol = np.linalg.lstsq(K, np.vstack([np.zeros((m * n1, 3)), b]), rcond=None)[0]
    return minsnap.PiecewisePolynomial(np.asarray(times, float), sol[:m * n1].reshape(m, n1, 3))


def test_min_snap_agrees_with_the_kkt_solution():
    plan, ref = min_snap(WAYPOINTS, TIMES), kkt_min_snap(WAYPOINTS, TIMES)
    for t in np.linspace(0.0, 15.0, 61):  # OSQP, polished: ~1e-6 m
        assert plan.derivative(t) == pytest.approx(ref.derivative(t), abs=2e-6)


def test_one_segment_is_the_closed_form_degree_11_polynomial():
    """Rest to rest (derivatives 1 .. 3 zero) over one segment: the Euler-Lagrange equation
    x^(12) = 0 with the natural conditions x^(6) = x^(7) = 0 at both ends (the 4th and 5th
    derivatives are free there) has a unique solution of degree 11, fixed by those 12
    conditions; the QP's against a direct solve of them."""
    a, b, T = np.array([1.0, -2.0, 0.5]), np.array([4.0, 3.0, 2.0]), 3.0
    plan = min_snap(np.array([a, b]), np.array([2.0, 2.0 + T]))
    rows = [minsnap._derivative_row(r, s, 1.0) for s in (0.0, 1.0) for r in (0, 1, 2, 3, 6, 7)]
    rhs = [[0.0] * 6 + [1.0] + [0.0] * 5][0]
    shape = np.linalg.solve(np.array(rows), np.array(rhs))  # x(0) = 0, x(1) = 1, the rest 0
    for s in np.linspace(0.0, 1.0, 11):
        expected = a + (b - a) * (shape @ minsnap._derivative_row(0, s, 1.0))
        assert plan.derivative(2.0 + s * T) == pytest.approx(expected, abs=1e-6)


def test_stretching_stops_at_the_first_feasible_timing():
    def slow_enough(plan):
        return max(np.abs(plan.derivative(t, 2)).max() for t in np.linspace(plan.start_s, plan.end_s, 200)) < 0.8

    plan = plan_feasible(WAYPOINTS, TIMES, slow_enough)
    assert slow_enough(plan) and plan.end_s > 15.0
    shorter = (plan.knots_s - plan.knots_s[0]) / 1.1
    assert not slow_enough(min_snap(WAYPOINTS, shorter))


def test_max_tension_is_where_the_thrust_limit_is_reached():
    q = TETHER3_Q[0]
    for acc in (np.zeros(3), np.array([2.0, 0.0, 0.0]), np.array([0.0, -1.0, 3.0])):
        a = acc + G * wrench.E3
        T = wrench.max_tension_n(1.0, 18.0, a, q)
        assert np.linalg.norm(1.0 * a + T * q) == pytest.approx(18.0)  # eq. 5 at the limit
        assert np.linalg.norm(1.0 * a + 0.99 * T * q) < 18.0


def test_wrench_space_margin_and_carriable_mass():
    space = wrench.configuration_space(TETHER3_Q, 1.0, 18.0, 0.1)
    # the zonotope's vertices are tension combinations: every one is reachable
    assert len(space.vertices) == 8
    lo, hi = space.mass_range_kg(G * wrench.E3)
    # hover: every cable at T = m g / (3 sin theta); at the highest mass one vehicle is at its limit
    T_max = wrench.max_tension_n(1.0, 18.0, G * wrench.E3, TETHER3_Q[0])
    assert hi == pytest.approx(3 * T_max * TETHER3_Q[0, 2] / G, rel=1e-9)
    assert lo == pytest.approx(3 * 0.1 * TETHER3_Q[0, 2] / G, rel=1e-9)
    gamma = wrench.tension_margin(TETHER3_Q, 1.0, 18.0, 0.1, 0.5)
    assert gamma > 0.0
    # gamma is the distance to the boundary: a push of gamma in the worst direction reaches it
    w = 0.5 * G * wrench.E3
    assert space.margin(w) == pytest.approx(gamma)
    nearest = space.facets[np.argmax(space.facets[:, :3] @ w + space.facets[:, 3])]
    assert space.margin(w + gamma * nearest[:3]) == pytest.approx(0.0, abs=1e-9)
    assert space.margin(w + 1.01 * gamma * nearest[:3]) < 0.0
    assert wrench.tension_margin(TETHER3_Q, 1.0, 18.0, 0.1, 5.0) < 0.0  # 5 kg is too heavy for three
    outside = space.margin(5.0 * G * wrench.E3)
    assert -outside == pytest.approx(np.linalg.norm(5.0 * G * wrench.E3 - space.project(5.0 * G * wrench.E3)))


def test_carriable_mass_falls_with_lower_cables_and_with_acceleration():
    """Paper 000 §1.3, figs. 2-3: lower out-of-plane angles and harder acceleration both
    reduce the heaviest payload."""
    def heaviest(theta_deg, ax=0.0):
        Q = np.array([wrench.cable_direction(g, math.radians(theta_deg)) for g in (0.0, 2 * math.pi / 3, -2 * math.pi / 3)])
        return wrench.heaviest_payload_kg(Q, 1.0, 18.0, 0.1, np.array([ax, 0.0, 0.0]))

    by_angle = [heaviest(t) for t in (20, 40, 60, 80)]
    by_acc = [heaviest(60, a) for a in (0.0, 1.0, 2.0, 4.0)]
    assert all(a < b for a, b in zip(by_angle, by_angle[1:]))
    assert all(a > b for a, b in zip(by_acc, by_acc[1:]))


def tether3_task(**kw):
    from flightstack.planning.tension import TensionLimits
    from flightstack.planning.transport import TransportTask

    return TransportTask(WAYPOINTS, TIMES, 0.5, np.full(3, 1.5), TETHER3_Q, np.ones(3), np.full(3, 18.0),
                         TensionLimits(0.1, 10.0, math.radians(60.0)), **kw)


def test_tension_distribution_supplies_the_payload_wrench_within_bounds_and_angles():
    from flightstack.planning.tension import payload_wrench
    from flightstack.planning.transport import plan_transport

    plan = plan_transport(tether3_task())
    lim = plan.task.limits
    for t, f in zip(plan.sample_times_s, plan.forces_n):
        assert f.sum(axis=0) == pytest.approx(payload_wrench(0.5, plan.payload.derivative(t, 2)), abs=1e-6)  # W T = w_p
        T = np.linalg.norm(f, axis=1)
        assert np.all(T >= lim.T_min_n - 1e-9) and np.all(T <= lim.T_max_n + 1e-9)
        q = f / T[:, None]
        for i in range(3):
            for j in range(i + 1, 3):
                assert q[i] @ q[j] <= math.cos(lim.min_angle_rad) + 1e-7
    # at rest the 2-norm optimum with phi = 60 deg is the paper's initial cone, unrotated
    assert plan.directions(0.0) == pytest.approx(TETHER3_Q, abs=1e-6)
    assert plan.tensions_n[0] == pytest.approx([0.5 * G / (3 * math.sqrt(2 / 3))] * 3, rel=1e-6)


def test_vehicle_references_keep_cables_apart_and_are_consistent():
    from flightstack.planning.transport import plan_transport

    plan = plan_transport(tether3_task())
    h = 1e-4
    for t in np.linspace(0.01, plan.end_s - 0.01, 157):  # between the 20 Hz samples too
        r = [plan.vehicle_state(i, t) for i in range(3)]
        p = plan.payload.derivative(t)
        q = [(ri[0] - p) / 1.5 for ri in r]
        for i in range(3):
            assert np.linalg.norm(q[i]) == pytest.approx(1.0, abs=1e-9)  # on the cable's sphere
            for j in range(i + 1, 3):
                assert math.degrees(math.acos(q[i] @ q[j])) >= 60.0 - 0.05
            # the velocity and acceleration are the derivatives of the position
            fd_v = (plan.vehicle_state(i, t + h)[0] - plan.vehicle_state(i, t - h)[0]) / (2 * h)
            fd_a = (plan.vehicle_state(i, t + h)[1] - plan.vehicle_state(i, t - h)[1]) / (2 * h)
            assert r[i][1] == pytest.approx(fd_v, abs=1e-4)
            assert r[i][2] == pytest.approx(fd_a, abs=1e-3)


def test_tether10_distribution_keeps_ten_cables_phi_apart():
    from flightstack.planning.tension import TensionDistributor, TensionLimits, payload_wrench

    R, phi = 2.0, math.radians(10.0)
    L = R * math.sin(math.pi / 10) / math.sin(phi / 2)  # paper 000 §4.2
    el = math.acos(R / L)
    Q = np.array([wrench.cable_direction(2 * math.pi * i / 10, el) for i in range(10)])
    d = TensionDistributor(10, TensionLimits(0.1, 10.0, phi))
    f = Q * (5.0 * G / 10 / Q[0, 2])
    for acc in ([0, 0, 0], [1.5, 0, 0], [1.0, -1.0, 0.5], [0, 0, -2.0]):
        w = payload_wrench(5.0, np.array(acc, float))
        f = d.solve(w, f)
        assert f.sum(axis=0) == pytest.approx(w, abs=1e-6)
        q = f / np.linalg.norm(f, axis=1, keepdims=True)
        cos = q @ q.T
        assert cos[np.triu_indices(10, 1)].max() <= math.cos(phi) + 1e-7
        assert np.linalg.norm(f, axis=1).max() <= 10.0 + 1e-9


def test_tether10_spread_keeps_the_cone_open():
    """Along tether10's plan the least 2-norm alone packs the ten cables into a cluster (two end
    up near 5 deg off the force axis); with spread_min = 16 deg every cable stays that far off
    it at every sample, the wrench and phi still met."""
    from flightstack.planning.tension import TensionLimits, payload_wrench
    from flightstack.planning.transport import TransportTask, plan_transport

    R, phi = 2.0, math.radians(10.0)
    L = R * math.sin(math.pi / 10) / math.sin(phi / 2)  # paper 000 §4.2
    Q = np.array([wrench.cable_direction(2 * math.pi * i / 10, math.acos(R / L)) for i in range(10)])

    def plan(spread_deg):
        return plan_transport(TransportTask(WAYPOINTS, TIMES, 5.0, np.full(10, L), Q, np.ones(10), np.full(10, 18.0),
                                            TensionLimits(0.1, 10.0, phi, min_spread_rad=math.radians(spread_deg))))

    def off_axis_deg(f):
        w = f.sum(axis=0)
        q = f / np.linalg.norm(f, axis=1, keepdims=True)
        return np.degrees(np.arccos(q @ (w / np.linalg.norm(w))))

    assert min(off_axis_deg(f).min() for f in plan(0.0).forces_n) < 8.0
    spread = plan(16.0)
    for t, f in zip(spread.sample_times_s, spread.forces_n):
        assert f.sum(axis=0) == pytest.approx(payload_wrench(5.0, spread.payload.derivative(t, 2)), abs=1e-6)
        assert off_axis_deg(f).min() >= 16.0 - 1e-5
        q = f / np.linalg.norm(f, axis=1, keepdims=True)
        assert (q @ q.T)[np.triu_indices(10, 1)].max() <= math.cos(phi) + 1e-7
