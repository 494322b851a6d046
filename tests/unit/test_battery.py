"""The battery model: the compiled fleet step is the Python reference bit for bit, and its
currents are the ones the model describes (hover draws the hover current)."""

import numpy as np
import pytest

from sitl.dynamics.battery import (AVIONICS_CURRENT_A, CELL_FULL_V, BatteryState, battery_fleet, battery_step,
                                   esc_currents_a)

DT = 0.004


def test_the_fleet_kernel_is_the_python_step_bit_for_bit():
    rng = np.random.default_rng(7)
    n = 64
    W = rng.uniform(0.0, 1500.0, (n, 4))
    hover = rng.uniform(300.0, 900.0, n)
    hover_i = rng.uniform(0.1, 50.0, n)
    cells = rng.integers(1, 15, n)
    capacity = rng.uniform(100.0, 20000.0, n)
    drain = np.where(rng.random(n) < 0.3, rng.uniform(0.0, 100.0, n), 0.0)
    states = [BatteryState(rng.uniform(0.0, c), 1.0, 15.0, 0.5) for c in capacity]
    battery = np.array([[s.consumed_mah, s.current_a, s.voltage_v, s.remaining] for s in states])
    esc = np.zeros((n, 4))
    battery_fleet(W, hover, np.array([h**3 for h in hover.tolist()]), hover_i, cells, capacity, DT, drain, battery, esc)
    for i in range(n):
        ref = battery_step(states[i], W[i].tolist(), float(hover[i]), float(hover_i[i]), int(cells[i]),
                           float(capacity[i]), DT, float(drain[i]))
        assert tuple(battery[i].tolist()) == (ref.consumed_mah, ref.current_a, ref.voltage_v, ref.remaining)
        assert tuple(esc[i].tolist()) == esc_currents_a(W[i].tolist(), float(hover[i]), float(hover_i[i]))


def test_hover_draws_the_hover_current_and_the_charge_is_its_integral():
    hover, hover_i, cells, capacity = 600.0, 10.0, 4, 5000.0
    s = BatteryState(voltage_v=cells * CELL_FULL_V)
    for _ in range(2500):  # 10 s
        s = battery_step(s, (hover,) * 4, hover, hover_i, cells, capacity, DT)
    current = AVIONICS_CURRENT_A + hover_i
    assert s.current_a == pytest.approx(current, rel=1e-12)
    assert s.consumed_mah == pytest.approx(current * 10.0 / 3.6, rel=1e-9)
    assert s.remaining == pytest.approx(1.0 - s.consumed_mah / capacity, rel=1e-12)
    assert sum(esc_currents_a((hover,) * 4, hover, hover_i)) == pytest.approx(hover_i, rel=1e-12)
