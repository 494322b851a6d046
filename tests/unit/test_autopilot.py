"""The autopilot emulation flying the truth physics, without MAVLink (pure closed loop)."""

import math

import pytest

from sitl.autopilot import modes
from sitl.autopilot.autopilot import ACCEPTED, TEMPORARILY_REJECTED, Autopilot
from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.inputs import ManualControl, OffboardAttitude, OffboardPosition
from sitl.autopilot.params import Parameters, default_specs
from sitl.rotation import q_from_euler, q_to_euler
from sitl.runtime.setup import PERFECT_SENSORS, SensorSettings, VehicleSetup
from sitl.runtime.simulation import Simulation
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model

TICK_S = 0.004


class Harness:
    def __init__(self, model, preflight_s=0.5, sensors=PERFECT_SENSORS, **params):
        self.model = model
        table = Parameters(default_specs(model, 1))
        for name, value in params.items():
            assert table.set(name, value) is None
        self.ap = Autopilot(table, TICK_S, preflight_s)
        self.sim = Simulation([VehicleSetup(model, (0.0, 0.0, 0.0))], [self.ap], 1000, 4, sensors, seed=3)

    @property
    def t(self):
        return self.sim.t_us * 1e-6

    @property
    def pos(self):
        return self.sim.X[0, 0:3]

    def run(self, seconds, setpoint=None, until=None):
        for _ in range(int(round(seconds / TICK_S))):
            self.sim.sync_clocks()
            if setpoint is not None:
                self.ap.offboard_setpoint(setpoint)
            self.sim.step()
            if until is not None and until():
                return True
        self.sim.sync_clocks()
        return False

    def fly_to_hover(self):
        self.run(0.6)
        assert self.ap.arm().result == ACCEPTED
        assert self.ap.takeoff(None).result == ACCEPTED
        assert self.run(15.0, until=lambda: self.ap.mode == modes.AUTO_LOITER)
        self.run(3.0)


@pytest.fixture(params=["paper000_quad", "paper003_quad"])
def model(request, configs_dir):
    return load_vehicle_model(configs_dir / "vehicles" / f"{request.param}.toml")


def test_arming_refused_until_ready_then_accepted(model):
    h = Harness(model, preflight_s=1.0)
    out = h.ap.arm()
    assert out.result == TEMPORARILY_REJECTED and "not ready" in out.reason
    assert h.ap.messages[-1][1].startswith("Arming denied")
    h.run(1.0)
    assert h.ap.arm().result == ACCEPTED and h.ap.armed


def test_takeoff_reaches_altitude_and_holds(model):
    h = Harness(model)
    h.fly_to_hover()
    alt = h.ap.params["MIS_TAKEOFF_ALT"]
    assert h.pos[2] == pytest.approx(-alt, abs=0.1)
    h.run(5.0)  # the takeoff ramp wound the velocity integrator, as PX4's does: a slow last 0.1 m
    start = h.pos.copy()
    h.run(5.0)
    assert abs(h.pos - start).max() < 0.05
    assert not h.ap.land.landed


def test_takeoff_thrust_rises_from_zero_as_px4s_ramp(model):
    """PX4's TakeoffHandling: no thrust for COM_SPOOLUP_TIME, then the upward velocity limit
    ramps from -g / MPC_Z_VEL_P_ACC to MPC_TKO_SPEED over MPC_TKO_RAMP_T with a thrust floor of
    zero: the thrust rises from zero and the vehicle cannot leave the ground before the limit
    points upwards."""
    h = Harness(model)
    h.run(0.6)
    assert h.ap.arm().result == ACCEPTED and h.ap.takeoff(None).result == ACCEPTED
    P = h.ap.params
    vz_init = GRAVITY_M_S2 / P["MPC_Z_VEL_P_ACC"]
    upward_after_s = P["COM_SPOOLUP_TIME"] + P["MPC_TKO_RAMP_T"] * vz_init / (vz_init + P["MPC_TKO_SPEED"])
    thrusts = []
    while h.t < 0.6 + upward_after_s:
        h.run(TICK_S)
        thrusts.append(h.ap.attitude_target.thrust)
    spooling = int(P["COM_SPOOLUP_TIME"] / TICK_S) - 2
    assert max(thrusts[:spooling]) == 0.0
    assert 0.0 < thrusts[-1] < model.hover_thrust and h.pos[2] > -0.01  # still on the ground
    assert h.run(3.0, until=lambda: h.pos[2] < -0.1)
    assert h.ap.attitude_target.thrust > model.hover_thrust
    assert h.run(15.0, until=lambda: h.ap.mode == modes.AUTO_LOITER)


def test_a_takeoff_sent_again_does_not_restart_the_ramp_nor_one_in_the_air(model):
    """A companion resends NAV_TAKEOFF when the ACK is lost: PX4's ramp runs once per takeoff
    from the ground, so the vehicle lifts off when it would have without the repeat; a takeoff
    asked for in the air has no ramp (no descent towards zero thrust)."""
    def liftoff_s(resend_at_s=None):
        h = Harness(model)
        h.run(0.6)
        assert h.ap.arm().result == ACCEPTED and h.ap.takeoff(None).result == ACCEPTED
        if resend_at_s is not None:
            h.run(resend_at_s)
            assert h.ap.takeoff(None).result == ACCEPTED
        assert h.run(10.0, until=lambda: h.pos[2] < -0.1)
        return h.t, h

    once, h = liftoff_s()
    assert liftoff_s(resend_at_s=2.0)[0] == once
    assert h.run(15.0, until=lambda: h.ap.mode == modes.AUTO_LOITER)
    z = h.pos[2]
    assert h.ap.takeoff(5.0).result == ACCEPTED and h.ap.mode == modes.AUTO_TAKEOFF
    h.run(2.0)
    assert h.pos[2] < z - 1.0  # climbing at once


def test_hover_thrust_equals_weight(model):
    """In steady hover the rotors carry exactly the weight: b sum(w^2) = m g."""
    h = Harness(model)
    h.fly_to_hover()
    h.run(5.0)
    w = h.sim.X[0, 13:17]
    thrust_n = model.thrust_coef_n_s2 * float((w * w).sum())
    assert thrust_n == pytest.approx(model.mass_kg * GRAVITY_M_S2, rel=0.01)
    assert h.ap.attitude_target.thrust == pytest.approx(model.hover_thrust, rel=0.02)


def test_takeoff_altitude_parameter_changes_behaviour_at_once(model):
    h = Harness(model, MIS_TAKEOFF_ALT=4.0)
    h.fly_to_hover()
    assert h.pos[2] == pytest.approx(-4.0, abs=0.1)


def test_offboard_needs_a_setpoint_stream(model):
    """As PX4 v1.16: on the ground OFFBOARD is shown but not armable without setpoints; in the
    air the switch is ACCEPTED but not made until setpoints stream at >= 2 Hz."""
    h = Harness(model)
    h.run(0.6)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED and h.ap.mode == modes.OFFBOARD
    assert h.ap.system_status == mavlink.MAV_STATE_UNINIT
    assert h.ap.arm().result == TEMPORARILY_REJECTED
    h.ap.set_mode(modes.AUTO_LOITER)
    h.fly_to_hover()
    hover = OffboardAttitude(q_from_euler(0, 0, 0), (None, None, None), model.hover_thrust)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED and h.ap.mode == modes.AUTO_LOITER
    h.ap.offboard_setpoint(hover)
    h.run(0.6)  # the last setpoint is older than a 2 Hz stream allows
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED and h.ap.mode == modes.AUTO_LOITER
    h.ap.offboard_setpoint(hover)  # as MAVSDK: set a setpoint, then start offboard
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED and h.ap.mode == modes.OFFBOARD


def test_offboard_attitude_tilts_and_lifts_as_commanded(model):
    h = Harness(model)
    h.fly_to_hover()
    z0 = h.pos[2]
    sp = OffboardAttitude(q_from_euler(math.radians(10.0), math.radians(-5.0), 0.0), (None, None, None), 1.15 * model.hover_thrust)
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(1.5, setpoint=sp)
    roll, pitch, yaw = (math.degrees(a) for a in q_to_euler(tuple(h.sim.X[0, 6:10])))
    assert roll == pytest.approx(10.0, abs=0.5) and pitch == pytest.approx(-5.0, abs=0.5)
    assert abs(yaw) < 1.0
    assert h.pos[2] < z0 - 0.3  # climbed
    assert h.sim.X[0, 4] > 0.3  # rolled right -> moves east
    assert h.sim.X[0, 3] > 0.1  # negative pitch is nose down -> moves north


def test_offboard_loss_triggers_configured_failsafe_in_time(model):
    h = Harness(model, COM_OF_LOSS_T=0.5, COM_OBL_RC_ACT=4)
    h.fly_to_hover()
    sp = OffboardAttitude(q_from_euler(0.0, 0.0, 0.0), (None, None, None), model.hover_thrust)
    h.run(0.2, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(0.5, setpoint=sp)
    last_sp = h.t
    assert h.run(2.0, until=lambda: h.ap.mode != modes.OFFBOARD)
    assert 0.5 <= h.t - last_sp <= 0.5 + 2 * TICK_S
    assert h.ap.mode == modes.AUTO_LAND and h.ap.failsafe
    assert "offboard signal lost" in h.ap.messages[-1][1]
    assert h.run(20.0, until=lambda: not h.ap.armed)
    assert h.pos[2] == 0.0


def test_land_then_auto_disarm(model):
    h = Harness(model)
    h.fly_to_hover()
    assert h.ap.land_now().result == ACCEPTED
    assert h.run(15.0, until=lambda: h.ap.land.landed)
    t_landed = h.t
    assert h.run(5.0, until=lambda: not h.ap.armed)
    assert h.t - t_landed == pytest.approx(h.ap.params["COM_DISARM_LAND"], abs=0.6)
    assert h.ap.messages[-1][1] == "Disarmed by landing"


def test_preflight_auto_disarm(model):
    h = Harness(model, COM_DISARM_PRFLT=3.0)
    h.run(0.6)
    h.ap.arm()
    assert h.run(5.0, until=lambda: not h.ap.armed)
    assert h.t == pytest.approx(3.6, abs=0.05)


def test_disarm_in_air_needs_force(model):
    h = Harness(model)
    h.fly_to_hover()
    assert h.ap.disarm().result == TEMPORARILY_REJECTED and h.ap.armed
    assert h.ap.disarm(force=True).result == ACCEPTED and not h.ap.armed


def test_modes_that_cannot_run_are_shown_on_the_ground_and_kept_out_of_in_the_air(model):
    h = Harness(model)
    h.run(0.6)
    for mode in (modes.MANUAL, modes.STABILIZED, modes.ACRO, modes.ALTCTL, modes.POSCTL, modes.AUTO_MISSION,
                 modes.AUTO_RTL, modes.AUTO_LAND):
        assert h.ap.set_mode(mode).result == ACCEPTED and h.ap.mode == mode
        assert h.ap.system_status == mavlink.MAV_STATE_UNINIT  # not armable
        assert h.ap.arm().result == TEMPORARILY_REJECTED
    assert h.ap.set_mode(modes.AUTO_LOITER).result == ACCEPTED
    assert h.ap.system_status == mavlink.MAV_STATE_STANDBY
    h.fly_to_hover()
    for mode in (modes.POSCTL, modes.ALTCTL, modes.MANUAL, modes.AUTO_MISSION):
        assert h.ap.set_mode(mode).result == ACCEPTED and h.ap.mode == modes.AUTO_LOITER
    assert "currently not possible" in h.ap.messages[-1][1]


def test_posctl_flies_the_sticks_and_holds_when_they_stop(model):
    h = Harness(model)
    h.fly_to_hover()
    forward = ManualControl(0.8, 0.0, 0.5, 0.0)
    h.ap.manual_control(forward)
    assert h.ap.set_mode(modes.POSCTL).result == ACCEPTED and h.ap.mode == modes.POSCTL
    x0, z0 = h.pos[0], h.pos[2]
    for _ in range(40):  # 4 s of sticks at 10 Hz
        h.ap.manual_control(forward)
        h.run(0.1)
    # PX4 v1.16 SIH: 8.7-9.8 m (stick_acceleration: 5.9 m/s at most, reached with a 3.3 s time constant)
    assert 8.0 < h.pos[0] - x0 < 11.0 and abs(h.pos[2] - z0) < 0.5
    assert h.run(2.0, until=lambda: h.ap.mode == modes.AUTO_LOITER)  # sticks lost: Hold (PX4's words)
    assert h.ap.messages[-1][1] == "Failsafe activated: entering Hold for 5 seconds"
    h.run(4.5)
    assert h.ap.mode == modes.AUTO_LOITER and abs(h.pos[2] - z0) < 0.5  # holding, at its altitude
    assert h.run(1.0, until=lambda: h.ap.mode == modes.AUTO_RTL)  # then NAV_RCL_ACT: Return
    assert "manual control lost, action: Return" in h.ap.messages[-1][1]


def test_offboard_position_setpoint_is_reached(model):
    h = Harness(model)
    h.fly_to_hover()
    sp = OffboardPosition((3.0, -2.0, -4.0), None, None, math.radians(90.0), None)
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(12.0, setpoint=sp)
    assert h.pos == pytest.approx([3.0, -2.0, -4.0], abs=0.05)
    assert math.degrees(q_to_euler(tuple(h.sim.X[0, 6:10]))[2]) == pytest.approx(90.0, abs=1.0)


def test_return_to_launch_comes_home_and_lands(model):
    h = Harness(model, RTL_RETURN_ALT=3.0)
    h.fly_to_hover()
    sp = OffboardPosition((6.0, 4.0, -2.5), None, None, 0.0, None)
    h.run(0.1, setpoint=sp)
    h.ap.set_mode(modes.OFFBOARD)
    h.run(8.0, setpoint=sp)
    assert h.ap.return_to_launch().result == ACCEPTED
    assert h.run(40.0, until=lambda: not h.ap.armed)
    assert abs(h.pos[0]) < 0.3 and abs(h.pos[1]) < 0.3 and h.pos[2] == 0.0


def test_offboard_body_rates_and_thrust(model):
    h = Harness(model)
    h.fly_to_hover()
    sp = OffboardAttitude(None, (0.0, 0.0, 1.0), model.hover_thrust)  # attitude ignored: rate control
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(2.0, setpoint=sp)
    assert h.sim.X[0, 12] == pytest.approx(1.0, abs=0.05)
    assert abs(h.sim.X[0, 10]) < 0.05 and abs(h.sim.X[0, 11]) < 0.05


def test_offboard_velocity_setpoint_is_followed(model):
    h = Harness(model)
    h.fly_to_hover()
    sp = OffboardPosition(None, (1.0, -0.5, -0.3), None, 0.0, None)
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(6.0, setpoint=sp)
    assert h.sim.X[0, 3:6] == pytest.approx([1.0, -0.5, -0.3], abs=0.05)


def test_hover_with_realistic_sensor_errors(model):
    """With the default IMU noise and estimate errors the vehicle still hovers near its target."""
    h = Harness(model, sensors=SensorSettings())
    h.fly_to_hover()
    alt = h.ap.params["MIS_TAKEOFF_ALT"]
    for _ in range(10):
        h.run(0.5)
        assert abs(h.pos[2] + alt) < 0.15 and abs(h.pos[0]) < 0.15 and abs(h.pos[1]) < 0.15


def attitude_step_errors(h, model, seconds):
    """From hover, OFFBOARD attitude (10, -5, 20) deg at a thrust that holds the height: the
    largest Euler-angle error [deg] at every tick for `seconds`."""
    sp = OffboardAttitude(q_from_euler(math.radians(10.0), math.radians(-5.0), math.radians(20.0)), (None, None, None),
                          model.hover_thrust / (math.cos(math.radians(10)) * math.cos(math.radians(5))))
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    errors = []
    for _ in range(int(seconds / TICK_S)):
        h.run(TICK_S, setpoint=sp)
        roll, pitch, yaw = (math.degrees(a) for a in q_to_euler(tuple(h.sim.X[0, 6:10])))
        errors.append(max(abs(roll - 10.0), abs(pitch + 5.0), abs(yaw - 20.0)))
    return errors


def test_fixed_time_attitude_loop_flies_takeoff_and_tracks_offboard_attitude(model):
    """MC_ATT_CTRL = 1: paper 000's eq. 33-35 (with the command filter) instead of PX4's
    cascade, for the autopilot's own position modes and for offboard attitude setpoints."""
    h = Harness(model, MC_ATT_CTRL=1)
    h.fly_to_hover()
    assert h.pos[2] == pytest.approx(-2.5, abs=0.1)
    roll, pitch, _ = q_to_euler(tuple(h.sim.X[0, 6:10]))
    assert abs(roll) < 0.01 and abs(pitch) < 0.01
    errors = attitude_step_errors(h, model, 3.0)
    assert max(errors[-250:]) < 0.2  # settled within the last second
    assert max(errors) < 25.0  # no overshoot beyond the step


def test_fixed_time_euler_kinematics_are_consistent():
    from sitl.autopilot.fixed_time_attitude import body_acceleration, euler_rates

    euler, w = (0.3, -0.2, 1.0), (0.4, -0.7, 0.2)
    rates = euler_rates(euler, w)
    # move the Euler angles a short time at constant rates: w = W x' changes as W' x' predicts
    h = 1e-6
    e2 = tuple(a + h * r for a, r in zip(euler, rates))
    phi, theta, _ = e2
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    w2 = (rates[0] - rates[2] * st, rates[1] * cp + rates[2] * sp * ct, -rates[1] * sp + rates[2] * cp * ct)
    dw = body_acceleration(euler, rates, (0.0, 0.0, 0.0))
    assert [(b - a) / h for a, b in zip(w, w2)] == pytest.approx(list(dw), rel=1e-4, abs=1e-6)


def test_geometric_attitude_error_is_the_rotation_vector_for_small_errors():
    from sitl.autopilot.geometric_attitude import attitude_error

    q_d = q_from_euler(0.2, -0.1, 0.7)
    assert attitude_error(q_d, q_d) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    small = q_from_euler(0.2 + 1e-4, -0.1, 0.7)  # a roll about the setpoint's body x
    e = attitude_error(small, q_d)
    assert e[0] == pytest.approx(1e-4, rel=1e-3) and abs(e[1]) < 1e-7 and abs(e[2]) < 1e-7
    # |e_R| = sin(angle) for a rotation about one axis: bounded, it does not wrap
    for angle in (0.5, 1.5, 3.0):
        e = attitude_error(q_from_euler(0.2, -0.1, 0.7 + angle), q_d)
        assert math.sqrt(sum(c * c for c in e)) == pytest.approx(math.sin(angle) * 1.0, rel=0.2)


@pytest.mark.parametrize("name", ["paper000_quad", "paper001_quad"])
def test_geometric_attitude_loop_flies_takeoff_and_tracks_offboard_attitude(name, configs_dir):
    """MC_ATT_CTRL = 2: the geometric SO(3) law with paper 001's K_R, K_Omega flies the
    autopilot's own modes and tracks an offboard attitude step without overshooting past it."""
    model = load_vehicle_model(configs_dir / "vehicles" / f"{name}.toml")
    h = Harness(model, MC_ATT_CTRL=2)
    h.fly_to_hover()
    assert h.pos[2] == pytest.approx(-2.5, abs=0.1)
    errors = attitude_step_errors(h, model, 2.0)
    assert max(errors[-125:]) < 0.2  # settled within the last half second
    assert max(errors) < 21.0  # the step was 20 deg of yaw: no overshoot past it


def test_takeoff_altitudes_as_px4_reads_them(model):
    """NAV_TAKEOFF below the vehicle stays (on the ground until the preflight auto-disarm), one
    below MIS_TAKEOFF_ALT is raised to it, none (NaN) is MIS_TAKEOFF_ALT."""
    h = Harness(model, COM_DISARM_PRFLT=5.0)  # longer than spool-up and ramp take to lift off
    h.run(0.6)
    assert h.ap.arm().result == ACCEPTED
    assert h.ap.takeoff(-5.0).result == ACCEPTED and h.ap.mode == modes.AUTO_TAKEOFF
    assert h.ap.messages[-1][1] == "Already higher than takeoff altitude"
    assert h.run(7.0, until=lambda: not h.ap.armed)
    assert h.ap.mode == modes.AUTO_TAKEOFF and h.pos[2] == 0.0
    assert h.ap.arm().result == ACCEPTED and h.ap.takeoff(1.0).result == ACCEPTED
    assert h.ap.messages[-1][1] == "Using minimum takeoff altitude: 2.50 m"
    assert h.run(15.0, until=lambda: h.ap.mode == modes.AUTO_LOITER)
    h.run(3.0)
    assert h.pos[2] == pytest.approx(-2.5, abs=0.15)


def test_offboard_loss_into_position_mode_without_sticks_lands_as_px4(model):
    """PX4 v1.16's default COM_OBL_RC_ACT 0 with no RC: the heartbeat shows POSCTL (failsafe), the
    vehicle descends, lands and disarms (10.7 s measured on PX4 SIH from ~2.5 m)."""
    h = Harness(model, COM_OF_LOSS_T=0.5)
    h.fly_to_hover()
    sp = OffboardPosition((0.0, 0.0, -2.5), None, None, 0.0, None)
    h.run(0.1, setpoint=sp)
    assert h.ap.set_mode(modes.OFFBOARD).result == ACCEPTED
    h.run(2.0, setpoint=sp)
    t_lost = h.t
    assert h.run(30.0, until=lambda: not h.ap.armed)
    assert h.ap.mode == modes.POSCTL and h.pos[2] == 0.0
    assert 6.0 < h.t - t_lost < 16.0
