"""Vehicle faults in the SITL without MAVLink (docs/faults.md, "Vehicle faults"): PX4's failure
detector and battery failsafe in the emulated autopilot, the Dryden gusts, the wind's push."""

import math

import numpy as np
import pytest

from sitl.autopilot import modes
from sitl.autopilot.autopilot import BATTERY_CRITICAL, BATTERY_EMERGENCY, BATTERY_LOW, TEMPORARILY_REJECTED
from sitl.dynamics import quadrotor as quad
from sitl.environment import DrydenGusts
from sitl.runtime.setup import FaultSetup, WindSetup
from tests.unit.test_autopilot import Harness, TICK_S
from sitl.runtime.simulation import Simulation
from sitl.runtime.setup import PERFECT_SENSORS, VehicleSetup
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model


@pytest.fixture
def quad_model(configs_dir):
    return load_vehicle_model(configs_dir / "vehicles" / "paper000_quad.toml")


def _with(h: Harness, **kwargs) -> Harness:
    """The harness's vehicle in a simulation with faults or wind."""
    h.sim = Simulation([VehicleSetup(h.model, (0.0, 0.0, 0.0))], [h.ap], 1000, 4, PERFECT_SENSORS, seed=3, **kwargs)
    return h


def _texts(h: Harness) -> list[str]:
    return [text for _, text in h.ap.messages]


def test_a_stopped_motor_is_detected_and_com_act_fail_act_lands(quad_model):
    h = _with(Harness(quad_model, COM_ACT_FAIL_ACT=2), faults=(FaultSetup("motor", 0, 12_000_000, 0, 2, 0.0),))
    h.fly_to_hover()
    assert h.t < 12.0 and not h.ap.motor_failed
    h.run(15.0 - h.t, until=lambda: bool(h.ap.motor_failed))
    # FD_ACT_MOT_TOUT (100 ms) after the rotor has slowed (its 20 ms time constant)
    assert h.ap.motor_failed == (2,) and 12.1 <= h.t <= 12.1 + quad_model.motor_time_constant_s + 2 * TICK_S
    assert "Motor failure detected: motor 3" in _texts(h) and "Failsafe activated: motor failure, action: Land" in _texts(h)
    assert h.ap.mode == modes.AUTO_LAND


def test_a_healthy_flight_raises_no_motor_failure(quad_model):
    """Takeoff, hover, a 4 m reposition at full tilt: every motor's current stays above the line."""
    h = Harness(quad_model)
    h.fly_to_hover()
    h.ap.reposition((4.0, 0.0, None), None, None)
    h.run(6.0)
    assert not h.ap.motor_failed and not any("Motor failure" in t for t in _texts(h))


def test_the_battery_failsafe_returns_at_critical_and_lands_at_emergency(quad_model):
    """COM_LOW_BAT_ACT = 3 (PX4 SIH's): a warning at 15 %, Return at 7 %, Land at 5 %; no arming after."""
    h = _with(Harness(quad_model), faults=(FaultSetup("battery", 0, 4_000_000, 0, drain_a=1000.0),))
    h.fly_to_hover()
    levels = {}
    while h.t < 40.0 and h.ap.battery_level < BATTERY_EMERGENCY:
        h.run(TICK_S)
        levels.setdefault(h.ap.battery_level, (h.sim.batteries[0].remaining, h.ap.mode))
    assert levels[BATTERY_LOW][0] == pytest.approx(0.15, abs=0.005)
    assert levels[BATTERY_CRITICAL] == (pytest.approx(0.07, abs=0.005), modes.AUTO_RTL)
    assert levels[BATTERY_EMERGENCY] == (pytest.approx(0.05, abs=0.005), modes.AUTO_LAND)
    texts = _texts(h)
    assert texts.index("Low battery level!") < texts.index("Failsafe activated: critical battery, action: Return") \
        < texts.index("Failsafe activated: emergency battery, action: Land")
    h.run(20.0, until=lambda: not h.ap.armed)
    assert not h.ap.armed and h.ap.arm().result == TEMPORARILY_REJECTED


def test_dryden_gusts_have_their_sigma_and_correlation_time():
    dt, L, V = 0.004, 23.0, 5.0
    g = DrydenGusts((V, 0.0, 0.0), 1.0, 0.5, L, 3.0, dt, np.random.default_rng(7))
    Phi_u = g.filters[0][0]
    assert Phi_u[0, 0] == pytest.approx(math.exp(-dt * V / L), rel=1e-12)  # the u filter's pole, exactly
    w = np.array([g.step() for _ in range(400_000)]) - (V, 0.0, 0.0)  # 1600 s: 350 correlation times of u
    assert w.std(axis=0) == pytest.approx((1.0, 1.0, 0.5), rel=0.08)
    again = DrydenGusts((V, 0.0, 0.0), 1.0, 0.5, L, 3.0, dt, np.random.default_rng(7))
    assert np.array_equal(again.step(), w[0] + (V, 0.0, 0.0))  # the same seed, the same gusts


def test_a_steady_wind_leans_a_hovering_vehicle_into_it(quad_model):
    """The drag on the air-relative velocity: holding still in a 5 m/s north wind takes a tilt
    whose tangent is D_x w / (m g), nose down into the wind."""
    wind = WindSetup(mean_ned_m_s=(5.0, 0.0, 0.0))
    h = _with(Harness(quad_model), wind=wind)
    h.fly_to_hover()
    h.run(8.0)
    R = quad.rotation_matrix(h.sim.X[0, quad.QUAT])
    tilt_north = math.atan2(-R[0, 2], R[2, 2])  # the thrust axis (-z body) leaning north...
    drag_n = quad_model.linear_drag_n_s_m[0] * 5.0
    assert -tilt_north == pytest.approx(math.atan(drag_n / (quad_model.mass_kg * GRAVITY_M_S2)), rel=0.1)
    assert np.linalg.norm(h.pos[:2]) < 0.05  # ... and the position held


def test_a_gnss_outage_dead_reckons_then_descends_where_position_is_needed(quad_model):
    """Holding in AUTO.LOITER, the fix goes at t = 12 s: the estimate drifts from truth; after
    EKF2_NOAID_TOUT (5 s) the local position is invalid and PX4's Descend lands the vehicle."""
    h = _with(Harness(quad_model), faults=(FaultSetup("gnss", 0, 12_000_000, 0),))
    h.fly_to_hover()
    drift = []
    while h.t < 16.5:
        h.run(0.5)
        est, truth = h.sim.estimates[0].position_ned_m, h.sim.truth(0).position_ned_m
        drift.append(math.dist(est[:2], truth[:2]))
    assert h.ap.mode == modes.AUTO_LOITER and h.ap.position_valid and not h.ap.gnss_fix
    assert drift[-1] > 0.05 and drift[-1] > drift[len(drift) // 2]  # dead reckoning: the error grows
    h.run(0.6)
    assert not h.ap.position_valid and h.ap.mode == modes.AUTO_LAND
    assert "Failsafe activated: no local position, action: Descend" in _texts(h)
    h.run(15.0, until=lambda: not h.ap.armed)
    assert not h.ap.armed and h.sim.truth(0).position_ned_m[2] > -0.05  # on the ground


def test_offboard_attitude_flies_on_through_a_gnss_outage(quad_model):
    """A companion flying attitude setpoints needs no local position (PX4's mode requirements):
    no failsafe, and with the fix back the estimate is truth's again."""
    from sitl.autopilot.inputs import OffboardAttitude

    h = _with(Harness(quad_model), faults=(FaultSetup("gnss", 0, 12_000_000, 19_000_000),))
    h.fly_to_hover()
    hover = OffboardAttitude((1.0, 0.0, 0.0, 0.0), (None, None, None), h.ap._pos_g.hover_thrust)
    h.run(0.2, setpoint=hover)
    assert h.ap.set_mode(modes.OFFBOARD).result == 0
    h.run(19.5 - h.t, setpoint=hover)
    assert h.ap.mode == modes.OFFBOARD and h.ap.gnss_fix and h.ap.position_valid
    assert not any("no local position" in t for t in _texts(h))
    est, truth = h.sim.estimates[0].position_ned_m, h.sim.truth(0).position_ned_m
    assert math.dist(est, truth) < 0.05
