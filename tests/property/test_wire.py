"""The fast MAVLink paths of both processes (sitl.mavlink.wire, flightstack.link.wire: twins, as the
processes share no code) against pymavlink, the codec of record: on random field values of every message of the common dialect (text fields as any bytes), a frame packed by
`wire.pack` is byte for byte the one pymavlink packs, and `wire.read_datagram` decodes
pymavlink's frames (alone and batched in one datagram) to the same fields and header, as
pymavlink's message objects or as `wire.View`s; the companion's decoders give the same topic (or
rejection) from either. The ground station's tlog recorder splits frames with `gcs.frames`,
checked against pymavlink's parser likewise."""

import dataclasses
import math
import struct

import numpy as np

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import decode as companion_decode
from flightstack.link import encode, frames
from flightstack.link import wire as companion_wire
from flightstack.topics import AttitudeThrust
from gcs import frames as gcs_frames
from sitl.mavlink import wire as sitl_wire

WIRES = pytest.mark.parametrize("wire", [sitl_wire, companion_wire], ids=["sitl", "companion"])

ALL = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)
TEXT_FREE = [cls for cls in ALL if not sitl_wire.has_text(cls)]
_RANGES = {"b": (-128, 127), "B": (0, 255), "h": (-2**15, 2**15 - 1), "H": (0, 2**16 - 1),
           "i": (-2**31, 2**31 - 1), "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1), "Q": (0, 2**64 - 1)}


def _value(draw, code: str):
    if code == "f":  # a float32 (any bit pattern but NaN: NaN != NaN)
        return struct.unpack("<f", struct.pack("<f", draw(st.floats(width=32, allow_nan=False))))[0]
    if code == "d":
        return draw(st.floats(allow_nan=False))
    lo, hi = _RANGES[code]
    return draw(st.one_of(st.just(0), st.integers(lo, hi)))  # zeros: trailing-zero truncation


@st.composite
def messages(draw, classes=TEXT_FREE):
    cls = draw(st.sampled_from(classes))
    fmt = bytes(cls.native_format)[1:].decode()
    wire_values = {}
    for name, code, length, chars in zip(cls.ordered_fieldnames, fmt, cls.lengths, cls.array_lengths):
        if code == "c":  # text: any bytes, NULs within and at the end included
            wire_values[name] = draw(st.binary(max_size=chars))
        else:
            wire_values[name] = _value(draw, code) if length == 1 else [_value(draw, code) for _ in range(length)]
    return cls(*(wire_values[name] for name in cls.fieldnames))


def _fields(m):
    """The fields by name, a text field also as the bytes pymavlink keeps raw."""
    return {name: getattr(m, name) for name in m.fieldnames} | \
        {name: getattr(m, f"_{name}_raw") for name in m.fieldnames if hasattr(m, f"_{name}_raw")}


@WIRES
@settings(max_examples=600, deadline=None)
@given(msg=messages(ALL), seq=st.integers(0, 255), sys_id=st.integers(1, 255), comp_id=st.integers(0, 255))
def test_pack_is_pymavlinks_frame(wire, msg, seq, sys_id, comp_id):
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    mav.seq = seq
    assert wire.pack(msg, seq, sys_id, comp_id) == msg.pack(mav)


@settings(max_examples=300, deadline=None)
@given(msg=messages(ALL), seq=st.integers(0, 255), sys_id=st.integers(1, 255), comp_id=st.integers(0, 255))
def test_a_payload_packs_as_its_message(msg, seq, sys_id, comp_id):
    """The companion sends some messages as `wire.Payload`s, without pymavlink's objects."""
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    mav.seq = seq
    assert companion_wire.pack(companion_wire.as_payload(msg), seq, sys_id, comp_id) == msg.pack(mav)


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(stamp=st.integers(0, 2**32 - 1), target=st.integers(1, 255), q=st.tuples(unit, unit, unit, unit),
       thrust=st.floats(-1.0, 2.0, allow_nan=False), seq=st.integers(0, 255))
def test_the_setpoint_encoder_writes_pymavlinks_frame(stamp, target, q, thrust, seq):
    """encode.attitude_target's hand-ordered payload is the frame of pymavlink's
    SET_ATTITUDE_TARGET of the same values (q converted to NED/FRD, thrust clamped to 0..1)."""
    n = math.sqrt(sum(c * c for c in q))
    q_enu = np.array(q) / n if n > 0.1 else np.array((1.0, 0.0, 0.0, 0.0))
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    mav.seq = seq
    want = mavlink.MAVLink_set_attitude_target_message(
        stamp, target, 1, encode.ATTITUDE_AND_THRUST, list(frames.q_enu_flu_to_ned_frd(q_enu)), 0.0, 0.0, 0.0,
        min(1.0, max(0.0, thrust)))
    got = encode.attitude_target(stamp, target, AttitudeThrust(q_enu, thrust))
    assert companion_wire.pack(got, seq, 255, 191) == want.pack(mav)


@WIRES
@settings(max_examples=250, deadline=None)
@given(msgs=st.lists(messages(ALL), min_size=1, max_size=4), seq=st.integers(0, 255), sys_id=st.integers(1, 255))
def test_read_datagram_decodes_as_pymavlink(wire, msgs, seq, sys_id):
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=1)
    frames = []
    for k, m in enumerate(msgs):
        mav.seq = (seq + k) % 256
        frames.append(m.pack(mav))
    got = wire.read_datagram(b"".join(frames))
    assert got is not None and len(got) == len(msgs)
    parser = mavlink.MAVLink(None)
    for frame, g in zip(frames, got):
        want = parser.parse_buffer(frame)[0]
        assert type(g) is type(want) and _fields(g) == _fields(want)
        assert (g.get_srcSystem(), g.get_srcComponent(), g.get_seq(), g.get_msgId()) == \
            (want.get_srcSystem(), want.get_srcComponent(), want.get_seq(), want.get_msgId())
        assert bytes(g.get_msgbuf()) == frame


def _same(a, b) -> bool:
    """Equal, numpy arrays (the topics') by value, a view's tuple array as pymavlink's list."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, tuple) and isinstance(b, list):
        return list(a) == b
    return a == b


@WIRES
@settings(max_examples=250, deadline=None)
@given(msgs=st.lists(messages(), min_size=1, max_size=4), seq=st.integers(0, 255), sys_id=st.integers(1, 255),
       comp_id=st.integers(0, 255))
def test_views_read_as_pymavlinks_messages(wire, msgs, seq, sys_id, comp_id):
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    frames = []
    for k, m in enumerate(msgs):
        mav.seq = (seq + k) % 256
        frames.append(m.pack(mav))
    got = wire.read_datagram(b"".join(frames), views=True)
    assert got is not None and len(got) == len(msgs)
    parser = mavlink.MAVLink(None)
    for frame, view in zip(frames, got):
        want = parser.parse_buffer(frame)[0]
        assert isinstance(view, wire.View)
        assert all(_same(getattr(view, name), getattr(want, name)) for name in want.fieldnames)
        assert (view.get_srcSystem(), view.get_srcComponent(), view.get_seq(), view.get_msgId(), view.get_type()) == \
            (want.get_srcSystem(), want.get_srcComponent(), want.get_seq(), want.get_msgId(), want.get_type())
        decoder = companion_decode.DECODERS.get(want.get_msgId())
        if decoder is not None:
            assert _same(decoder(view), decoder(want))


def _frame(msg, sys_id=1, comp_id=1):
    return msg.pack(mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id))


IMU = mavlink.MAVLink_highres_imu_message(5, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0, 0, 0)
TEXT = mavlink.MAVLink_statustext_message(6, b"hello")


@WIRES
@pytest.mark.parametrize("views", [False, True])
def test_text_frames_come_as_pymavlinks_messages_within_a_datagram(wire, views):
    got = wire.read_datagram(_frame(IMU) + _frame(TEXT), views)
    assert [m.get_type() for m in got] == ["HIGHRES_IMU", "STATUSTEXT"] and got[1].text == "hello"
    assert isinstance(got[0], wire.View) == views and isinstance(got[1], mavlink.MAVLink_statustext_message)
    assert got[1]._text_raw == b"hello" and bytes(got[1].get_msgbuf()) == _frame(TEXT)


@WIRES
@pytest.mark.parametrize("damage", ["crc", "cut", "garbage", "v1", "signed", "unknown id"])
def test_anything_irregular_is_left_to_pymavlinks_parser(wire, damage):
    frame = bytearray(_frame(IMU))
    if damage == "crc":
        frame[-1] ^= 0xFF
    elif damage == "cut":
        frame = frame[:-3]
    elif damage == "garbage":
        frame = b"\x00\x01" + frame
    elif damage == "v1":
        frame = IMU.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1), force_mavlink1=True)
    elif damage == "signed":
        frame[2] |= mavlink.MAVLINK_IFLAG_SIGNED
    else:  # an id beyond the common dialect (PX4's EVENT and the like): pymavlink's to count
        frame[7:10] = (60000).to_bytes(3, "little")
        assert 60000 not in mavlink.mavlink_map
    assert wire.read_datagram(bytes(frame)) is None


@WIRES
def test_the_fast_path_covers_the_hot_messages(wire):
    for cls in (mavlink.MAVLink_highres_imu_message, mavlink.MAVLink_att_pos_mocap_message,
                mavlink.MAVLink_set_attitude_target_message, mavlink.MAVLink_heartbeat_message):
        assert not wire.has_text(cls)
    assert math.isclose(wire.read_datagram(_frame(IMU))[0].zacc, -9.8, rel_tol=1e-6)


@settings(max_examples=300, deadline=None)
@given(msgs=st.lists(messages(), min_size=1, max_size=4), sys_id=st.integers(1, 255), signed=st.booleans())
def test_the_recorders_split_reads_frames_as_pymavlink(msgs, sys_id, signed):
    """gcs.frames.split (the tlog recorder's): each frame's header, payload, frame bytes and time
    stamp as pymavlink's parser gives them (time_usec is uint32 in some messages, uint64 in others)."""
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=1)
    if signed:
        mav.signing.secret_key, mav.signing.link_id, mav.signing.sign_outgoing = bytes(range(32)), 1, True
    frames = [m.pack(mav) for m in msgs]
    got = gcs_frames.split(b"".join(frames))
    assert got is not None and len(got) == len(msgs)
    parser = mavlink.MAVLink(None)
    for frame, g in zip(frames, got):
        want = parser.parse_buffer(frame)[0]
        boot = getattr(want, "time_boot_ms", None)
        assert (g.sys_id, g.comp_id, g.msg_id, g.frame) == (sys_id, 1, want.get_msgId(), frame)
        assert g.payload == bytes(want.get_payload())[4:]  # pymavlink's payload starts at the header's comp id
        assert (g.time_boot_ms, g.time_usec) == (boot, getattr(want, "time_usec", None) if boot is None else None)


def test_the_recorders_split_hands_anything_irregular_to_pymavlink():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = mavlink.MAVLink_system_time_message(5, 12_345).pack(mav)
    assert gcs_frames.split(frame + frame)[1].time_boot_ms == 12_345
    assert gcs_frames.split(frame[:-1]) is None  # cut short
    assert gcs_frames.split(frame[:-1] + bytes([frame[-1] ^ 1])) is None  # CRC
    assert gcs_frames.split(b"\x00" + frame) is None  # not a frame's start
    v1 = mavlink.MAVLink_system_time_message(5, 1).pack(mavlink.MAVLink(None), force_mavlink1=True)
    assert gcs_frames.split(v1) is None  # MAVLink 1
