"""Control allocation inverts the paper 003 eq. 6 mixer and saturates with the stated priorities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.autopilot.allocation import AirframeModel, allocate
from sitl.dynamics import quadrotor as quad
from sitl.vehicle_model import load_vehicle_model


@pytest.fixture(scope="module")
def vehicle(configs_dir):
    model = load_vehicle_model(configs_dir / "vehicles" / "paper000_quad.toml")
    airframe = AirframeModel(
        model.thrust_coef_n_s2, model.torque_coef_n_m_s2, model.arm_length_m,
        model.rotor_speed_min_rad_s, model.rotor_speed_max_rad_s, model.max_thrust_n,
    )
    return model, airframe, quad.pack_params(model)


@settings(max_examples=200, deadline=None)
@given(
    thrust=st.floats(0.3, 0.7),
    tx=st.floats(-0.2, 0.2),
    ty=st.floats(-0.2, 0.2),
    tz=st.floats(-0.01, 0.01),
)
def test_unsaturated_allocation_reproduces_the_wrench(vehicle, thrust, tx, ty, tz):
    model, airframe, p = vehicle
    out = allocate(thrust, (tx, ty, tz), airframe)
    assert out.limited == (False, False, False)
    w = np.array(out.w_cmd)
    assert np.all(w > model.rotor_speed_min_rad_s) and np.all(w < model.rotor_speed_max_rad_s)
    T, *tau = quad.rotor_wrench(w, p)
    assert T == pytest.approx(thrust * model.max_thrust_n, rel=1e-9)
    assert tau == pytest.approx([tx, ty, tz], abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(thrust=st.floats(0.0, 1.0), tz=st.floats(-1.0, 1.0))
def test_yaw_never_raises_collective_thrust(vehicle, thrust, tz):
    model, airframe, p = vehicle
    w = np.array(allocate(thrust, (0.0, 0.0, tz), airframe).w_cmd)
    T = quad.rotor_wrench(w, p)[0]
    floor = 4 * model.thrust_coef_n_s2 * model.rotor_speed_min_rad_s**2
    assert T <= max(thrust * model.max_thrust_n, floor) + 1e-9


def test_roll_kept_at_zero_thrust_by_raising_collective(vehicle):
    model, airframe, p = vehicle
    out = allocate(0.0, (0.3, 0.0, 0.05), airframe)
    assert out.limited == (False, False, False)  # the raised collective left room for this yaw
    w = np.array(out.w_cmd)
    T, tx, ty, tz = quad.rotor_wrench(w, p)
    assert tx == pytest.approx(0.3, rel=1e-6)
    assert ty == pytest.approx(0.0, abs=1e-9)
    assert tz == pytest.approx(0.05, rel=1e-6)
    assert np.all(w >= model.rotor_speed_min_rad_s - 1e-9)


def test_saturation_is_reported_for_the_axes_cut(vehicle):
    model, airframe, p = vehicle
    out = allocate(0.5, (0.0, 0.0, 5.0), airframe)  # far more yaw than the rotors can give
    assert out.limited == (False, False, True)
    out = allocate(0.5, (50.0, 0.0, 0.0), airframe)  # far more roll than the rotors can give
    assert out.limited == (True, True, False)
