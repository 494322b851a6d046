"""PX4 in the loop without PX4: what its outputs mean to the physics, the parameters that give
PX4 this airframe, the simulator messages, and the sensors PX4 is sent."""

from __future__ import annotations

import math
import socket
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs.ports import free_port_block, sitl_port_bases
from sitl.autopilot.params import default_specs
from sitl.autopilot.px4_hil import (Px4Outputs, airframe_params, px4_mix, px4_params, px4_sys_ids,
                                    rotor_speed_commands, torque_authority)
from sitl.dynamics import quadrotor as quad
from sitl.mavlink import hil_messages as hil
from sitl.mavlink.px4_simulator import Px4SimulatorLink
from sitl.runtime.hil_fleet import Px4HilFleet
from sitl.rotation import q_from_euler
from sitl.scenario import load_scenario
from sitl.sensors.barometer import BaroSettings, barometer_pa, pressure_altitude_m, pressure_pa
from sitl.sensors.gnss import Gnss, GnssSettings
from sitl.sensors.magnetometer import MagSettings, magnetometer_frd_gauss
from sitl.vehicle_model import load_vehicle_model

ROOT = Path(__file__).resolve().parents[2]
MODEL = load_vehicle_model(ROOT / "configs" / "vehicles" / "paper000_quad.toml")


def body_torques(u: np.ndarray) -> np.ndarray:
    """This project's physics' torques for PX4 motor signals u (rotor model w = u w_max)."""
    w = np.array(rotor_speed_commands(Px4Outputs(0, True, tuple(u)), MODEL))
    return np.array(quad.rotor_wrench(w, quad.pack_params(MODEL))[1:])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_px4s_normalised_torque_is_the_authority_the_gains_are_converted_with(axis):
    """A normalised torque command of PX4 through PX4's allocation (built from the parameters
    given to PX4), THR_MDL_FAC = 1 and this airframe's rotor model in the physics gives, about
    that axis alone, torque_authority x inertia; a wrong rotor position, spin direction or CT
    in the parameters would turn or scale it."""
    mix = px4_mix(airframe_params(MODEL))
    hover, cmd = MODEL.hover_thrust, 0.05
    control = np.zeros(6)
    control[5] = -hover
    rel_thrust = mix @ control
    base = body_torques(np.sqrt(rel_thrust))
    control[axis] = cmd
    tau = body_torques(np.sqrt(mix @ control)) - base
    inertia = MODEL.inertia_kg_m2[axis]
    A = torque_authority(MODEL)[("roll", "pitch", "yaw")[axis]]
    assert tau[axis] == pytest.approx(cmd * A * inertia, rel=0.05)
    others = [tau[k] for k in range(3) if k != axis]
    assert max(abs(t) for t in others) < 0.02 * abs(tau[axis])


def test_hover_thrust_is_the_weight():
    """PX4's collective thrust MPC_THR_HOVER on every rotor carries the vehicle: t max_thrust_n."""
    p = airframe_params(MODEL)
    u = math.sqrt(p["MPC_THR_HOVER"])  # PX4 inverts THR_MDL_FAC = 1
    w = rotor_speed_commands(Px4Outputs(0, True, (u,) * 4), MODEL)
    thrust = quad.rotor_wrench(np.array(w), quad.pack_params(MODEL))[0]
    assert thrust == pytest.approx(MODEL.mass_kg * 9.80665, rel=1e-4)


def test_outputs_map_to_rotor_speeds_within_the_rotor_range():
    w_min, w_max = MODEL.rotor_speed_min_rad_s, MODEL.rotor_speed_max_rad_s
    assert rotor_speed_commands(Px4Outputs(0, False, (1.0,) * 4), MODEL) == (0.0,) * 4
    assert rotor_speed_commands(Px4Outputs(0, True, (0.0, 1.0, 2.0, -1.0)), MODEL) == (w_min, w_max, w_max, w_min)


def test_rate_gains_are_converted_and_project_parameters_are_not_given_to_px4():
    defaults = {s.name: s.default for s in default_specs(MODEL, 1)}
    params, skipped = px4_params(MODEL, {"MC_ROLLRATE_P": 36.0, "MC_ATT_CTRL": 1, "FXT_ATT_KP": 2.0,
                                         "MPC_XY_P": 1.2}, defaults)
    A = torque_authority(MODEL)
    assert params["MC_ROLLRATE_P"] * A["roll"] == pytest.approx(36.0, rel=1e-4)
    assert params["MC_YAWRATE_I"] * A["yaw"] == pytest.approx(defaults["MC_YAWRATE_I"], rel=1e-4)
    assert params["MC_PR_INT_LIM"] == params["MC_RR_INT_LIM"]
    assert params["MPC_XY_P"] == 1.2
    assert set(skipped) == {"MC_ATT_CTRL", "FXT_ATT_KP"} and "VEH_MASS" not in params
    assert all(abs(params[f"CA_ROTOR{j}_{c}"]) > 0 for j in range(4) for c in ("PX", "PY"))  # never on an axis
    assert px4_sys_ids(4563, 2) == [4, 5]


def _decoded(msg):
    mav = mavlink.MAVLink(None, 1, 0)
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(mav)))


def test_hil_sensor_says_which_fields_are_new():
    imu = hil.hil_sensor(4000, (0.1, 0.2, -9.8), (0.01, 0.02, 0.03), None, None)
    full = _decoded(hil.hil_sensor(8000, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0), (0.2, 0.01, 0.43),
                                   (95579.0, 489.7, 11.8)))
    assert _decoded(imu).fields_updated == 0x3F
    assert full.fields_updated == 0x3F | 0x1C0 | 0x1A00  # PX4 reads the barometer only with bits 9, 11, 12
    assert full.abs_pressure == pytest.approx(955.79) and full.time_usec == 8000 and full.id == 0


def test_hil_gps_units():
    g = _decoded(hil.hil_gps(100000, 47.3977, 8.5456, 488.5, (1.0, -1.0, 0.2), 0.5, 0.8, 12))
    assert (g.lat, g.lon, g.alt, g.eph, g.epv, g.fix_type) == (473977000, 85456000, 488500, 50, 80, 3)
    assert (g.vn, g.ve, g.vd, g.vel) == (100, -100, 20, 141) and g.cog == 31500


def test_nan_outputs_are_rejected():
    ok = mavlink.MAVLink_hil_actuator_controls_message(4000, [0.5] * 16, 129, 1)
    bad = mavlink.MAVLink_hil_actuator_controls_message(4000, [float("nan")] + [0.5] * 15, 129, 1)
    assert hil.outputs_of(ok) == Px4Outputs(4000, True, (0.5,) * 4)
    assert hil.outputs_of(bad) is None


def test_the_link_checks_every_answer_against_the_stamps_sent():
    """A PX4 stand-in on a real TCP connection: answers to stamps sent, a repeated one, one to a
    stamp never sent, a NaN, garbage: each counted, none taken for outputs but the good ones."""
    link = Px4SimulatorLink(("127.0.0.1", 0))
    client = socket.create_connection(link.server.getsockname())
    mav = mavlink.MAVLink(None, 9, 1)
    try:
        deadline = time.monotonic() + 5.0
        while not link.connected and time.monotonic() < deadline:
            link.receive(0)
        imu = hil.hil_sensor(4000, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0), None, None)

        def answer(t_us, value=0.5):
            client.sendall(mavlink.MAVLink_hil_actuator_controls_message(t_us, [value] * 16, 129, 1).pack(mav))

        def settle():
            time.sleep(0.1)
            link.receive(0)

        client.sendall(mavlink.MAVLink_heartbeat_message(0, 12, 0, 0, 0, 3).pack(mav))
        link.send(4000, [imu])
        assert link.answered(4000)  # not in lockstep before PX4's first answer
        answer(4000)
        settle()
        assert link.sys_id == 9 and link.in_lockstep and link.answered(4000) and not link.answered(8000)
        link.send(8000, [imu])
        answer(8000)
        answer(8000)  # repeated
        answer(16000)  # never sent
        answer(8000, float("nan"))
        client.sendall(b"\xfd\x09garbage-that-is-not-mavlink")
        settle()
        c = link.counts
        assert (c.sensors_sent, c.answers, c.repeated, c.unknown) == (2, 4, 1, 1)
        assert c.rejected >= 1 and link.outputs.motors == (0.5,) * 4
        client.close()
        settle()
        assert not link.connected and link.closed_at_us == 0
    finally:
        link.close()


def test_the_magnetometer_reads_the_field_it_was_given():
    s = MagSettings(noise_gauss=0.0)
    m = magnetometer_frd_gauss((1.0, 0.0, 0.0, 0.0), s, np.random.default_rng(0))
    assert math.degrees(math.atan2(m[1], m[0])) == pytest.approx(s.declination_deg)
    assert math.degrees(math.atan2(m[2], math.hypot(m[0], m[1]))) == pytest.approx(s.inclination_deg)
    # heading north-east by the declination: the field lies along the body's x axis
    m = magnetometer_frd_gauss(q_from_euler(0.0, 0.0, math.radians(s.declination_deg)), s, np.random.default_rng(0))
    assert abs(m[1]) < 1e-12


def test_the_barometer_is_the_standard_atmosphere():
    assert pressure_pa(0.0) == pytest.approx(101325.0)
    assert pressure_pa(489.75) == pytest.approx(95579.0, abs=2.0)  # PX4 SIH at its home, measured
    assert pressure_altitude_m(pressure_pa(1234.5)) == pytest.approx(1234.5, abs=1e-6)
    samples = [barometer_pa(488.0, BaroSettings(noise_pa=2.0), np.random.default_rng(k)) for k in range(400)]
    assert np.std(samples) == pytest.approx(2.0, rel=0.2)


def test_the_gnss_error_wanders_with_its_configured_spread():
    s = GnssSettings(horizontal_sigma_m=0.3, vertical_sigma_m=0.5, correlation_time_s=2.0, velocity_sigma_m_s=0.1)
    g = Gnss(s, np.random.default_rng(3))
    fixes = [g.fix((1.0, 2.0, -3.0), (0.0, 0.0, 0.0), 0.1) for _ in range(20000)]
    err = np.array([f.position_ned_m for f in fixes]) - (1.0, 2.0, -3.0)
    assert np.std(err, axis=0) == pytest.approx((0.3, 0.3, 0.5), rel=0.15)
    steps = np.abs(np.diff(err[:, 0]))
    assert np.mean(steps) < 0.35 * 0.3  # correlated: white noise would step 1.13 sigma on average


def test_a_stop_is_acted_on_while_px4s_answer_is_awaited():
    """A SIGTERM's flag (`should_stop`) ends the wait for PX4's answer to the period's HIL_SENSOR
    at once: PX4 answered once (so the SITL is in lockstep with it) and then fell silent, and the
    wait would otherwise last its answer timeout and count it."""
    scenario = load_scenario(ROOT / "configs" / "scenarios" / "square1.toml").on_ports(*sitl_port_bases(1))
    sim_port = free_port_block(1)
    scenario = replace(scenario, sim=scenario.sim.model_copy(update={"autopilot": "px4-hil"}),
                       network=scenario.network.model_copy(update={"px4_sim_port_base": sim_port}))
    stop = {"flag": False}
    fleet = Px4HilFleet(scenario, say=lambda text: None, answer_timeout_s=60.0, should_stop=lambda: stop["flag"])
    px4 = socket.create_connection(("127.0.0.1", sim_port))  # as PX4's simulator module connects
    px4.settimeout(5.0)
    mav = mavlink.MAVLink(None, 1, 1)
    try:
        deadline = time.monotonic() + 10.0
        while not fleet.all_connected and time.monotonic() < deadline:
            fleet.step()
        fleet.step()  # the first HIL_SENSOR: answered once, then nothing more
        sensor = None
        while sensor is None:
            sensor = next((m for m in mav.parse_buffer(px4.recv(65536)) or [] if m.get_type() == "HIL_SENSOR"), None)
        px4.sendall(mavlink.MAVLink_hil_actuator_controls_message(sensor.time_usec, [0.0] * 16, 0, 1).pack(mav))
        link = fleet.px4_links[0]
        while not link.in_lockstep and time.monotonic() < deadline:
            fleet.poll(0.05)
        assert link.in_lockstep
        fleet.step()  # answered: the next period's HIL_SENSOR goes out, and PX4 says nothing to it
        stop["flag"] = True
        fleet.step()
        assert link.counts.timeouts == 0  # the stop ended the wait, not its 60 s timeout
    finally:
        px4.close()
        fleet.close()
