"""Real PX4 v1.16 flying on the project's physics through PX4's simulator interface
(`sitl run --autopilot px4-hil`; docs/px4.md): MAVSDK takes it off, holds, flies an offboard
square and lands it, the SITL's truth judges; the lockstep answers every HIL_SENSOR once.
Then tether3 with three real PX4 and the companion (`gcs run --autopilot px4-hil`)."""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, PositionNedYaw
from mavsdk.plugins.telemetry import Telemetry

from gcs.px4 import Px4Instance
from gcs.px4_hil_run import SIM_PORT_BASE, px4_env, px4_parameters, run_px4_hil
from gcs.px4_run import ONBOARD_REMOTE_BASE
from tests.conformance.conftest import PX4_DIR
from tests.polling import wait_until
from tests.system.conftest import SitlProcess

ROOT = Path(__file__).resolve().parents[2]
SPEED = 2.0  # the SITL's pace (PX4 follows in lockstep; 1.98 measured for tether3)
INSTANCE = 9  # PX4 instance (TCP 4569, UDP 14589 -> 14549) apart from the other conformance tests'
TETHER3 = ROOT / "configs" / "scenarios" / "tether3.toml"
#: one vehicle with an RTK-class receiver: the hold judged against the truth is then PX4's
#: control on this physics, not its GNSS error (the default receiver's 0.15 m vertical error,
#: correlated over 10 s, is a 0.15 m height offset of PX4's hold: measured)
RTK_SCENARIO = """name = "rtk1"
[[vehicles]]
model = "paper000_quad"
start_ned_m = [0.0, 0.0, 0.0]
[sensors.gnss]
horizontal_sigma_m = 0.02
vertical_sigma_m = 0.03
eph_m = 0.05
epv_m = 0.08
"""


def truth_rows(path: Path) -> list[dict]:
    with open(path) as f:
        return [{k: float(v) for k, v in row.items() if v != ""} for row in csv.DictReader(f)]


def longest(rows: list[dict], inside) -> float:
    """The longest stretch of simulated time [s] the rows stay inside."""
    best, start = 0.0, None
    for r in rows:
        if inside(r):
            start = r["t_s"] if start is None else start
            best = max(best, r["t_s"] - start)
        else:
            start = None
    return best


@pytest.fixture
def px4_on_sitl(tmp_path):
    """The SITL's default vehicle flown by a real PX4 (instance INSTANCE), both stopped after."""
    scenario = tmp_path / "rtk1.toml"
    scenario.write_text(RTK_SCENARIO)
    sitl = SitlProcess([str(scenario), "--speedup", f"{SPEED:g}", "--autopilot", "px4-hil", "--px4-sim-port-base", str(SIM_PORT_BASE + INSTANCE),
                        "--truth-log", str(tmp_path / "truth.csv"), "--manifest", str(tmp_path / "sitl.json")],
                       1, tmp_path)
    (vehicle,) = px4_parameters(scenario)
    px4 = Px4Instance(PX4_DIR, INSTANCE, env=px4_env(vehicle), log_dir=tmp_path)
    yield sitl, px4
    px4.stop()
    sitl.stop()


def test_real_px4_takes_off_holds_flies_a_square_and_lands_on_the_projects_physics(px4_on_sitl, tmp_path):
    sitl, px4 = px4_on_sitl
    px4.wait_ready()
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        mavsdk.add_any_connection(f"udpin://127.0.0.1:{ONBOARD_REMOTE_BASE + INSTANCE}")
        system = mavsdk.first_autopilot(20.0)
        assert system is not None, "MAVSDK found no PX4"
        tel, action = Telemetry(system), Action(system)
        assert wait_until(tel.health_all_ok, 30.0), "PX4 never healthy on the project's sensors"
        action.set_takeoff_altitude(2.5)
        action.arm()
        action.takeoff()
        assert wait_until(lambda: tel.position().relative_altitude_m > 2.3, 20.0)
        time.sleep(15.0 / SPEED)  # settle, then hold for 10 s (judged from the truth log below)
        off = Offboard(system)
        corners = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0)]
        off.set_position_ned(PositionNedYaw(0.0, 0.0, -2.5, 0.0))
        off.start()
        for n, e in corners:
            off.set_position_ned(PositionNedYaw(n, e, -2.5, 0.0))

            def there(n=n, e=e):
                p = tel.position_velocity_ned().position
                return math.hypot(p.north_m - n, p.east_m - e) < 0.2 and abs(p.down_m + 2.5) < 0.2
            assert wait_until(there, 20.0), f"PX4 never reached the corner ({n}, {e})"
        off.stop()
        action.land()
        assert wait_until(lambda: not tel.armed(), 40.0), "PX4 did not land and disarm"
    finally:
        mavsdk.destroy()
    px4.stop()
    assert sitl.stop() == 0
    rows = [r for r in truth_rows(tmp_path / "truth.csv") if r["sysid"] == INSTANCE + 1]
    z = [(r["t_s"], -r["z_ned_m"]) for r in rows]
    top = max(h for _, h in z)
    assert 2.3 < top < 2.8 and z[-1][1] < 0.05  # flew at the altitude asked, ended on the ground
    # the hold before the square: at least 10 s within 0.2 m of 2.5 m and of the spot it took off from
    before = [r for r in rows if r["t_s"] < next(q["t_s"] for q in rows if q["x_ned_m"] > 1.0)]
    held = {"height": longest(before, lambda r: abs(-r["z_ned_m"] - 2.5) < 0.2),
            "spot": longest(before, lambda r: math.hypot(r["x_ned_m"], r["y_ned_m"]) < 0.2 and r["z_ned_m"] < -2.0)}
    assert min(held.values()) >= 10.0, f"held for {held} s only"
    # the square's far corner, in the world the physics flew
    assert max(r["x_ned_m"] for r in rows) > 3.7 and max(r["y_ned_m"] for r in rows) > 3.7
    manifest = json.loads((tmp_path / "sitl.json").read_text())
    lock = manifest["vehicles"][0]["px4_lockstep"]
    assert manifest["vehicle_sysids"] == [INSTANCE + 1]
    assert lock["repeated"] == lock["skipped"] == lock["unknown"] == lock["timeouts"] == lock["rejected"] == 0
    assert lock["sensors_sent"] - 1000 < lock["answers"] <= lock["sensors_sent"]  # PX4 boots for ~1000 of them


@pytest.mark.slow
def test_tether3_with_three_real_px4_carries_the_payload(tmp_path):
    """Paper 000's transport, the companion unchanged, three real PX4 on the project's physics,
    cables and payload. In real time: three PX4, the SITL and the companion share 2 cores with
    the rest of the suite, and the companion (in lockstep with no one: PX4 answers in real
    time) must keep up (at x2 under the suite's load the SITL fell to x1.26 and the payload's
    error grew from 0.09 m alone to 0.74 m, one run each)."""
    result = run_px4_hil(TETHER3, tmp_path / "run", timeout_s=300.0, instance_base=1, speed=1.0)
    s = result.summary
    assert s["companion_exit_code"] == 0 and s["sitl_exit_code"] == 0, (tmp_path / "run" / "companion.log").read_text()
    assert all(c["repeated"] == c["skipped"] == c["timeouts"] == 0 for c in s["px4_lockstep"])
    assert s["payload"]["pos_rms_error_m"] < 0.5 and s["payload"]["airborne_while_carried"]
    assert [v["sysid"] for v in s["vehicles"]] == [2, 3, 4]
