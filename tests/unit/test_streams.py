"""Telemetry encoders: what goes on the wire decodes to what the vehicle is doing."""

import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink
from pymavlink.generator.mavcrc import x25crc

from sitl.autopilot import modes
from sitl.mavlink import streams
from sitl.mavlink.rates import DEFAULT_RATES_HZ, LinkKind, StreamSchedule


def parse(frame: bytes):
    m = mavlink.MAVLink(None).parse_buffer(frame)
    assert m and len(m) == 1
    return m[0]


def pack(msg) -> bytes:
    return msg.pack(mavlink.MAVLink(None, srcSystem=3, srcComponent=1))


def test_protocol_version_frame_is_valid_mavlink2():
    frame = pack(streams.protocol_version())
    assert frame[0] == 0xFD
    length = frame[1]
    msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    assert msg_id == 300 and frame[5] == 3 and frame[6] == 1
    payload = frame[10 : 10 + length] + bytes(22 - length)  # MAVLink 2 trims trailing zeros
    assert struct.unpack("<HHH", payload[:6]) == (200, 100, 200)
    # CRC over header+payload plus the CRC extra of the PROTOCOL_VERSION definition
    crc = x25crc(frame[1 : 10 + length])
    crc.accumulate(bytes([217]))
    assert struct.unpack("<H", frame[10 + length : 12 + length])[0] == crc.crc


def test_heartbeat_base_mode_is_px4_v1_16s():
    """The values measured on PX4 v1.16 SIH (the conformance suite compares them live); pymavlink
    names every mode but OFFBOARD, which lacks the AUTO flag on real PX4 too."""
    from pymavlink import mavutil

    measured = {modes.MANUAL: 0x51, modes.STABILIZED: 0x51, modes.ALTCTL: 0x51, modes.POSCTL: 0x51,
                modes.ACRO: 0x41, modes.AUTO_TAKEOFF: 0x1D, modes.AUTO_LOITER: 0x1D, modes.AUTO_MISSION: 0x1D,
                modes.AUTO_RTL: 0x1D, modes.AUTO_LAND: 0x1D, modes.OFFBOARD: 0x01}
    for mode, disarmed in measured.items():
        assert modes.base_mode(mode, armed=False) == disarmed, mode.name
        assert modes.base_mode(mode, armed=True) == disarmed | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if mode != modes.OFFBOARD:
            assert mavutil.interpret_px4_mode(disarmed, mode.custom_mode) == mode.name.removeprefix("AUTO.")
    assert modes.base_mode(modes.OFFBOARD, armed=True, offboard_attitude=True) == 0x91
    assert modes.OFFBOARD.custom_mode == 6 << 16
    assert modes.AUTO_LAND.custom_mode == (6 << 24) | (4 << 16)


@pytest.mark.parametrize("kind", list(LinkKind))
def test_default_rates_over_ten_seconds(kind):
    sched = StreamSchedule(kind)
    counts = {}
    for t_us in range(0, 10_000_000, 4000):  # 250 Hz control ticks
        for mid in sched.due(t_us):
            counts[mid] = counts.get(mid, 0) + 1
    for mid, hz in DEFAULT_RATES_HZ[kind].items():
        expected = min(hz, 250.0) * 10
        assert counts[mid] == pytest.approx(expected, abs=max(2, 0.05 * expected)), mavlink.mavlink_map[mid].msgname


def test_set_message_interval_semantics():
    sched = StreamSchedule(LinkKind.ONBOARD)
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    sched.set_interval(att, -1, 0)
    assert att not in sched.interval_us
    sched.set_interval(att, 0, 0)  # back to the default 100 Hz
    assert sched.interval_us[att] == 10_000
    sched.set_interval(mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 4000, 0)  # 250 Hz
    n = sum(mavlink.MAVLINK_MSG_ID_HIGHRES_IMU in sched.due(t) for t in range(0, 1_000_000, 4000))
    assert n == 250
    sched.set_interval(mavlink.MAVLINK_MSG_ID_VFR_HUD, -1, 0)
    sched.set_interval(mavlink.MAVLINK_MSG_ID_VFR_HUD, 0, 0)
    assert sched.interval_us[mavlink.MAVLINK_MSG_ID_VFR_HUD] == 100_000


@pytest.mark.parametrize("kind", list(LinkKind))
def test_a_periods_unstamped_messages_go_first_then_highres_imu_then_the_stamped(kind):
    """A lockstep companion on a byte stream answers after the read that brings the period's
    first stamp (docs/px4.md, "Serial links and clocks"): before it comes the period's state, at
    it the IMU sample; so too after SET_MESSAGE_INTERVAL."""
    sched = StreamSchedule(kind)
    sched.set_interval(mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 4000, 0)
    sched.set_interval(mavlink.MAVLINK_MSG_ID_HEARTBEAT, 4000, 0)  # re-set: not moved behind the stamped
    due = sched.due(0)
    stamped = ["time_boot_ms" in mavlink.mavlink_map[m].fieldnames or "time_usec" in mavlink.mavlink_map[m].fieldnames
               for m in due]
    first = stamped.index(True)
    assert all(stamped[first:]) and not any(stamped[:first])
    assert due[first] == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
    assert mavlink.MAVLINK_MSG_ID_HEARTBEAT in due[:first]


def test_a_phase_delays_every_default_stream_and_keeps_its_rate():
    sched = StreamSchedule(LinkKind.GCS, phase_us=8000)
    att = [t for t in range(0, 1_000_000, 4000) if mavlink.MAVLINK_MSG_ID_ATTITUDE in sched.due(t)]
    assert att[:3] == [8000, 28_000, 48_000] and len(att) == 50


def test_the_fleets_gcs_streams_are_out_of_phase_and_its_onboard_streams_are_not():
    """Each vehicle's GCS link starts its streams one control period after the one before (PX4
    instances booted apart are out of phase): the 50 Hz streams of a fleet do not all fall in one
    period. The onboard links, whose streams the companions set, start together."""
    from gcs.ports import sitl_port_bases
    from sitl.runtime.fleet import Fleet
    from sitl.scenario import default_scenario

    fleet = Fleet(default_scenario(3).on_ports(*sitl_port_bases(3)))
    try:
        tick = fleet.sim.tick_us
        first = [[next(t for t in range(0, 100_000, tick) if mavlink.MAVLINK_MSG_ID_ATTITUDE in link.schedule.due(t))
                  for link in ep.links] for ep in fleet.endpoints]
    finally:
        fleet.close()
    assert first == [[0, 0], [0, tick], [0, 2 * tick]]
