"""Paper 003's Q(s) (eq. 18) as discretised here: the design requirements ERRATA says eq. 31 misses."""

import numpy as np
import pytest

from flightstack.control.lowpass import SecondOrderLowPass, frequency_response, tustin_coefficients


@pytest.mark.parametrize("dt", [0.01, 0.004, 0.001])
def test_unit_dc_gain_and_20_db_at_50_hz(dt):
    b, a = tustin_coefficients(30.0, 5.0, dt)
    assert b.sum() / a.sum() == pytest.approx(1.0, abs=1e-9)
    assert 20 * np.log10(abs(frequency_response(b, a, 50.0, dt))) <= -20.0
    poles = np.roots(a)
    assert np.all(np.abs(poles) < 1.0) and np.all(np.abs(poles.imag) < 1e-12)  # stable and real, as Q's


def test_the_filter_passes_a_constant_and_follows_the_continuous_step_response():
    dt = 0.01
    f = SecondOrderLowPass(30.0, 5.0, dt, channels=1)
    assert f.step(np.array([0.3]))[0] == pytest.approx(0.3)  # starts at rest at its first input
    f = SecondOrderLowPass(30.0, 5.0, dt, channels=1)
    f.step(np.array([0.0]))
    y = np.array([f.step(np.array([1.0]))[0] for _ in range(3000)])
    # continuous step response of Q (poles -0.1690, -29.83, by the residues), which Tustin's
    # trapezoid follows as the mean of two successive samples
    p1, p2 = np.roots([1.0, 30.0, 5.0])
    r1 = (30.0 * p1 + 5.0) / (p1 * (p1 - p2))
    r2 = (30.0 * p2 + 5.0) / (p2 * (p2 - p1))

    def step_response(t):
        return 1.0 + r1 * np.exp(p1 * t) + r2 * np.exp(p2 * t)

    t = dt * np.arange(1, 3001)
    assert np.abs(y - 0.5 * (step_response(t) + step_response(t - dt))).max() < 0.005
    assert y[-1] == pytest.approx(1.0, abs=1e-3)

