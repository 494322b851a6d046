"""MAVSDK (4.x, the native C++ core) flies the SITL as it would fly PX4."""

from __future__ import annotations

import math
import threading
import time

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Attitude, Offboard
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

from tests.system.mavlink_udp import MavlinkUdp
from tests.polling import wait_until

pytestmark = pytest.mark.slow


class Client:
    """One MAVSDK instance listening where vehicle `index` of the SITL sends its API link."""

    def __init__(self, port: int):
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        self.system = self.mavsdk.first_autopilot(10.0)
        assert self.system is not None, "MAVSDK discovered no autopilot"
        self.telemetry = Telemetry(self.system)
        self.action = Action(self.system)
        self.param = Param(self.system)

    def close(self) -> None:
        self.mavsdk.destroy()


@pytest.fixture
def clients():
    made: list[Client] = []

    def make(port: int) -> Client:
        c = Client(port)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


def take_off(c: Client, altitude_m: float) -> None:
    assert wait_until(c.telemetry.health_all_ok, 10.0), "health never all OK"
    c.action.arm()
    assert wait_until(c.telemetry.armed, 3.0)
    c.action.takeoff()
    assert wait_until(lambda: c.telemetry.position().relative_altitude_m > altitude_m - 0.3, 15.0)


def test_single_vehicle_full_flight(sitl, clients):
    sim = sitl()
    c = clients(sim.ports.onboard_remote)
    tel = c.telemetry
    assert c.system.get_system_id() == 1

    # health from SYS_STATUS + HOME_POSITION, telemetry streams
    assert wait_until(tel.health_all_ok, 10.0)
    h = tel.health()
    assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok and h.is_magnetometer_calibration_ok
    assert h.is_local_position_ok and h.is_global_position_ok and h.is_home_position_ok and h.is_armable
    pos = tel.position()
    assert pos.latitude_deg == pytest.approx(47.397742, abs=1e-6) and pos.relative_altitude_m == pytest.approx(0.0, abs=0.05)
    assert abs(tel.attitude_euler().roll_deg) < 0.1
    assert tel.landed_state() == LandedState.ON_GROUND

    # parameters through MAVSDK (integers bytewise, as for PX4)
    assert c.param.get_param_int("COM_OBL_RC_ACT") == 0
    c.param.set_param_int("COM_OBL_RC_ACT", 4)  # offboard loss -> land
    assert c.param.get_param_int("COM_OBL_RC_ACT") == 4
    assert c.param.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
    takeoff_alt = c.param.get_param_float("MIS_TAKEOFF_ALT")

    # arm, take off to the takeoff altitude, then hold
    take_off(c, takeoff_alt)
    assert wait_until(lambda: tel.flight_mode() == FlightMode.HOLD, 5.0)
    time.sleep(1.0)
    assert tel.position().relative_altitude_m == pytest.approx(takeoff_alt, abs=0.15)
    assert tel.landed_state() == LandedState.IN_AIR

    # offboard attitude: tilt and lift as commanded
    texts: list[tuple[float, str]] = []
    lock = threading.Lock()

    def on_text(st, _):
        with lock:
            texts.append((time.monotonic(), st.text))

    tel.subscribe_status_text(on_text)
    offboard = Offboard(c.system)
    hover = c.param.get_param_float("MPC_THR_HOVER")
    offboard.set_attitude(Attitude(10.0, -5.0, 0.0, min(1.0, 1.12 * hover)))
    offboard.start()
    assert wait_until(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 3.0)
    alt0 = tel.position().relative_altitude_m
    time.sleep(2.0)
    att = tel.attitude_euler()
    assert att.roll_deg == pytest.approx(10.0, abs=1.0)
    assert att.pitch_deg == pytest.approx(-5.0, abs=1.0)
    assert tel.position().relative_altitude_m > alt0 + 0.5

    # stop the setpoints: the failsafe (land) must take over after COM_OF_LOSS_T
    offboard.destroy()
    stopped = time.monotonic()
    assert wait_until(lambda: any("offboard signal lost" in t for _, t in texts), 3.0)
    with lock:
        t_failsafe = next(t for t, text in texts if "offboard signal lost" in text)
    # after the stream stopped, not at once (how long after, COM_OF_LOSS_T on the simulated
    # clock, is tests/unit/test_autopilot.py's: wall time here depends on the machine's load)
    assert t_failsafe - stopped > 0.5
    assert wait_until(lambda: tel.flight_mode() == FlightMode.LAND, 2.0)

    # land lands and disarms
    c.action.land()
    assert wait_until(lambda: tel.landed_state() == LandedState.ON_GROUND, 20.0)
    assert wait_until(lambda: not tel.armed(), 5.0)
    assert tel.position().relative_altitude_m == pytest.approx(0.0, abs=0.05)


def test_two_vehicles_two_mavsdk_and_a_ground_station(sitl, clients):
    sim = sitl("--vehicles", "2", n=2)
    gcs = MavlinkUdp(bind=("127.0.0.1", sim.ports.gcs_remote))
    try:
        a = clients(sim.ports.onboard_remote)
        b = clients(sim.ports.onboard_remote + 1)
        assert a.system.get_system_id() == 1 and b.system.get_system_id() == 2

        errors = []

        def guarded(c):
            try:
                take_off(c, 2.5)
            except BaseException as exc:  # noqa: BLE001 - reported below
                errors.append(exc)

        flights = [threading.Thread(target=guarded, args=(c,)) for c in (a, b)]
        for t in flights:
            t.start()
        for t in flights:
            t.join(40.0)
        assert not errors, errors

        # each flies its own vehicle: both in the air, 2 m apart (the grid)
        pa, pb = a.telemetry.position(), b.telemetry.position()
        assert pa.relative_altitude_m > 2.0 and pb.relative_altitude_m > 2.0
        dy = (pb.longitude_deg - pa.longitude_deg) * math.cos(math.radians(pa.latitude_deg)) * 111_195.0
        assert dy == pytest.approx(2.0, abs=0.2)

        # the ground station on the GCS port sees both system ids, armed and flying
        gcs.poll(0.0)  # drop what queued up while they took off
        heartbeats = [m for m in gcs.collect(2.5) if m.get_type() == "HEARTBEAT"]
        ids = {m.get_srcSystem() for m in heartbeats}
        assert ids == {1, 2}
        assert all(m.base_mode & 128 for m in heartbeats)  # MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        gcs.close()


def test_offboard_position_velocity_and_rate_apis(sitl, clients):
    from mavsdk.plugins.offboard import AttitudeRate, PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw

    sim = sitl()
    c = clients(sim.ports.onboard_remote)
    tel = c.telemetry
    take_off(c, 2.5)
    off = Offboard(c.system)

    # position: MAVSDK's set_position_ned (SET_POSITION_TARGET_LOCAL_NED, position + yaw)
    off.set_position_ned(PositionNedYaw(3.0, -2.0, -4.0, 90.0))
    off.start()

    def near(n, e, d):
        p = tel.position_velocity_ned().position
        return abs(p.north_m - n) < 0.1 and abs(p.east_m - e) < 0.1 and abs(p.down_m - d) < 0.1

    assert wait_until(lambda: near(3.0, -2.0, -4.0), 15.0)
    assert wait_until(lambda: abs(tel.heading().heading_deg - 90.0) < 2.0, 5.0)

    # velocity in NED
    off.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))
    assert wait_until(lambda: abs(tel.position_velocity_ned().velocity.east_m_s - 1.0) < 0.05, 8.0)

    # velocity in the body frame (MAV_FRAME_BODY_NED): forward while facing east is east
    off.set_velocity_body(VelocityBodyYawspeed(0.8, 0.0, 0.0, 0.0))
    assert wait_until(lambda: abs(tel.position_velocity_ned().velocity.east_m_s - 0.8) < 0.05
                      and abs(tel.position_velocity_ned().velocity.north_m_s) < 0.05, 8.0)

    # body rates + thrust (SET_ATTITUDE_TARGET with the attitude ignored)
    hover = c.param.get_param_float("MPC_THR_HOVER")
    off.set_attitude_rate(AttitudeRate(0.0, 0.0, 30.0, hover))
    assert wait_until(lambda: abs(math.degrees(tel.attitude_angular_velocity_body().yaw_rad_s) - 30.0) < 3.0, 5.0)
    off.stop()
    assert wait_until(lambda: tel.flight_mode() == FlightMode.HOLD, 3.0)
