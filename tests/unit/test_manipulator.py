"""The SITL's floating-base platform-and-arm model (paper 003's truth) against the companion's
kinematics and against conservation laws."""

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from flightstack.estimation import cog
from sitl.dynamics import quadrotor as quad
from sitl.dynamics.arm import ServoLimits, load_arm
from sitl.dynamics.manipulator import Manipulator
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
VEHICLE = load_vehicle_model(CONFIGS / "vehicles" / "paper003_quad.toml")
ARM_FILE = CONFIGS / "arms" / "paper003_arm.toml"
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


@pytest.fixture
def manipulator():
    return Manipulator(VEHICLE, load_arm(ARM_FILE))


def test_centre_of_mass_is_the_companions_r_G(manipulator):
    """Pinocchio's centre of mass of the whole system = paper 003's eq. 9 (flightstack.estimation.cog,
    z-up body) turned into FRD, for random arm poses, with and without a grasped load."""
    arm = cog.load_arm(ARM_FILE)
    rng = np.random.default_rng(2)
    for grasped in (0.0, 0.15):
        manipulator.set_grasped_mass(grasped)
        assert manipulator.total_mass_kg == pytest.approx(arm.mass_kg + grasped)
        for joints in rng.uniform(-1.5, 1.5, (10, 4)):
            q, _ = manipulator.neutral((0.0, 0.0, 0.0), joints)
            r_G = FLU_TO_FRD @ cog.centre_of_gravity(arm, joints, grasped)
            assert manipulator.centre_of_mass_ned(q) == pytest.approx(r_G, abs=1e-12)
            tool = FLU_TO_FRD @ cog.link_frames(arm, joints)[-1][:3, 3]
            assert manipulator.tool_ned(q) == pytest.approx(tool, abs=1e-12)


def test_hover_thrust_equals_the_total_weight(manipulator):
    """Level, at rest, rotors giving (m_0 + sum m_i + m_d) g: the centre of mass does not
    accelerate, whatever the arm's pose (its offset only tilts the platform: a torque)."""
    for grasped in (0.0, 0.2):
        manipulator.set_grasped_mass(grasped)
        w = math.sqrt(manipulator.total_mass_kg * GRAVITY_M_S2 / (4.0 * VEHICLE.thrust_coef_n_s2))
        q, v = manipulator.neutral((0.0, 0.0, -3.0), [0.4, -0.3, 0.2, 1.0])
        a = manipulator.acceleration(q, v, np.full(4, w), np.zeros(4))
        pin.centerOfMass(manipulator.model, manipulator.data, q, v, a)
        assert manipulator.data.acom[0] == pytest.approx(np.zeros(3), abs=1e-9)
        assert np.abs(a[3:5]).max() > 0.1  # the offset centre of gravity does turn it


def test_the_arm_pushes_back_on_the_platform_momentum_is_kept():
    """No gravity, no rotors, no drag: the servos swing the arm and the platform turns and moves
    the other way, the system's linear and angular momentum (about its centre of mass) staying
    zero; the centre of mass stays where it was. (Swinging the arm by a radian moves links of
    ~0.1 kg m/s of momentum: 1e-6 is a tight bound.)"""
    still = VEHICLE.model_copy(update={"linear_drag_n_s_m": (0.0, 0.0, 0.0), "angular_drag_n_m_s": 0.0})
    m = Manipulator(still, load_arm(ARM_FILE), ServoLimits(rate_max_rad_s=3.0), gravity_m_s2=0.0)
    q, v = m.neutral((0.0, 0.0, 0.0))
    com0 = m.centre_of_mass_ned(q)
    q_sp, target, w = q[7:].copy(), np.array([1.0, -0.8, 0.6, 1.5]), np.zeros(4)
    for _ in range(3000):
        q_sp = m.servo_setpoint(q_sp, target, 1e-3)
        q, v, w = m.step(q, v, w, np.zeros(4), q_sp, 1e-3)
    assert np.abs(q[7:] - target).max() < 0.05  # the joints got there
    h = pin.computeCentroidalMomentum(m.model, m.data, q, v)
    assert np.abs(h.vector).max() < 1e-6  # measured 2e-8: the servos' reflected inertia (armature)
    # acts in joint space only, its gear reaction on the links is not modelled
    assert m.centre_of_mass_ned(q) == pytest.approx(com0, abs=1e-7)  # RK4 at 1 kHz
    turned = pin.Quaternion(q[6], q[3], q[4], q[5]).angularDistance(pin.Quaternion(1.0, 0.0, 0.0, 0.0))
    assert turned > 0.01 and np.linalg.norm(q[0:3]) > 1e-4  # the platform reacted: it turned and moved


def test_the_autopilot_flies_the_platform_with_its_arm_moving():
    """The SITL loop with the arm vehicle: PX4-style takeoff to 2 m with the arm's weight known
    (VEH_MASS = the whole system), hold while the joints follow paper 003's eq. 29 motion at ten
    times its speed and a 0.1 kg load is grasped: the platform stays within 0.5 m of its hold
    (measured 0.33 m: PX4's loops, which know nothing of the centre of gravity, let the arm's
    offset and motion push it about; compensating that is paper 003's subject)."""
    from pymavlink.dialects.v20.common import MAV_RESULT_ACCEPTED as ACCEPTED

    from sitl.autopilot import modes
    from sitl.autopilot.autopilot import Autopilot
    from sitl.autopilot.params import Parameters, default_specs
    from sitl.runtime.setup import PERFECT_SENSORS, ArmSetup, VehicleSetup
    from sitl.runtime.simulation import Simulation

    arm = load_arm(ARM_FILE)
    params = Parameters(default_specs(VEHICLE, 1))
    params.set("VEH_MASS", 0.813)
    params.set("MIS_TAKEOFF_ALT", 2.0)  # NAV_TAKEOFF raises lower altitudes to it, as PX4
    params.set("MPC_THR_HOVER", 0.813 * GRAVITY_M_S2 / (4 * VEHICLE.thrust_coef_n_s2 * VEHICLE.rotor_speed_max_rad_s ** 2))
    ap = Autopilot(params, 0.004, 0.5)
    setup = ArmSetup(0, arm, loads=((12_000_000, 0.1),))
    sim = Simulation([VehicleSetup(VEHICLE, (0.0, 0.0, 0.0))], [ap], 1000, 4, PERFECT_SENSORS, 1, arm=setup)
    assert sim.X[0, 2] == pytest.approx(-0.45)  # resting on its landing gear
    for _ in range(int(1.0 / 0.004)):
        sim.sync_clocks()
        sim.step()
    assert ap.arm().result == ACCEPTED
    assert ap.takeoff(2.0).result == ACCEPTED
    positions = []
    for k in range(int(20.0 / 0.004)):
        t = k * 0.004
        if t > 8.0:
            s = 10 * (t - 8.0)
            sim.command_arm([0.01 * math.pi * (s - 50) * 0.2, 0.01 * math.pi * (50 - s) * 0.2,
                             0.01 * math.pi * (s - 50) * 0.2, 0.02 * math.pi * s])
        sim.sync_clocks()
        sim.step()
        if t > 10.0:
            positions.append(sim.X[0, 0:3].copy())
    p = np.array(positions)
    assert ap.mode in (modes.AUTO_LOITER, modes.AUTO_TAKEOFF)
    assert p[:, 2].mean() == pytest.approx(-2.45, abs=0.3)
    assert np.abs(p[:, :2]).max() < 0.5
    assert sim.manipulator.grasped_kg == 0.1
    assert np.abs(sim.arm_joints_rad - sim.arm_command).max() < 0.2  # the servos follow


@pytest.mark.parametrize("beta", [0.5, 10.0])
@pytest.mark.parametrize("comp", [0, 1])
def test_backstepping_with_cog_compensation_holds_the_arm_system(comp, beta):
    """MC_ATT_CTRL = 3 with §5.2's beta = 0.5 and ERRATA's stiffer 10, hovering with the arm
    stretched out (r_G 8 cm off the origin), r_G in the body frame from the arm's pose as the
    companion sends it: with the compensation the attitude stays within 2 deg (beta = 10: for
    8 s, settling within 1 deg; beta = 0.5: for 6 s, drifting slowly away); without it the thrust's moment about the centre of gravity tips it past
    10 deg and it is lost (with beta = 0.5 within 0.2 s, as ERRATA warns)."""
    from pymavlink.dialects.v20.common import MAV_RESULT_ACCEPTED as ACCEPTED

    from sitl.autopilot.autopilot import Autopilot
    from sitl.autopilot.inputs import OffboardAttitude
    from sitl.autopilot.params import Parameters, default_specs
    from sitl.autopilot import modes
    from sitl.rotation import q_to_euler
    from sitl.runtime.setup import PERFECT_SENSORS, ArmSetup, VehicleSetup
    from sitl.runtime.simulation import Simulation

    arm = load_arm(ARM_FILE)
    params = Parameters(default_specs(VEHICLE, 1))
    params.set("VEH_MASS", 0.813)
    params.set("MIS_TAKEOFF_ALT", 2.0)  # NAV_TAKEOFF raises lower altitudes to it, as PX4
    params.set("MPC_THR_HOVER", 0.813 * GRAVITY_M_S2 / (4 * VEHICLE.thrust_coef_n_s2 * VEHICLE.rotor_speed_max_rad_s ** 2))
    ap = Autopilot(params, 0.004, 0.5)
    joints = (1.2, 0.0, -1.0, 0.0)
    sim = Simulation([VehicleSetup(VEHICLE, (0.0, 0.0, 0.0))], [ap], 1000, 4, PERFECT_SENSORS, 1,
                     arm=ArmSetup(0, arm, initial_joints_rad=joints))
    q, _ = sim.manipulator.neutral((0.0, 0.0, 0.0), joints)
    r_G = sim.manipulator.centre_of_mass_ned(q)
    assert np.linalg.norm(r_G[:2]) > 0.02
    for _ in range(int(1.0 / 0.004)):
        sim.sync_clocks()
        sim.step()
    assert ap.arm().result == ACCEPTED and ap.takeoff(3.0).result == ACCEPTED
    for _ in range(int(12.0 / 0.004)):  # PX4's cascade takes it up (spool-up, a 3 s climb ramp) and settles
        sim.sync_clocks()
        sim.step()
    hover = OffboardAttitude((1.0, 0.0, 0.0, 0.0), (None, None, None), params["MPC_THR_HOVER"])
    ap.offboard_setpoint(hover)
    assert ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    params.set("MC_ATT_CTRL", 3)
    params.set("BST_COMP", comp)
    for i in range(1, 7):
        params.set(f"BST_B{i}", beta)
    tilts = []
    for k in range(int(8.0 / 0.004)):  # r_G in the body frame from the arm's pose, as the companion does
        R = quad.rotation_matrix(sim.X[0, 6:10])
        ap.set_cog(tuple(R.T @ (sim.manipulator.centre_of_mass_ned(sim.arm_q) - sim.X[0, 0:3])), sim.t_us)
        ap.offboard_setpoint(hover)
        sim.sync_clocks()
        sim.step()
        roll, pitch, _ = q_to_euler(tuple(sim.X[0, 6:10]))
        tilts.append(math.degrees(math.hypot(roll, pitch)))
    if comp and beta > 1.0:
        assert max(tilts) < 2.0 and max(tilts[-250:]) < 1.0
    elif comp:  # §5.2's soft gains: held, but drifting (0.25 deg in the first second, 2.4 by the seventh)
        assert max(tilts[:6 * 250]) < 2.0
    else:
        assert max(tilts) > 10.0
