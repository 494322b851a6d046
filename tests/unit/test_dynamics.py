"""Invariants of the quadrotor truth dynamics (sitl.dynamics.quadrotor)."""


import numpy as np
import pytest

from sitl.dynamics import quadrotor as quad
from sitl.vehicle_model import load_vehicle_model

DT = 0.001
ZERO3 = np.zeros(3)


@pytest.fixture
def model(configs_dir):
    return load_vehicle_model(configs_dir / "vehicles" / "paper000_quad.toml")


def run(x, w_cmd, p, seconds, f_ext=ZERO3):
    X, W = x[None, :].copy(), np.asarray(w_cmd, float)[None, :]
    quad.step_fleet(X, W, p[None, :], f_ext[None, :], ZERO3[None, :], DT, int(round(seconds / DT)))
    return X[0]


def test_hover_at_hover_rotor_speed_holds_altitude(model):
    p = quad.pack_params(model)
    x = quad.initial_state((1.0, 2.0, -5.0), yaw_rad=0.7)
    w_h = model.hover_rotor_speed_rad_s
    x[13:17] = w_h
    x = run(x, [w_h] * 4, p, 10.0)
    assert x[0:3] == pytest.approx([1.0, 2.0, -5.0], abs=1e-9)
    assert np.abs(x[3:6]).max() < 1e-9
    assert np.abs(x[10:13]).max() < 1e-12


def test_free_fall_matches_g(model):
    no_drag = model.model_copy(update={"linear_drag_n_s_m": (0.0, 0.0, 0.0), "angular_drag_n_m_s": 0.0})
    p = quad.pack_params(no_drag)
    x = run(quad.initial_state((0.0, 0.0, -1000.0)), [0.0] * 4, p, 5.0)
    g = p[quad.P_G]
    assert x[2] == pytest.approx(-1000.0 + 0.5 * g * 25.0, abs=1e-8)
    assert x[5] == pytest.approx(g * 5.0, abs=1e-9)
    assert x[0] == 0.0 and x[1] == 0.0


def test_torque_free_rotation_conserves_angular_momentum_and_energy(model):
    body = model.model_copy(
        update={"inertia_kg_m2": (0.002, 0.004, 0.005), "linear_drag_n_s_m": (0.0, 0.0, 0.0), "angular_drag_n_m_s": 0.0}
    )
    p = quad.pack_params(body)
    I = np.diag(body.inertia_kg_m2)
    x = quad.initial_state((0.0, 0.0, -1e4))
    x[10:13] = [2.0, 0.3, -1.5]  # near the unstable intermediate axis: a hard case

    def momentum(x):
        return quad.rotation_matrix(x[6:10]) @ I @ x[10:13]

    def energy(x):
        return 0.5 * x[10:13] @ I @ x[10:13]

    L0, E0 = momentum(x), energy(x)
    for _ in range(10):
        x = run(x, [0.0] * 4, p, 1.0)
        assert np.linalg.norm(momentum(x) - L0) < 1e-8 * np.linalg.norm(L0)
        assert abs(energy(x) - E0) < 1e-8 * E0
        assert abs(np.linalg.norm(x[6:10]) - 1.0) < 1e-14
    # it really tumbled: the body rates changed a lot
    assert np.linalg.norm(x[10:13] - [2.0, 0.3, -1.5]) > 0.5


def test_quaternion_stays_unit_under_random_commands(model):
    rng = np.random.default_rng(3)
    p = quad.pack_params(model)
    x = quad.initial_state((0.0, 0.0, -500.0))
    for _ in range(200):
        x = run(x, rng.uniform(0.0, model.rotor_speed_max_rad_s, 4), p, 0.05)
        assert abs(np.linalg.norm(x[6:10]) - 1.0) < 1e-14


def test_mixer_signs_follow_the_plus_layout(model):
    """Rotor 1 (left) rolls right-wing-down, rotor 2 (front) pitches nose-up, CCW rotors 1, 3 yaw right."""
    p = quad.pack_params(model)
    w = 500.0
    T, tx, ty, tz = quad.rotor_wrench(np.array([w, 0.0, 0.0, 0.0]), p)
    assert T == pytest.approx(model.thrust_coef_n_s2 * w * w)
    assert tx == pytest.approx(model.arm_length_m * T) and ty == 0.0
    assert tz == pytest.approx(model.torque_coef_n_m_s2 * w * w)
    T, tx, ty, tz = quad.rotor_wrench(np.array([0.0, w, 0.0, 0.0]), p)
    assert tx == 0.0 and ty == pytest.approx(model.arm_length_m * T) and tz < 0.0
    T, tx, ty, tz = quad.rotor_wrench(np.array([0.0, 0.0, w, w]), p)
    assert tx < 0.0 and ty < 0.0 and tz == pytest.approx(0.0, abs=1e-15)


def test_same_inputs_same_trajectory_bit_for_bit(model):
    p = quad.pack_params(model)

    def trajectory(seed):
        rng = np.random.default_rng(seed)
        x = quad.initial_state()
        out = []
        for _ in range(300):
            x = run(x, rng.uniform(600.0, 900.0, 4), p, 0.01)
            out.append(x.copy())
        return np.array(out)

    a, b = trajectory(11), trajectory(11)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, trajectory(12))


def test_rests_on_the_ground_without_sinking(model):
    p = quad.pack_params(model)
    x = quad.initial_state()
    w_idle = model.rotor_speed_min_rad_s
    for _ in range(100):
        x = run(x, [w_idle] * 4, p, 0.01)
        assert x[2] == 0.0 and np.all(x[3:6] == 0.0) and np.all(x[10:13] == 0.0)


def test_drop_lands_without_bounce_then_takes_off_cleanly(model):
    p = quad.pack_params(model)
    x = quad.initial_state((0.0, 0.0, -0.5))
    touched = False
    for _ in range(1000):
        x = run(x, [0.0] * 4, p, 0.001)
        assert x[2] <= 0.0
        touched = touched or x[2] == 0.0
        if touched:
            assert x[2] == 0.0 and x[5] == 0.0
    assert touched
    # thrust just above weight: leaves the ground and climbs
    w_up = 1.05 * model.hover_rotor_speed_rad_s
    x[13:17] = w_up
    x = run(x, [w_up] * 4, p, 1.0)
    assert x[2] < -0.2 and x[5] < 0.0


def test_external_force_adds_to_weight_on_ground_and_in_air(model):
    """An external downward pull (a cable) keeps a vehicle at hover thrust on the ground."""
    p = quad.pack_params(model)
    x = quad.initial_state()
    w_h = model.hover_rotor_speed_rad_s
    x[13:17] = w_h * 1.02
    pull = np.array([0.0, 0.0, 2.0])  # N, downwards
    x = run(x, [w_h * 1.02] * 4, p, 1.0, f_ext=pull)
    assert x[2] == 0.0
    x = run(x, [w_h * 1.02] * 4, p, 1.0)
    assert x[2] < 0.0
