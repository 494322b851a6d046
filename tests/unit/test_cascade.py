"""The compiled fleet cascade (`sitl.autopilot.cascade`): the compiled kernel against itself
interpreted, rows independent of the fleet they are batched in, and hover thrust = weight."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.autopilot import cascade as C
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.params import Parameters, default_specs
from sitl.autopilot.position_control import PositionSetpoint
from sitl.autopilot.inputs import Estimate
from sitl.scenario import default_scenario

MODEL = default_scenario().vehicles[0].model


def autopilot() -> Autopilot:
    ap = Autopilot(Parameters(default_specs(MODEL, 1)), 0.004, 0.0)
    ap._rebuild_gains()
    return ap


AP = autopilot()
GAINS = AP.cascade.bank.gains[0].copy()
POSITION_GAINS = np.array(AP._pos_g.packed)


def random_fleet(seed: int, n: int) -> C.CascadeBank:
    """n rows of random stages, laws, estimates, setpoints and loop states (some just reset)."""
    rng = np.random.default_rng(seed)
    bank = C.CascadeBank(n)
    bank.stage[:] = rng.integers(0, 4, n)
    bank.px4_law[:] = rng.random(n) < 0.7
    for k in range(n):
        x = bank.inputs[k]
        x[C.IN_POS:C.IN_POS + 3] = rng.normal(0.0, 5.0, 3)
        x[C.IN_VEL:C.IN_VEL + 3] = rng.normal(0.0, 2.0, 3)
        q = rng.normal(0.0, 1.0, 4) * [4.0, 1.0, 1.0, 1.0]
        x[C.IN_Q:C.IN_Q + 4] = q / np.linalg.norm(q)
        x[C.IN_RATES:C.IN_RATES + 3] = rng.normal(0.0, 1.0, 3)
        p_sp = rng.normal(0.0, 5.0, 3)
        p_sp[rng.random(3) < 0.3] = math.nan  # axes not held
        x[C.IN_P_SP:C.IN_P_SP + 3] = p_sp
        x[C.IN_V_FF:C.IN_V_FF + 3] = rng.normal(0.0, 1.0, 3)
        x[C.IN_A_FF:C.IN_A_FF + 3] = rng.normal(0.0, 1.0, 3)
        x[C.IN_YAW], x[C.IN_YAWSPEED] = rng.uniform(-math.pi, math.pi), rng.normal(0.0, 0.5)
        q_sp = rng.normal(0.0, 1.0, 4) * [4.0, 1.0, 1.0, 1.0]
        x[C.IN_Q_SP:C.IN_Q_SP + 4] = q_sp / np.linalg.norm(q_sp)
        x[C.IN_RATES_SP:C.IN_RATES_SP + 3] = rng.normal(0.0, 1.0, 3)
        x[C.IN_THRUST], x[C.IN_INTEGRATE] = rng.uniform(0.0, 1.0), float(rng.random() < 0.8)
        x[C.IN_PG:] = POSITION_GAINS * rng.uniform(0.5, 1.5, POSITION_GAINS.size)
        x[C.IN_PG + 19] = float(rng.random() < 0.3)  # decoupled tilt (the takeoff ramp)
        bank.gains[k] = GAINS
        s = bank.state[k]
        s[:] = rng.normal(0.0, 0.5, C.N_S)
        s[C.S_LIMITED:] = rng.random(3) < 0.2
        if rng.random() < 0.3:
            bank.row(k).reset_position()
        if rng.random() < 0.3:
            bank.row(k).reset_rates()
    return bank


def copy(bank: C.CascadeBank) -> C.CascadeBank:
    other = C.CascadeBank(len(bank.stage))
    for name in ("stage", "px4_law", "inputs", "gains", "state", "outputs"):
        getattr(other, name)[:] = getattr(bank, name)
    return other


def run_interpreted(bank: C.CascadeBank) -> None:
    C.cascade_fleet.py_func(bank.stage, bank.px4_law, bank.inputs, bank.gains, bank.state, bank.outputs)


def assert_same(a: C.CascadeBank, b: C.CascadeBank) -> None:
    for name in ("stage", "outputs", "state"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12, err_msg=name)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_the_compiled_kernel_computes_what_it_does_interpreted(seed, n):
    compiled = random_fleet(seed, n)
    interpreted = copy(compiled)
    compiled.run()
    run_interpreted(interpreted)
    assert_same(compiled, interpreted)
    assert (compiled.stage == C.IDLE).all()


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_a_row_gets_the_same_in_a_fleet_as_alone(seed, n):
    fleet = random_fleet(seed, n)
    alone = [copy(fleet) for _ in range(n)]
    for k, bank in enumerate(alone):
        bank.stage[np.arange(n) != k] = C.IDLE
        bank.run()
    fleet.run()
    for k, bank in enumerate(alone):
        np.testing.assert_array_equal(fleet.outputs[k], bank.outputs[k])
        np.testing.assert_array_equal(fleet.state[k], bank.state[k])


def test_hovering_at_the_setpoint_asks_for_the_hover_thrust_level_and_still():
    """At rest on its setpoint, level and still: the hover thrust (MPC_THR_HOVER), no rates,
    and four equal rotor speeds whose thrust is that share of VEH_THR_MAX."""
    ap = autopilot()
    est = Estimate(0, (1.0, -2.0, -3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    ap.cascade.position(est, PositionSetpoint((1.0, -2.0, -3.0), None, None, 0.0), ap._pos_g, True, True)
    for _ in range(3):  # the D term's first period and the next
        ap.cascade.bank.run()
        q_sp, thrust, rates_sp, w = ap.cascade.result()
        ap.cascade.bank.stage[0] = C.POSITION
    P = ap.params
    assert math.isclose(thrust, P["MPC_THR_HOVER"], rel_tol=1e-12)
    np.testing.assert_allclose(q_sp, (1.0, 0.0, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(rates_sp, (0.0, 0.0, 0.0), atol=1e-12)
    assert max(w) - min(w) < 1e-9
    assert math.isclose(4 * P["VEH_KF"] * w[0] ** 2, thrust * P["VEH_THR_MAX"], rel_tol=1e-12)


def test_a_vehicle_below_its_setpoint_climbs_and_one_beside_it_tilts_towards_it():
    ap = autopilot()
    below = Estimate(0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    ap.cascade.position(below, PositionSetpoint((0.0, 0.0, -3.0), None, None, 0.0), ap._pos_g, True, True)
    ap.cascade.bank.run()
    assert ap.cascade.result()[1] > ap.params["MPC_THR_HOVER"]
    ap.cascade.reset_position()
    south = Estimate(0, (-2.0, 0.0, -3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    ap.cascade.position(south, PositionSetpoint((0.0, 0.0, -3.0), None, None, 0.0), ap._pos_g, True, True)
    ap.cascade.bank.run()
    q_sp, _, rates_sp, _ = ap.cascade.result()
    # north is ahead: pitch nose down (negative pitch rate in FRD), thrust axis tilted north
    assert rates_sp[1] < 0.0
    body_z_north = 2.0 * (q_sp[1] * q_sp[3] + q_sp[0] * q_sp[2])  # R[0, 2]
    assert body_z_north < 0.0  # body z (down) leans south: thrust leans north
