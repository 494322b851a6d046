"""Invariants of the cable-suspended payload (sitl.dynamics.cables), Udwadia-Kalaba with Baumgarte."""

import math

import numpy as np
import pytest

from sitl.autopilot import modes
from sitl.autopilot.autopilot import Autopilot
from sitl.autopilot.inputs import OffboardPosition
from sitl.autopilot.params import Parameters, default_specs
from sitl.dynamics import cables
from sitl.dynamics import quadrotor as quad
from sitl.runtime.setup import PERFECT_SENSORS, CableSetup, PayloadSetup, SensorSettings, VehicleSetup
from sitl.runtime.simulation import Simulation
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model

G = GRAVITY_M_S2
DT = 1e-3


@pytest.fixture(scope="module")
def model(configs_dir):
    return load_vehicle_model(configs_dir / "vehicles" / "paper000_quad.toml")


class Free:
    """Vehicles and a payload as bare arrays, far from the ground, for kernel-level tests."""

    def __init__(self, model, vehicles, payload, lengths, m_p, gravity=G, drag=False, alpha=10.0, beta=10.0,
                 vehicle_mass=None):
        n = len(vehicles)
        P = quad.pack_params(model, gravity, ground_z_m=1e6)
        if not drag:
            P[quad.P_DRAG_X:quad.P_DRAG_Z + 1] = 0.0
            P[quad.P_DRAG_W] = 0.0
        if vehicle_mass is not None:
            P[quad.P_MASS] = vehicle_mass
        self.P = np.tile(P, (n, 1))
        self.X = np.array([quad.initial_state(v) for v in vehicles])
        self.W = np.zeros((n, 4))
        self.Xp = np.concatenate([payload, np.zeros(3)]).astype(float)
        self.Pp = cables.pack_payload_params(m_p, 0.0, 1e6, gravity, alpha, beta)
        self.cv = np.arange(n)
        self.cl = np.asarray(lengths, float)
        self.co = np.zeros((n, 3))
        d = np.linalg.norm(self.X[:, 0:3] - self.Xp[0:3], axis=1)
        self.taut = d >= self.cl - 1e-9
        self.on_ground = np.array([False])
        self.F = np.zeros((n, 3))
        self.T = np.zeros(n + 1)

    def step(self, n=1):
        cables.step_coupled(self.X, self.W, self.P, self.Xp, self.Pp, self.cv, self.cl, self.co, self.taut,
                            self.on_ground, self.F, DT, n, self.T)

    def lengths(self):
        return np.linalg.norm(self.X[:, 0:3] - self.Xp[0:3], axis=1)

    def momentum(self):
        return self.P[:, quad.P_MASS] @ self.X[:, 3:6] + self.Pp[cables.PP_MASS] * self.Xp[3:6]

    def energy(self):
        m = self.P[:, quad.P_MASS]
        mp = self.Pp[cables.PP_MASS]
        g = self.Pp[cables.PP_G]
        kin = 0.5 * np.sum(m * np.sum(self.X[:, 3:6] ** 2, axis=1)) + 0.5 * mp * self.Xp[3:6] @ self.Xp[3:6]
        pot = -g * (np.sum(m * self.X[:, 2]) + mp * self.Xp[2])  # NED: height is -z
        return kin + pot


def test_energy_is_conserved_with_taut_cables_and_no_input(model):
    """Rotors off, no drag, cables kept taut by rotation while everything falls.

    RK4's global error at h = 1 ms and rates of ~2 rad/s is of order (w h)^4 ~ 1e-11 per
    second relative, and the Baumgarte terms act on a drift of ~1e-12 m: 1e-8 is ample.
    """
    R1, R2 = 1.2, 0.9
    s = Free(model, [(R1, 0.0, -5000.0), (-R2, 0.0, -5000.0)], (0.0, 0.0, -5000.0), [R1, R2], 0.3)
    omega = 2.0  # spin about the vertical through the payload; unequal arms make the payload move
    s.X[0, 4], s.X[1, 4] = omega * R1, -omega * R2
    s.X[0, 5] = s.X[1, 5] = 0.3
    assert np.all(s.taut)
    E0 = s.energy()
    tension_min = np.inf
    for _ in range(100):
        s.step(100)
        tension_min = min(tension_min, s.T[:2].min())
        assert abs(s.energy() - E0) < 1e-8 * abs(E0)
    assert np.all(s.taut) and tension_min > 0.1
    assert np.abs(s.Xp[0:2]).max() > 0.05  # the payload did move


def test_two_cables_on_one_vehicle_with_offsets_conserve_energy(model):
    """A "V" of two cables from attach points 0.3 m fore and 0.1 m aft of one vehicle: the
    general (not one-cable-per-vehicle) solve, and the cables' torques on the vehicle. The
    payload hangs forward of the centre of mass and swings sideways, so the cables' pull
    turns the vehicle: rotational energy is part of the balance."""
    s = Free(model, [(0.0, 0.0, -5000.0)], (0.25, 0.0, -4999.0), [1.0], 0.3)
    s.cv, s.co = np.array([0, 0]), np.array([[0.3, 0.0, 0.0], [-0.1, 0.0, 0.0]])
    s.cl, s.taut, s.T = np.hypot(1.0, s.co[:, 0] - 0.25), np.array([True, True]), np.zeros(3)
    s.Xp[4] = 0.5  # across the plane of the V: consistent with the constraints (g' = 0)
    inertia = s.P[0, quad.P_IXX:quad.P_IZZ + 1]

    def energy():
        return s.energy() + 0.5 * s.X[0, 10:13] @ (inertia * s.X[0, 10:13])

    E0 = energy()
    for _ in range(50):
        s.step(100)
        assert abs(energy() - E0) < 1e-8 * abs(E0)
        attach = s.X[0, 0:3] + (quad.rotation_matrix(s.X[0, 6:10]) @ s.co.T).T
        assert np.linalg.norm(attach - s.Xp[0:3], axis=1) == pytest.approx(s.cl, abs=1e-9)
    assert s.taut.all() and np.abs(s.X[0, 10:13]).max() > 0.05  # the swing turned the vehicle


def test_slack_to_taut_conserves_momentum_and_tension_never_pulls_negative(model):
    """No gravity, rotors off: only the cables act, so total momentum must never change."""
    s = Free(model, [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0)], (0.5, 0.0, 0.3), [1.5, 1.6], 0.5, gravity=0.0)
    s.Xp[3:6] = (-2.0, 0.4, 1.0)  # flung away from both vehicles: both cables snap taut
    assert not s.taut.any()
    p0 = s.momentum()
    became_taut = []
    for k in range(3000):
        s.step()
        became_taut.append(s.taut.copy())
        assert np.allclose(s.momentum(), p0, atol=1e-12, rtol=0)
        assert s.T[:2].min() >= 0.0
        assert s.lengths().max() < max(s.cl) + 1e-9
    became_taut = np.array(became_taut)
    assert became_taut[:, 0].any() and became_taut[:, 1].any()


def test_a_payload_dropped_from_slack_cables_falls_freely_until_they_tighten(model):
    """A vehicle held by an external force (rotors off) and a payload 0.5 m short of the cable."""
    s = Free(model, [(0.0, 0.0, -100.0)], (0.0, 0.0, -99.0), [1.5], 0.4)
    s.F[0] = (0.0, 0.0, -s.P[0, quad.P_MASS] * G)  # holds the vehicle against gravity
    z0 = s.Xp[2]
    for k in range(1, 400):
        s.step()
        t = k * DT
        if s.taut[0]:
            break
        assert s.Xp[2] == pytest.approx(z0 + 0.5 * G * t * t, abs=1e-12)
        assert s.T[0] == 0.0
    assert s.taut[0] and t == pytest.approx(math.sqrt(2 * 0.5 / G), abs=2 * DT)
    s.step(50)
    assert s.T[0] > 0.0 and s.lengths()[0] == pytest.approx(1.5, abs=1e-6)


def paper001_swing(xi_ddot, m, l, theta0, dtheta0, dt):
    """Paper 001 eq. 1 (with ERRATA's V_c), z-up, integrated by RK4 with the vehicle
    acceleration held over each step: M_x xi'' + M_th th'' + V_c th' + G = 0."""
    def f(th, dth, a):
        sx, cx, sy, cy = math.sin(th[0]), math.cos(th[0]), math.sin(th[1]), math.cos(th[1])
        Mx = np.array([[m * l * cx * cy, 0.0, m * l * sx * cy], [-m * l * sx * sy, m * l * cy, m * l * cx * sy]])
        Mth = np.array([[m * l * l * cy * cy, 0.0], [0.0, m * l * l]])
        Vc = np.array([[-m * l * l * cy * sy * dth[1], -m * l * l * dth[0] * cy * sy], [m * l * l * cy * sy * dth[0], 0.0]])
        Gv = np.array([m * G * l * sx * cy, m * G * l * cx * sy])
        return np.linalg.solve(Mth, -Mx @ a - Vc @ dth - Gv)

    th, dth = np.array(theta0, float), np.array(dtheta0, float)
    out = [th.copy()]
    for a in xi_ddot:
        k1v, k1a = dth, f(th, dth, a)
        k2v, k2a = dth + 0.5 * dt * k1a, f(th + 0.5 * dt * k1v, dth + 0.5 * dt * k1a, a)
        k3v, k3a = dth + 0.5 * dt * k2a, f(th + 0.5 * dt * k2v, dth + 0.5 * dt * k2a, a)
        k4v, k4a = dth + dt * k3a, f(th + dt * k3v, dth + dt * k3a, a)
        th = th + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        dth = dth + dt / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        out.append(th.copy())
    return np.array(out)


def swing_angles(vehicle_ned, payload_ned, l):
    """Paper 001 §1: payload = xi + l (S_x C_y, S_y, -C_x C_y) in a z-up frame (here ENU)."""
    d = payload_ned - vehicle_ned
    e, n, u = d[1], d[0], -d[2]
    theta_y = math.asin(max(-1.0, min(1.0, n / l)))
    theta_x = math.atan2(e, -u)
    return theta_x, theta_y


def test_single_cable_agrees_with_paper001_swing_model(model):
    m, l = 0.075, 0.535  # paper 001 §3
    s = Free(model, [(0.0, 0.0, -100.0)], (0.0, 0.0, -100.0 + l), [l], m, vehicle_mass=1e7)
    M = s.P[0, quad.P_MASS]
    # a prescribed vehicle motion: accelerate east and north, then brake (z-up acceleration)
    steps = 6000
    acc_enu = []
    ours = [swing_angles(s.X[0, 0:3], s.Xp[0:3], l)]
    for k in range(steps):
        t = k * DT
        a = np.array([2.0 * math.sin(1.3 * t), 1.5 * math.sin(0.8 * t + 0.4), 0.5 * math.cos(2.0 * t)])
        acc_enu.append(a)
        s.F[0] = M * np.array([a[1], a[0], -a[2]]) - (0.0, 0.0, M * G)  # NED force for the ENU acceleration
        s.step()
        ours.append(swing_angles(s.X[0, 0:3], s.Xp[0:3], l))
    ours = np.array(ours)
    theirs = paper001_swing(acc_enu, m, l, (0.0, 0.0), (0.0, 0.0), DT)
    assert np.abs(ours).max() > 0.2  # it really swung
    assert np.abs(ours - theirs).max() < 1e-4


def hover_formation(model, m_p=0.5, L=1.5, alt=3.0, baumgarte=10.0, sensors=PERFECT_SENSORS):
    """tether3's geometry (paper 000 §4.1): three vehicles around the payload, cables at
    sqrt(2/3) from vertical in the initial directions of §4.1, flown by their autopilots."""
    q = [(0.0, 1 / math.sqrt(3), math.sqrt(2 / 3)), (-0.5, -1 / (2 * math.sqrt(3)), math.sqrt(2 / 3)),
         (0.5, -1 / (2 * math.sqrt(3)), math.sqrt(2 / 3))]  # z-up: (x, y, z)
    starts = [(L * qi[0], L * qi[1], 0.0) for qi in q]  # take off from above the cable's horizontal offset
    vehicles = [VehicleSetup(model, s) for s in starts]
    aps = []
    for i in range(3):
        params = Parameters(default_specs(model, i + 1))
        params.set("MIS_TAKEOFF_ALT", alt)
        aps.append(Autopilot(params, 0.004, 0.2))
    payload = PayloadSetup(m_p, (0.0, 0.0, 0.0), tuple(CableSetup(i, L) for i in range(3)),
                           baumgarte_alpha=baumgarte, baumgarte_beta=baumgarte)
    sim = Simulation(vehicles, aps, 1000, 4, sensors, seed=1, payload=payload)
    return sim, aps


def run(sim, seconds, each=None):
    for k in range(int(round(seconds / 0.004))):
        sim.sync_clocks()
        if each is not None:
            each(k)
        sim.step()


def test_static_equilibrium_tensions_and_hover_thrust(model):
    sim, aps = hover_formation(model)
    run(sim, 0.3)
    for ap in aps:
        ap.arm()
        ap.takeoff(None)
    run(sim, 20.0)
    assert not sim.payload_on_ground[0] and sim.cable_taut.all()
    m_p = 0.5
    d = sim.X[:, 0:3] - sim.Xp[0:3]
    cos_theta = -d[:, 2] / np.linalg.norm(d, axis=1)  # NED: vehicle above has negative dz
    assert cos_theta == pytest.approx([math.sqrt(2 / 3)] * 3, abs=0.04)  # held near the take-off points
    expected = m_p * G / (3.0 * cos_theta.mean())
    assert sim.tensions[:3] == pytest.approx([expected] * 3, rel=0.01)
    # each vehicle's thrust carries its weight plus its cable's pull
    for i in range(3):
        w = sim.X[i, 13:17]
        thrust = model.thrust_coef_n_s2 * float(w @ w)
        q = d[i] / np.linalg.norm(d[i])
        need = np.linalg.norm(np.array([0.0, 0.0, -model.mass_kg * G]) + sim.tensions[i] * q)  # NED
        assert thrust == pytest.approx(need, rel=0.01)
        assert thrust > model.mass_kg * G + 0.9 * m_p * G / 3


def test_noisy_hover_keeps_every_cable_taut_without_chatter(model):
    """Flown on noisy estimates, the lifted payload hangs on all three cables at every sample:
    no cable chattering between slack and taut at the step rate (the rigid-cable failure mode
    that a contact decision on velocities alone shows), tensions changing smoothly."""
    sim, aps = hover_formation(model, sensors=SensorSettings())
    run(sim, 0.3)
    for ap in aps:
        ap.arm()
        ap.takeoff(None)
    run(sim, 12.0)  # PX4's takeoff ramp, then its slow last 0.2 m (the wound velocity integrator)
    tensions, lift = [], []
    for _ in range(500):
        run(sim, 0.004)
        assert sim.cable_taut.all() and not sim.payload_on_ground[0]
        d = sim.X[:, 0:3] - sim.Xp[0:3]
        tensions.append(sim.tensions[:3].copy())
        lift.append(sim.tensions[:3] @ (-d[:, 2] / np.linalg.norm(d, axis=1)))
    tensions = np.array(tensions)
    assert np.abs(np.diff(tensions, axis=0)).max() < 0.05 * tensions.mean()
    assert np.mean(lift) == pytest.approx(0.5 * G, rel=0.02)  # the cables carry the payload's weight


def drift_over_aggressive_flight(model, baumgarte):
    sim, aps = hover_formation(model, baumgarte=baumgarte)
    run(sim, 0.3)
    for ap in aps:
        ap.arm()
        ap.takeoff(None)
    run(sim, 15.0)
    centre = sim.X[:, 0:3].mean(axis=0)

    def circle(k):
        t = k * 0.004
        c, s_ = math.cos(0.9 * t), math.sin(0.9 * t)
        for i, ap in enumerate(aps):
            offset = sim.X[i, 0:3] * 0.0 + (sim.origins[i][0], sim.origins[i][1], 0.0)
            target = centre + 2.0 * np.array([c - 1.0, s_, 0.0]) - offset
            vel = 1.8 * np.array([-s_, c, 0.0])
            ap.offboard_setpoint(OffboardPosition(tuple(target), tuple(vel), None, 0.0, None))
        if k == 1:
            for ap in aps:
                assert ap.set_mode(modes.OFFBOARD).result == 0

    worst = 0.0
    for block in range(60):
        run(sim, 1.0, lambda k, b=block: circle(b * 250 + k))
        assert sim.cable_taut.all()
        d = np.linalg.norm(sim.X[:, 0:3] - sim.Xp[0:3], axis=1)
        worst = max(worst, float(np.abs(d - 1.5).max()))
    return worst


def test_constraint_drift_bounded_with_baumgarte_and_not_without(model):
    with_b = drift_over_aggressive_flight(model, 10.0)
    without = drift_over_aggressive_flight(model, 0.0)
    assert with_b < 1e-6
    assert without > 10 * with_b


@pytest.mark.parametrize("n, vehicle_mass", [(1, 1.0), (3, 1.0), (10, 1.0), (10, 20.0), (4, 0.2)])
def test_fast_star_solve_agrees_with_the_general_one(n, vehicle_mass):
    """The O(n) Woodbury solve for one cable per vehicle gives the general Cholesky's multipliers."""
    rng = np.random.default_rng(n)
    P = np.zeros((n, quad.PARAM_SIZE))
    P[:, quad.P_MASS] = vehicle_mass * rng.uniform(0.5, 2.0, n)
    P[:, quad.P_IXX:quad.P_IZZ + 1] = rng.uniform(0.003, 0.02, (n, 3))
    Pp = cables.pack_payload_params(0.5, 0.0, 1e6, G, 10.0, 10.0)
    for _ in range(20):
        D = np.zeros((n + 1, 3))
        D[:n] = rng.normal(size=(n, 3))
        Lb = np.zeros((n + 1, 3))
        Lb[:n] = rng.normal(size=(n, 3)) * 0.05
        veh = np.arange(n + 1)
        rhs = rng.normal(size=n + 1)
        ws = cables.workspace(n + 1)
        cables._delivery_matrix(P, Pp, veh, D, Lb, n, ws[7])
        general, star = np.zeros(n + 1), np.zeros(n + 1)
        cables._solve_nonnegative(ws[7], rhs, n, general, ws[10], ws[11], ws[12], True)
        cables._solve_nonnegative_star(P, Pp, veh, D, Lb, rhs, n, star, ws[13], ws[14], ws[12], True)
        assert star[:n] == pytest.approx(general[:n], rel=1e-9, abs=1e-12)
        assert cables._star_well_conditioned(P, Pp, veh, D, n)
