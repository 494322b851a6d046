"""One conformance test for every companion controller (uniform interface, basic physics)."""

import math

import numpy as np
import pytest

from flightstack.control.base import GRAVITY_M_S2, Reference, VehicleParameters
from flightstack.control.fixed_time_smc import FixedTimeGains, FixedTimeSmc
from flightstack.control.hierarchical import FeedForwardPd, HierarchicalGains, SlidingModeGains
from flightstack.control.position_pid import PidGains, PositionPid
from flightstack.control.thrust_vector import attitude_thrust
from flightstack.estimation.eskf import StateEstimate
from flightstack.geometry import rotation

VEHICLE = VehicleParameters(mass_kg=1.0, thrust_max_n=18.0, hover_thrust=9.80665 / 18.0)
CONTROLLERS = {"position_pid": lambda: PositionPid(PidGains(), VEHICLE),
               "fixed_time_smc": lambda: FixedTimeSmc(FixedTimeGains(), VEHICLE),
               "hierarchical": lambda: FeedForwardPd(HierarchicalGains(), VEHICLE),
               "sliding_mode": lambda: FeedForwardPd(SlidingModeGains(), VEHICLE)}
INTEGRATING = ("position_pid", "fixed_time_smc")  # they learn an unknown load; the others feed it forward


def estimate(t, p, v, q=(1.0, 0.0, 0.0, 0.0)):
    z = np.zeros(3)
    return StateEstimate(t, np.asarray(p, float), np.asarray(v, float), np.asarray(q, float), z, z, z, np.eye(15))


def hold(p, yaw=0.3):
    return Reference(np.asarray(p, float), np.zeros(3), np.zeros(3), yaw)


@pytest.fixture(params=sorted(CONTROLLERS))
def controller(request):
    return CONTROLLERS[request.param]()


@pytest.fixture(params=INTEGRATING)
def integrating_controller(request):
    return CONTROLLERS[request.param]()


def test_at_the_reference_thrust_is_weight_and_attitude_level(controller):
    sp = controller.update(0.0, estimate(0.0, [1, 2, 3], [0, 0, 0]), hold([1, 2, 3], yaw=0.3))
    assert sp.thrust * VEHICLE.thrust_max_n == pytest.approx(VEHICLE.mass_kg * GRAVITY_M_S2)
    R = rotation(sp.q_enu_flu)
    assert R[:, 2] == pytest.approx([0, 0, 1])
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.3)


def test_converges_on_the_nominal_double_integrator(controller):
    """Ideal attitude tracking: m r'' = f R e3 - m g e3."""
    dt, p, v = 0.004, np.array([0.0, 0.0, 1.0]), np.zeros(3)
    target = np.array([2.0, -1.0, 2.5])
    for k in range(int(20.0 / dt)):  # paper 001's K_p = 1 N/m: ~1 rad/s
        sp = controller.update(k * dt, estimate(k * dt, p, v), hold(target))
        f = sp.thrust * VEHICLE.thrust_max_n
        a = f * rotation(sp.q_enu_flu)[:, 2] / VEHICLE.mass_kg - [0.0, 0.0, GRAVITY_M_S2]
        v = v + a * dt
        p = p + v * dt
    assert p == pytest.approx(target, abs=0.02)
    assert np.linalg.norm(v) < 0.02


def test_reset_forgets_the_past(controller):
    fresh = controller.update(0.0, estimate(0.0, [0, 0, 1], [0, 0, 0]), hold([1, 0, 1]))
    for k in range(100):
        controller.update(k * 0.004, estimate(k * 0.004, [0, 0, 1], [0, 0, 0]), hold([1, 0, 1]))
    controller.reset()
    again = controller.update(0.0, estimate(0.0, [0, 0, 1], [0, 0, 0]), hold([1, 0, 1]))
    assert again.thrust == pytest.approx(fresh.thrust) and again.q_enu_flu == pytest.approx(fresh.q_enu_flu)


def test_eq20_reproduces_the_force_vector():
    """f_d R(phi_d, theta_d, psi_d) e3 = u for any u with u_z > 0 (paper 000 eq. 20)."""
    rng = np.random.default_rng(4)
    for _ in range(200):
        u = rng.uniform([-5, -5, 1], [5, 5, 20])
        psi = rng.uniform(-math.pi, math.pi)
        sp = attitude_thrust(u, psi, VEHICLE)
        R = rotation(sp.q_enu_flu)
        assert sp.thrust * VEHICLE.thrust_max_n * R[:, 2] == pytest.approx(u, rel=1e-9, abs=1e-9)
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(psi)


def fly_with_load(controller, load_n, seconds, p0=(0.0, 0.0, 1.0), target=(0.0, 0.0, 1.0), thrust_cap=1.0):
    """The double integrator with a constant pull (load_n [N] down, or a vector: a share of a
    hanging payload on a slanted cable) and the rotors' limit: returns the positions, and the
    commanded thrusts [N]."""
    pull = np.array([0.0, 0.0, -load_n]) if np.isscalar(load_n) else np.asarray(load_n, float)
    dt, p, v = 0.004, np.array(p0, float), np.zeros(3)
    ps, fs = [], []
    for k in range(int(seconds / dt)):
        sp = controller.update(k * dt, estimate(k * dt, p, v), hold(target))
        f_cmd = sp.thrust * VEHICLE.thrust_max_n
        f = min(f_cmd, thrust_cap * VEHICLE.thrust_max_n)
        a = (f * rotation(sp.q_enu_flu)[:, 2] + pull) / VEHICLE.mass_kg - [0.0, 0.0, GRAVITY_M_S2]
        v = v + a * dt
        p = p + v * dt
        ps.append(p.copy())
        fs.append(f_cmd)
    return np.array(ps), np.array(fs)


def test_bumpless_hand_over_under_a_load(integrating_controller):
    """Taking over a vehicle that carries 2.5 N of payload on a cable 30 deg from vertical:
    started with the thrust vector it flies with, the controller holds it within 1 mm; started
    with the thrust's magnitude only (the horizontal pull left for the integral), or without,
    it is first pulled away by more than 5 mm (the fixed-time loop's stiff fractional powers:
    6 mm; the PID: 30 cm)."""
    controller = integrating_controller
    pull = 2.5 * np.array([-math.sin(math.radians(30.0)), 0.0, -math.cos(math.radians(30.0))])
    thrust = VEHICLE.mass_kg * GRAVITY_M_S2 * np.array([0.0, 0.0, 1.0]) - pull
    for start, bound in ((thrust, (0.0, 0.001)), (np.linalg.norm(thrust) * np.array([0.0, 0.0, 1.0]), (0.005, np.inf)),
                         (None, (0.005, np.inf))):
        controller.reset(start)
        ps, fs = fly_with_load(controller, pull, 3.0)
        if start is thrust:
            assert fs[0] == pytest.approx(np.linalg.norm(thrust))
        assert bound[0] <= np.linalg.norm(ps - [0.0, 0.0, 1.0], axis=1).max() < bound[1]


def test_no_windup_while_the_rotors_saturate(integrating_controller):
    """A 10 m climb step, the rotors limited to VEH_THR_MAX: it settles without a large overshoot
    (an integral that ran on while the command was out of reach would throw it far past)."""
    ps, fs = fly_with_load(integrating_controller, 0.0, 12.0, target=(0.0, 0.0, 11.0))
    assert fs.max() > VEHICLE.thrust_max_n  # the step does saturate
    assert ps[-1, 2] == pytest.approx(11.0, abs=0.05)
    assert ps[:, 2].max() < 11.0 + 1.0


def test_paper001_loops_feed_forward_the_payload_weight():
    """Hierarchical and sliding mode hold vehicle and payload: at the reference, thrust =
    (M + m) g, with the payload's weight pulling on the vehicle: no offset."""
    for make in (lambda: FeedForwardPd(HierarchicalGains(), VEHICLE, payload_mass_kg=0.075),
                 lambda: FeedForwardPd(SlidingModeGains(), VEHICLE, payload_mass_kg=0.075)):
        sp = make().update(0.0, estimate(0.0, [1, 2, 3], [0, 0, 0]), hold([1, 2, 3]))
        assert sp.thrust * VEHICLE.thrust_max_n == pytest.approx(1.075 * GRAVITY_M_S2)
        ps, _ = fly_with_load(make(), 0.075 * GRAVITY_M_S2, 5.0)
        assert np.abs(ps[:, 2] - 1.0).max() < 1e-9
