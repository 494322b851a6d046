"""Paper 003's Q(s) (eq. 18) as the autopilot flies it (Tustin at the loop's period): the design
requirements ERRATA says the printed eq. 31 misses."""

import numpy as np
import pytest

from sitl.autopilot.backstepping_attitude import Q_TAU_1, Q_TAU_2, _Biquad


def response(f: _Biquad, hz: float, dt: float) -> complex:
    z = np.exp(2j * np.pi * hz * dt)
    (b0, b1, b2), (a1, a2) = f.b, f.a
    return (b0 + b1 / z + b2 / z**2) / (1.0 + a1 / z + a2 / z**2)


@pytest.mark.parametrize("dt", [0.01, 0.004, 0.001])
def test_unit_dc_gain_and_20_db_at_50_hz(dt):
    f = _Biquad(dt)
    assert abs(response(f, 0.0, dt)) == pytest.approx(1.0, abs=1e-9)
    assert 20 * np.log10(abs(response(f, 50.0, dt))) <= -20.0
    poles = np.roots([1.0, *f.a])
    assert np.all(np.abs(poles) < 1.0) and np.all(np.abs(poles.imag) < 1e-12)  # stable and real, as Q's


def test_the_filter_passes_a_constant_and_follows_the_continuous_step_response():
    dt = 0.004
    assert _Biquad(dt).step((0.3, 0.0, -2.0)) == pytest.approx((0.3, 0.0, -2.0))  # starts at rest at its input
    f = _Biquad(dt)
    f.step((0.0, 0.0, 0.0))
    y = np.array([f.step((1.0, 0.0, 0.0))[0] for _ in range(7500)])
    # continuous step response of Q (poles -0.1690, -29.83, by the residues), which Tustin's
    # trapezoid follows as the mean of two successive samples
    p1, p2 = np.roots([1.0, Q_TAU_1, Q_TAU_2])
    r1 = (Q_TAU_1 * p1 + Q_TAU_2) / (p1 * (p1 - p2))
    r2 = (Q_TAU_1 * p2 + Q_TAU_2) / (p2 * (p2 - p1))

    def step_response(t):
        return 1.0 + r1 * np.exp(p1 * t) + r2 * np.exp(p2 * t)

    t = dt * np.arange(1, len(y) + 1)
    assert np.abs(y - 0.5 * (step_response(t) + step_response(t - dt))).max() < 0.005
    assert y[-1] == pytest.approx(1.0, abs=1e-3)
