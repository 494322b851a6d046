"""Ground tools on the GCS link: a pymavlink ground station (our small link) and MAVProxy."""

from __future__ import annotations

import csv
import os
import struct
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

pytestmark = pytest.mark.slow


@pytest.fixture
def gcs_for(request):
    links: list[MavlinkUdp] = []

    def make(sim) -> MavlinkUdp:
        link = MavlinkUdp(bind=("127.0.0.1", sim.ports.gcs_remote))
        links.append(link)
        assert link.wait_for(lambda m: m.get_type() == "HEARTBEAT", 5.0) is not None
        return link

    yield make
    for link in links:
        link.close()


def param_value(m) -> float:
    """Decode a PARAM_VALUE as PX4 sends it (integers bytewise)."""
    if m.param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<i", struct.pack("<f", m.param_value))[0]
    return m.param_value


def name_of(m) -> str:
    return m.param_id if isinstance(m.param_id, str) else m.param_id.decode()


def test_parameter_download_set_and_read_back(sitl, gcs_for):
    sim = sitl()
    gcs = gcs_for(sim)
    gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
    values = {}
    count = None
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and (count is None or len(values) < count):
        for m in gcs.poll(0.2):
            if m.get_type() == "PARAM_VALUE":
                count = m.param_count
                values[m.param_index] = (name_of(m), param_value(m))
    assert count is not None and count > 40
    assert sorted(values) == list(range(count))  # every index arrived
    names = {n: v for n, v in values.values()}
    assert names["MAV_SYS_ID"] == 1 and names["COM_OF_LOSS_T"] == pytest.approx(1.0)
    assert names["VEH_MASS"] == pytest.approx(1.0) and 0.1 < names["MPC_THR_HOVER"] < 0.9

    # set a float and read it back
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 4.25, mavlink.MAV_PARAM_TYPE_REAL32))
    echo = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and name_of(m) == "MIS_TAKEOFF_ALT", 2.0)
    assert echo is not None and param_value(echo) == pytest.approx(4.25)
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    back = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and name_of(m) == "MIS_TAKEOFF_ALT", 2.0)
    assert param_value(back) == pytest.approx(4.25)

    # an integer, bytewise, read back by index
    wire = struct.unpack("<f", struct.pack("<i", 5))[0]
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", wire, mavlink.MAV_PARAM_TYPE_INT32))
    gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and name_of(m) == "COM_OBL_RC_ACT", 2.0)
    index = next(i for i, (n, _) in values.items() if n == "COM_OBL_RC_ACT")
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"", index))
    back = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == index, 2.0)
    assert param_value(back) == 5

    # outside PX4's advisory range: stored, as PX4 does, with a warning
    seen = []
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 500.0, mavlink.MAV_PARAM_TYPE_REAL32))
    echo = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and name_of(m) == "MIS_TAKEOFF_ALT", 2.0, seen)
    assert param_value(echo) == pytest.approx(500.0)
    text = next((m for m in seen if m.get_type() == "STATUSTEXT"), None) or gcs.wait_for(
        lambda m: m.get_type() == "STATUSTEXT", 2.0
    )
    assert text is not None and text.text.startswith("MIS_TAKEOFF_ALT=500 outside its range 0.5..80")

    # a hard range (the SITL's own airframe model): refused, the old value echoed, the reason announced
    seen = []
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"VEH_MASS", -3.0, mavlink.MAV_PARAM_TYPE_REAL32))
    echo = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and name_of(m) == "VEH_MASS", 2.0, seen)
    assert param_value(echo) == pytest.approx(1.0)
    text = next((m for m in seen if m.get_type() == "STATUSTEXT"), None) or gcs.wait_for(
        lambda m: m.get_type() == "STATUSTEXT", 2.0
    )
    assert text is not None and text.text == "VEH_MASS=-3 outside 0.01..1000"


def test_connect_handshake_as_qgroundcontrol_does(sitl, gcs_for):
    sim = sitl()
    gcs = gcs_for(sim)
    gcs.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
    seen = []
    ack = gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 2.0, seen)
    assert ack.command == mavlink.MAV_CMD_REQUEST_MESSAGE and ack.result == mavlink.MAV_RESULT_ACCEPTED
    version = gcs.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION", 2.0, seen)
    for cap in ("MAVLINK2", "PARAM_ENCODE_BYTEWISE", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED", "MISSION_INT"):
        assert version.capabilities & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{cap}")

    gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, mavlink.MAV_MISSION_TYPE_FENCE))
    count = gcs.wait_for(lambda m: m.get_type() == "MISSION_COUNT", 2.0)
    assert count.count == 0 and count.mission_type == mavlink.MAV_MISSION_TYPE_FENCE

    # TIMESYNC request answered with simulated time
    gcs.send(mavlink.MAVLink_timesync_message(0, 123456789))
    reply = gcs.wait_for(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == 123456789, 2.0)
    assert reply is not None and reply.tc1 > 0

    # SET_MESSAGE_INTERVAL on this link: ATTITUDE at 50 Hz, then stopped
    gcs.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 20000, 0, 0, 0, 0, 0))
    ack = gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 2.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.poll(0.0)
    n = sum(m.get_type() == "ATTITUDE" for m in gcs.collect(1.0))
    assert 40 <= n <= 60
    gcs.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, -1, 0, 0, 0, 0, 0))
    gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 2.0)
    gcs.poll(0.0)
    assert not any(m.get_type() == "ATTITUDE" for m in gcs.collect(0.5))

    # an unknown command is UNSUPPORTED; an unknown mode is DENIED
    gcs.send(mavlink.MAVLink_command_long_message(1, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0))
    ack = gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 31337, 2.0)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    gcs.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 42, 0, 0, 0, 0, 0))
    ack = gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_SET_MODE, 2.0)
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_garbage_on_the_wire_is_counted_and_harmless(sitl, gcs_for, tmp_path):
    truth = tmp_path / "truth.csv"
    sim = sitl("--truth-log", str(truth))
    gcs = gcs_for(sim)
    rng = __import__("random").Random(7)
    for _ in range(200):
        gcs.send_raw(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    # a well-formed arm for another vehicle, and a setpoint full of NaN
    gcs.send(mavlink.MAVLink_command_long_message(7, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    nan = float("nan")
    gcs.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (nan, 0, 0, 0), 0, 0, 0, 0.5))
    time.sleep(0.5)
    gcs.poll(0.0)
    status = gcs.wait_for(lambda m: m.get_type() == "SYS_STATUS", 3.0)
    assert status.errors_comm >= 3 and status.errors_count1 >= 1 and status.errors_count2 >= 1
    beat = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", 2.0)
    assert not beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert sim.stop() == 0
    # the truth (not the noisy estimate): the vehicle never moved
    rows = list(csv.DictReader(truth.open()))
    assert len(rows) > 50
    assert all(float(r[k]) == 0.0 for r in rows for k in ("x_ned_m", "y_ned_m", "z_ned_m", "vz_ned_m_s"))


def test_mavproxy_headless_reports_the_mode(sitl, tmp_path):
    sim = sitl()
    log = tmp_path / "mavproxy.out"
    mavproxy = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, mavproxy, f"--master=udpin:127.0.0.1:{sim.ports.gcs_remote}", "--non-interactive",
             f"--state-basedir={tmp_path}", "--logfile", str(tmp_path / "mav.tlog")],
            stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=tmp_path,
        )
    api = MavlinkUdp(bind=("127.0.0.1", sim.ports.onboard_remote))
    try:
        deadline = time.monotonic() + 20.0
        while "Mode LOITER" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        text = log.read_text()
        assert "Detected vehicle 1:1" in text and "Mode LOITER" in text, text
        # switch mode from another client: MAVProxy follows it through the heartbeat
        api.wait_for(lambda m: m.get_type() == "HEARTBEAT", 5.0)
        api.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0))
        ack = api.wait_for(lambda m: m.get_type() == "COMMAND_ACK", 2.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 5.0
        while "Mode POSCTL" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert "Mode POSCTL" in log.read_text(), log.read_text()
    finally:
        api.close()
        proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
