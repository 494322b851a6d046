"""Internal-force control (flightstack/control/load_sharing.py): the projector, the cable-force
estimate from what a vehicle flies and feels, and the law's effect."""

import math

import numpy as np
import pytest

from flightstack.control.load_sharing import LoadSharing, cable_force_enu, internal_projector
from flightstack.geometry import rotation

G = 9.80665


def ring(n, off_vertical_deg):
    a, th = np.linspace(0.0, 2 * math.pi, n, endpoint=False), math.radians(off_vertical_deg)
    return np.column_stack([np.sin(th) * np.cos(a), np.sin(th) * np.sin(a), np.full(n, np.cos(th))])


def test_projector_keeps_only_tensions_that_move_nothing():
    q = ring(10, 16.4) + np.random.default_rng(3).normal(0.0, 0.02, (10, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    P = internal_projector(q)
    assert P == pytest.approx(P.T, abs=1e-12) and P @ P == pytest.approx(P, abs=1e-12)
    assert q.T @ P == pytest.approx(np.zeros((3, 10)), abs=1e-12)  # W P = 0: no wrench on the payload
    assert np.trace(P) == pytest.approx(7.0)  # N - 3 internal directions
    assert internal_projector(ring(3, 35.0)) == pytest.approx(np.zeros((3, 3)), abs=1e-12)  # three cables: none


def test_cable_force_from_thrust_and_accelerometer():
    """A tilted vehicle at rest with a cable pulling it: the accelerometer reads (f b3 + F) / m in
    the body; the estimate returns F."""
    m, F = 1.2, np.array([0.8, -0.5, -4.0])
    f_vec = m * G * np.array([0.0, 0.0, 1.0]) - F  # at rest: thrust balances weight and cable
    b3 = f_vec / np.linalg.norm(f_vec)
    axis = np.cross([0.0, 0.0, 1.0], b3)
    angle = math.asin(np.linalg.norm(axis))
    axis /= np.linalg.norm(axis)
    q = np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])
    R = rotation(q)
    accel_flu = R.T @ (f_vec + F) / m  # specific force
    bias = np.array([0.01, -0.02, 0.03])
    got = cable_force_enu(m, q, accel_flu + bias, bias, float(np.linalg.norm(f_vec)))
    assert got == pytest.approx(F, abs=1e-12)


def test_shifts_unload_the_overloaded_and_leave_the_wrench():
    """Ten cables at their planned 5 N but two neighbours at 8 and 2 N: the overloaded vehicle's
    reference moves towards the payload, the slack one's away, and the shifts (as tensions) carry
    no net force to the payload."""
    q = ring(10, 16.4)
    T_plan = np.full(10, 5.0)
    T_hat = T_plan.copy()
    T_hat[0], T_hat[1] = 8.0, 2.0
    sharing = LoadSharing(10, gain_m_per_n=0.02, max_rate_m_s=0.05)
    assert sharing.update(0.0, -T_hat[:, None] * q, q, T_plan) == pytest.approx(np.zeros(10))  # starts at 0 ...
    first = sharing.update(0.1, -T_hat[:, None] * q, q, T_plan)
    assert np.abs(first).max() == pytest.approx(0.005)  # ... and moves at most 5 cm/s
    for k in range(2, 40):
        delta = sharing.update(0.1 * k, -T_hat[:, None] * q, q, T_plan)
    assert delta[0] < -0.02 and delta[1] > 0.02
    assert delta == pytest.approx(-0.02 * internal_projector(q) @ (T_hat - T_plan))
    assert q.T @ delta == pytest.approx(np.zeros(3), abs=1e-12)
    # a heavier payload than planned (every cable 10 % over) is not internal: no shift
    heavier = LoadSharing(10, gain_m_per_n=0.02)
    for k in range(20):
        assert heavier.update(0.1 * k, -1.1 * T_plan[:, None] * q, q, T_plan) == pytest.approx(np.zeros(10), abs=1e-12)


def test_the_estimate_is_low_passed():
    q = ring(4, 30.0)
    sharing = LoadSharing(4, 0.02, time_constant_s=0.2)
    sharing.update(0.0, -5.0 * q, q, np.full(4, 5.0))
    step = -5.0 * q
    step[0] = -9.0 * q[0]
    sharing.update(0.2, step, q, np.full(4, 5.0))  # one time constant later: 1 - 1/e of the step
    assert -sharing.force_n[0] @ q[0] == pytest.approx(5.0 + 4.0 * (1 - math.exp(-1.0)), rel=1e-9)
