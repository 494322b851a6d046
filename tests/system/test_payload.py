"""The payload over MAVLink: its own system on the GCS port, a mocap body, cable sensors; lifted by three vehicles."""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs" / "scenarios" / "payload3_hover.toml"
G = 9.80665


def test_three_vehicles_lift_the_payload_and_its_sensors_report_it(sitl, tmp_path):
    truth = tmp_path / "truth.csv"
    sim = sitl(str(SCENARIO), "--speedup", "2", "--truth-log", str(truth), n=3)
    p = sim.ports
    gcs = MavlinkUdp(bind=("127.0.0.1", p.gcs_remote))
    mocap = MavlinkUdp(bind=("127.0.0.1", p.mocap_remote))
    apis = [MavlinkUdp(bind=("127.0.0.1", p.onboard_remote + i)) for i in range(3)]
    try:
        seen = gcs.collect(1.5)
        payload_beats = [m for m in seen if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 4]
        assert payload_beats and payload_beats[0].autopilot == mavlink.MAV_AUTOPILOT_INVALID
        assert any(m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == 4 for m in seen)
        bodies = {(m.get_srcSystem(), m.get_srcComponent()) for m in mocap.collect(0.3) if m.get_type() == "ATT_POS_MOCAP"}
        assert bodies == {(1, 25), (2, 25), (3, 25), (4, 25)}

        for a in apis:
            assert a.wait_for(lambda m: m.get_type() == "HEARTBEAT", 3.0) is not None
            a.send(mavlink.MAVLink_command_long_message(0, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        for a in apis:
            assert a.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 2.0).result == mavlink.MAV_RESULT_ACCEPTED
            a.send(mavlink.MAVLink_command_long_message(0, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, math.nan))
        time.sleep(9.0)  # 18 s simulated: take off, lift the payload, settle
        # cable direction and load cell of vehicle 1's cable (k = 0), against the truth
        apis[0].poll(0.0)
        msgs = apis[0].collect(0.5)
        dirs = [m for m in msgs if m.get_type() == "DEBUG_VECT" and m.name == "CABLE0"]
        cells = [m for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "TENSION0"]
        assert len(dirs) >= 20 and len(cells) >= 10  # 100 Hz and 50 Hz at x2 for 0.5 s
    finally:
        for link in (gcs, mocap, *apis):
            link.close()
    assert sim.stop() == 0
    table = {}
    for r in csv.DictReader(truth.open()):
        table[(round(float(r["t_s"]) * 1000), int(r["sysid"]))] = r

    def position(row):
        return np.array([float(row[k]) for k in ("x_ned_m", "y_ned_m", "z_ned_m")])

    # the load cell reads the truth's tension (its noise is 0.02 N)
    pairs = [(c.value, float(table[(c.time_boot_ms, 1)]["tension_n"])) for c in cells if (c.time_boot_ms, 1) in table]
    assert len(pairs) >= 5
    assert all(abs(a - b) < 0.1 for a, b in pairs) and np.mean([b for _, b in pairs]) > 1.0
    # the direction sensor's unit vector (body FRD) points from the vehicle to the payload
    checked = 0
    for m in dirs:
        t_ms = m.time_usec // 1000
        if (t_ms, 1) not in table:
            continue
        v, pl = table[(t_ms, 1)], table[(t_ms, 4)]
        d = position(pl) - position(v)
        w, x, y, z = (float(v[k]) for k in ("qw", "qx", "qy", "qz"))
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        assert np.array([m.x, m.y, m.z]) == pytest.approx(R.T @ d / np.linalg.norm(d), abs=0.04)  # 0.5 deg noise
        checked += 1
    assert checked >= 5
    # lifted, and the cables carry the payload: over the last 2 s the vertical parts of the three
    # tensions average m_p g (the payload's mean acceleration is ~0)
    t_end = max(t for t, _ in table)
    vertical = []
    for t in range(t_end - 2000, t_end + 1, 20):
        if (t, 4) not in table:
            continue
        p4 = position(table[(t, 4)])
        assert p4[2] < -1.0
        total = 0.0
        for s in (1, 2, 3):
            d = position(table[(t, s)]) - p4
            total += float(table[(t, s)]["tension_n"]) * (-d[2] / np.linalg.norm(d))
        vertical.append(total)
    assert np.mean(vertical) == pytest.approx(0.5 * G, rel=0.02)
