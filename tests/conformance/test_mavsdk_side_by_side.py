"""MAVSDK (4.x, the native C++ core) against real PX4 v1.16 and against the SITL, on each one's
onboard/API link: health, GPS, a mission uploaded and flown with `start_mission`, `land()`."""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from gcs.px4 import Px4Instance
from sitl.geo import GeoReference
from tests.conformance.conftest import PX4_DIR, PX4_INSTANCE
from tests.system.conftest import SitlProcess

PX4_API_REMOTE_BASE = 14540  # PX4's onboard/API link sends to 14540 + instance


def wait_until(predicate, timeout_s: float, period_s: float = 0.1) -> float | None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if predicate():
            return time.monotonic() - t0
        time.sleep(period_s)
    return None


def vehicle_seconds_until(tel: Telemetry, predicate, timeout_s: float) -> float | None:
    """Seconds of the vehicle's own clock (its attitude's time_boot_ms) until predicate(), or
    None after timeout_s of ours: PX4's SIH runs lockstep, and starved of CPU its clock runs slow."""
    t0_us = tel.attitude_quaternion().timestamp_us
    if wait_until(predicate, timeout_s) is None:
        return None
    return (tel.attitude_quaternion().timestamp_us - t0_us) * 1e-6


def start_mission(mission: Mission, tel: Telemetry, tries: int = 3) -> bool:
    """start_mission() until the vehicle shows MISSION, as a careful MAVSDK script does: PX4
    checks the mission again when arming sets its home, and a start in that moment is refused
    ("Switching to Mission is currently not available", seen in half the runs beside a SITL
    starting up: MAVSDK's call still returns SUCCESS). True if it began within `tries`."""
    for _ in range(tries):
        mission.start_mission()
        if wait_until(lambda: tel.flight_mode() == FlightMode.MISSION, 1.0) is not None:
            return True
    return False


def fly(port: int):
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = mavsdk.first_autopilot(20.0)
        assert system is not None, "MAVSDK discovered no autopilot"
        tel, action, mission = Telemetry(system), Action(system), Mission(system)
        healthy = wait_until(tel.health_all_ok, 30.0) is not None
        # MAVSDK's GPS info is its default (NO_GPS, 0 satellites) until a GPS_RAW_INT has come:
        # on a busy machine that can be after health is ok (a fresh clone's suite read the default)
        wait_until(lambda: tel.gps_info().num_satellites > 0, 10.0)
        gps = tel.gps_info()
        home = tel.position()
        items = []
        here = GeoReference(home.latitude_deg, home.longitude_deg, 0.0)
        for n, e in [(15.0, 0.0), (15.0, 15.0), (0.0, 15.0)]:
            lat, lon = here.to_global(n, e)
            items.append(MissionItem(latitude_deg=lat, longitude_deg=lon,
                                     relative_altitude_m=5.0, speed_m_s=5.0, is_fly_through=False,
                                     gimbal_pitch_deg=math.nan, gimbal_yaw_deg=math.nan, loiter_time_s=math.nan,
                                     camera_photo_interval_s=math.nan, acceptance_radius_m=math.nan,
                                     yaw_deg=math.nan, camera_photo_distance_m=math.nan,
                                     camera_action=MissionItem.CameraAction.NONE,
                                     vehicle_action=MissionItem.VehicleAction.NONE))
        mission.upload_mission(MissionPlan(items))
        back = mission.download_mission()
        action.arm()
        started = start_mission(mission, tel)
        t_mission = vehicle_seconds_until(tel, mission.is_mission_finished, 90.0)
        action.land()
        t_land = vehicle_seconds_until(tel, lambda: not tel.armed(), 60.0)
        return (healthy, gps.fix_type.name, gps.num_satellites >= 6, len(back.mission_items), started), \
            t_mission, t_land
    finally:
        mavsdk.destroy()


@pytest.mark.slow
def test_mavsdk_flies_a_mission_the_same(tmp_path):
    px4 = Px4Instance(PX4_DIR, PX4_INSTANCE["mavsdk"], log_dir=tmp_path)
    sitl = SitlProcess(["--preflight", "1.0"], 1, tmp_path)
    try:
        px4.wait_ready()
        with ThreadPoolExecutor(2) as pool:
            (seen_px4, mission_px4, land_px4), (seen, mission, land) = pool.map(
                fly, [PX4_API_REMOTE_BASE + PX4_INSTANCE["mavsdk"], sitl.ports.onboard_remote])
    finally:
        px4.stop()
        sitl.stop()
    assert seen == seen_px4 == (True, "FIX_3D", True, 3, True)
    assert mission_px4 is not None and mission is not None
    assert land_px4 is not None and land is not None
    # by each vehicle's clock: the mission 20.5 s here, 31.8 s on PX4 (it limits jerk); landing 12.5 and 12.3 s
    times = f"mission {mission:.1f} s, PX4 {mission_px4:.1f} s; landing {land:.1f} s, PX4 {land_px4:.1f} s"
    assert mission == pytest.approx(mission_px4, rel=0.5) and land == pytest.approx(land_px4, rel=0.5), times
