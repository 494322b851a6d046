"""The companion's link layer: topics come out converted, bad messages are rejected and counted."""

import math
import os
import struct
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightstack.link.mavlink_link import MavlinkLink, parse_url
from flightstack.topics import ImuSample, ParamValue, PoseMeasurement, VehicleStatus
from gcs.ports import free_port_block

NAN = float("nan")


@pytest.fixture
def link():
    port, mocap = free_port_block(1), free_port_block(1)
    lk = MavlinkLink([f"udpin://127.0.0.1:{port}", f"udpin://127.0.0.1:{mocap}"], ["vehicle 0", "mocap"], 245, 191)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield lk, tx, ("127.0.0.1", port), ("127.0.0.1", mocap)
    tx.close()
    lk.close()


def frame(msg, sys_id=1, comp_id=1):
    return msg.pack(mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id))


def receive(lk, n_expected_datagrams_s=0.2):
    out = []
    end = time.monotonic() + n_expected_datagrams_s
    while time.monotonic() < end:
        out += lk.poll(0.05)
    return out


def test_topics_are_decoded_into_enu_flu(link):
    lk, tx, vehicle, mocap = link
    tx.sendto(frame(mavlink.MAVLink_heartbeat_message(2, 12, 128 | 1, 6 << 16, 4, 3)), vehicle)
    tx.sendto(frame(mavlink.MAVLink_highres_imu_message(4000, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0, 0)), vehicle)
    wire = struct.unpack("<f", struct.pack("<i", 4))[0]
    tx.sendto(frame(mavlink.MAVLink_param_value_message(b"COM_OBL_RC_ACT", wire, mavlink.MAV_PARAM_TYPE_INT32, 50, 3)), vehicle)
    cov = [0.0] * 21
    for k, var in zip((0, 6, 11, 15, 18, 20), (1e-6, 1e-6, 1e-6, 3e-6, 3e-6, 3e-6)):
        cov[k] = var
    tx.sendto(frame(mavlink.MAVLink_att_pos_mocap_message(8000, (1, 0, 0, 0), 1.0, 2.0, -3.0, cov), 2, 25), mocap)
    got = {type(r.topic): r for r in receive(lk)}
    hb = got[VehicleStatus].topic
    assert hb.armed and hb.main_mode == 6
    imu = got[ImuSample].topic
    assert imu.t_s == pytest.approx(0.004)
    assert imu.accel_flu_m_s2 == pytest.approx([0.1, -0.2, 9.8], abs=1e-6)  # FRD -> FLU
    assert imu.gyro_flu_rad_s == pytest.approx([0.01, -0.02, -0.03], abs=1e-6)
    assert got[ParamValue].topic == ParamValue("COM_OBL_RC_ACT", 4.0)  # bytewise integer
    pose = got[PoseMeasurement].topic
    assert (pose.sys_id, pose.part) == (2, 0)
    assert pose.position_enu_m == pytest.approx([2.0, 1.0, 3.0])  # NED -> ENU
    assert pose.position_var_m2 == pytest.approx(1e-6) and pose.attitude_var_rad2 == pytest.approx(3e-6)
    assert lk.endpoints[0].newest_stamp_ms == 4  # the IMU's stamp, for lockstep answers
    assert not any("rejected" in k or "malformed" in k for k in lk.counters)


def test_bad_messages_are_rejected_and_counted(link):
    lk, tx, vehicle, mocap = link
    tx.sendto(b"\xfd\x10garbage that is not mavlink", vehicle)
    tx.sendto(bytes(range(256)), vehicle)
    tx.sendto(frame(mavlink.MAVLink_highres_imu_message(4000, NAN, 0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)), vehicle)
    tx.sendto(frame(mavlink.MAVLink_highres_imu_message(4000, 1e9, 0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)), vehicle)
    tx.sendto(frame(mavlink.MAVLink_att_pos_mocap_message(8000, (2, 0, 0, 0), 1.0, 2.0, -3.0, [NAN] * 21), 2, 25), mocap)
    tx.sendto(frame(mavlink.MAVLink_att_pos_mocap_message(8000, (1, 0, 0, 0), math.inf, 2.0, -3.0, [NAN] * 21), 2, 25), mocap)
    tx.sendto(frame(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3), 1, 190), vehicle)  # not an autopilot
    got = receive(lk)
    assert got == []
    c = lk.counters
    assert c["vehicle 0: malformed"] >= 2
    assert sum(v for k, v in c.items() if k.startswith("vehicle 0: rejected HIGHRES_IMU")) == 2
    assert sum(v for k, v in c.items() if k.startswith("mocap: rejected ATT_POS_MOCAP")) == 2
    assert sum(v for k, v in c.items() if k.startswith("vehicle 0: rejected HEARTBEAT")) == 1


def test_a_serial_line_joined_mid_frame_counts_the_cut_frame_apart_from_malformed_ones():
    """A companion that opens the line while the autopilot talks starts inside a frame: those
    bytes are the joining; a frame cut after the first whole one is malformed."""
    master, slave = os.openpty()
    lk = MavlinkLink([f"serial://{os.ttyname(slave)}:921600"], ["vehicle 0"], 245, 191)
    try:
        hb = frame(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))
        os.write(master, hb[7:] + hb)  # the tail of a frame, then a whole one
        got = receive(lk)
        assert [type(r.topic) for r in got] == [VehicleStatus]
        assert lk.counters["vehicle 0: bytes before the first frame"] == len(hb) - 7
        assert "vehicle 0: malformed" not in lk.counters
        os.write(master, hb[:9] + b"\x00" * 30 + hb)  # a frame cut short, then a whole one
        got = receive(lk)
        assert [type(r.topic) for r in got] == [VehicleStatus]
        assert lk.counters["vehicle 0: malformed"] >= 1
    finally:
        lk.close()
        os.close(master)
        os.close(slave)


def test_connection_urls():
    assert parse_url("udpin://0.0.0.0:14540") == ("udpin", ("0.0.0.0", 14540))
    assert parse_url("udpout://10.0.0.2:14557") == ("udpout", ("10.0.0.2", 14557))
    for bad in ("tcp://1.2.3.4:5", "udpin://:14540", "udpin://host:99999", "14540"):
        with pytest.raises(ValueError):
            parse_url(bad)


def test_companion_config_errors_name_the_field(tmp_path):
    from flightstack import config

    p = tmp_path / "s.toml"
    p.write_text("[[vehicles]]\n[companion.controller]\nkp = [1, 2]\n")
    with pytest.raises(config.ConfigError, match=r"companion.controller.kp = \[1, 2\]: wrong length \(a list of 3"):
        config.load(p)
    p.write_text("[[vehicles]]\n[companion]\ncontrol_rate_hz = 5000\n")
    with pytest.raises(config.ConfigError, match=r"companion.control_rate_hz = 5000: out of range \(allowed 10 .. 1000 Hz\)"):
        config.load(p)
    p.write_text("[[vehicles]]\n[[vehicles]]\nstart_ned_m = [0, 2, 0]\n[network]\nonboard_remote_base = 15000\n")
    cfg = config.load(p)
    assert cfg.connections == ("udpin://127.0.0.1:15000", "udpin://127.0.0.1:15001")
    assert cfg.mocap == "udpin://127.0.0.1:14620"
