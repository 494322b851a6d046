"""Paper 000's fixed-time sliding-mode position control (eq. 28-44) on the nominal double integrator."""

import math

import numpy as np
import pytest

from flightstack.control.base import Reference, VehicleParameters
from flightstack.control.fixed_time_smc import FixedTimeGains, FixedTimeSmc

DT = 0.004  # the companion's control period
GAINS = FixedTimeGains()


def fly(e0, disturbance, seconds=12.0, reference=None):
    """r'' = a_cmd + d(t) (the tension's pull, unknown to the controller), integrated at 1 kHz
    with the command held over each 4 ms period; returns times, |e|, |s|."""
    c = FixedTimeSmc(GAINS, VehicleParameters(1.0, 30.0, 0.33))
    ref = reference or (lambda t: Reference(np.zeros(3), np.zeros(3), np.zeros(3), 0.0))
    r, v = np.array(e0, float), np.zeros(3)
    out = []
    for k in range(int(seconds / DT)):
        t = k * DT
        rt = ref(t)
        a = c.acceleration(t, r, v, rt)
        for j in range(4):
            v = v + (a + disturbance(t + j * DT / 4)) * DT / 4
            r = r + v * DT / 4
        out.append((t, np.linalg.norm(r - rt.position_enu_m), np.linalg.norm(c.s)))
    return np.array(out)


def settling_time(t, x, tol):
    above = np.nonzero(x > tol)[0]
    if len(above) == 0:
        return 0.0
    assert above[-1] < len(x) - 1, "did not settle"
    return t[above[-1] + 1]


def test_section_4_1_gains_violate_eq39_and_errata_mu_meets_it():
    paper = FixedTimeGains(mu=1.0)
    assert not paper.meets_eq39(0.0) and paper.reaching_time_bound_s(0.0) == math.inf
    assert GAINS.meets_eq39(0.4) and not GAINS.meets_eq39(0.5)  # eta > 4 L
    assert GAINS.alpha2 == pytest.approx(2 / 3) and GAINS.beta2 == pytest.approx(6 / 5)  # eq. 31, §4.1


@pytest.mark.parametrize("d0", [0.0, 2.0, 8.0])
def test_the_sliding_variable_reaches_zero_within_the_eq40_bound(d0):
    """Disturbances d = -T q / m of several sizes, with |d'| <= L = 0.3 < eta / 4."""
    L = 0.3
    T_r = GAINS.reaching_time_bound_s(L)
    for e0 in ([0.5, -0.2, 0.1], [20.0, 5.0, -8.0]):
        out = fly(e0, lambda t: np.array([0.3 * math.sin(t), 0.0, -d0]), seconds=T_r + 2.0)
        assert settling_time(out[:, 0], out[:, 2], 1e-3) < T_r
        assert out[-1, 1] < 1e-3  # and on the surface the error converges (eq. 43)


def test_the_tracking_error_settles_in_a_time_bounded_whatever_the_initial_error():
    """Eq. 44's constants (k_v, eta_1, eta_2) are those of the paper's ref. [16], not given;
    what it states is checked: the settling time stays bounded as the initial error grows
    over six decades. Far from the origin the beta terms dominate, homogeneous of degree
    kappa = (beta1 - 1) / 2 > 0, so each further decade adds ~10^-kappa times the previous
    decade's time: the series converges (a linear law adds the same time per decade)."""
    times = [settling_time(*fly([e, -0.5 * e, 0.3 * e], lambda t: np.array([0.0, 0.0, -2.0]))[:, :2].T, 1e-3)
             for e in (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0)]
    per_decade = np.diff(times[3:])  # from 10 m on
    assert all(b < a for a, b in zip(per_decade, per_decade[1:]))
    r = 10 ** (-(GAINS.beta1 - 1) / 2)
    from_infinity = times[-1] + per_decade[-1] * r / (1 - r)
    assert from_infinity < 11.0


def test_tracks_a_moving_reference_without_its_acceleration_feed_forward():
    """ERRATA: no r_d'' feed-forward; the integral of eq. 29 absorbs it."""
    def ref(t):
        w = 0.8
        return Reference(np.array([2 * math.sin(w * t), 2 * math.cos(w * t) - 2, 0.0]),
                         np.array([2 * w * math.cos(w * t), -2 * w * math.sin(w * t), 0.0]),
                         np.array([-2 * w * w * math.sin(w * t), -2 * w * w * math.cos(w * t), 0.0]), 0.0)

    out = fly([0.0, 0.0, 0.0], lambda t: np.array([0.0, 0.0, -2.0]), seconds=20.0, reference=ref)
    assert out[out[:, 0] > 12.0, 1].max() < 0.01
