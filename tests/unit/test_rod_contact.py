"""MuJoCo's contact with friction, checked on the case with a known answer before paper 002
builds on it: a rod squeezed between two pads with normal force F_n stays while its load is
below 2 mu F_n and slips above, and the contact forces MuJoCo solves carry the load."""

from __future__ import annotations

import pytest

from sitl.dynamics.rod_contact import RodGrip, RodGripSettings

SETTLE_STEPS, HOLD_STEPS = 300, 1000  # 0.3 s to squeeze, 1 s loaded


def displacement_under(load_ratio: float, mu: float, grip_n: float) -> tuple[float, RodGrip]:
    grip = RodGrip(RodGripSettings(friction=mu))
    grip.step(grip_n, 0.0, SETTLE_STEPS)
    z0 = grip.rod_position_m[2]
    grip.step(grip_n, load_ratio * 2.0 * mu * grip_n, HOLD_STEPS)
    return z0 - grip.rod_position_m[2], grip


@pytest.mark.parametrize("mu, grip_n", [(0.5, 10.0), (0.3, 20.0), (0.8, 4.0)])
@pytest.mark.parametrize("load_ratio", [0.5, 0.9])
def test_a_load_below_twice_mu_times_the_grip_is_held(mu, grip_n, load_ratio):
    drop, grip = displacement_under(load_ratio, mu, grip_n)
    assert abs(drop) < 1e-3  # creep of the soft contact, not a slip
    # the pads' friction carries the load, and each pushes with the grip force
    f = grip.rod_contact_force_n()
    assert f[2] == pytest.approx(load_ratio * 2.0 * mu * grip_n, rel=0.02)
    assert abs(f[0]) < 0.02 * grip_n  # the two normal forces cancel


@pytest.mark.parametrize("mu, grip_n", [(0.5, 10.0), (0.3, 20.0), (0.8, 4.0)])
def test_a_load_above_twice_mu_times_the_grip_slips(mu, grip_n):
    drop, _ = displacement_under(1.1, mu, grip_n)
    # sliding friction is still 2 mu F_n: the rod accelerates at 0.1 x 2 mu F_n / m at least
    m = RodGripSettings().rod_mass_kg
    assert drop > 0.5 * 0.5 * (0.1 * 2.0 * mu * grip_n / m) * 1.0 ** 2


def test_no_grip_drops_the_rod():
    """Gravity is off (the load is applied explicitly): with no grip the load is a free fall."""
    grip = RodGrip()
    grip.step(0.0, 4.9, 1000)
    assert -grip.rod_position_m[2] == pytest.approx(0.5 * 4.9 / 0.5 * 1.0 ** 2, rel=0.02)  # free fall under the load
