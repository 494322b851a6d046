"""MAVLink 2 signing of both processes (sitl.mavlink.signing, flightstack.link.signing: twins)
against pymavlink, the codec of record: a frame our `Signer` signs is byte for byte the one
pymavlink packs with the same key, link id and timestamp, pymavlink's parser with that key
accepts it, and our `Verifier` accepts pymavlink's signed frames and refuses unsigned ones,
other keys' signatures, any flipped byte, and replays; both fast decoders read signed frames."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import signing as companion_signing
from flightstack.link import wire as companion_wire
from sitl.mavlink import signing as sitl_signing
from sitl.mavlink import wire as sitl_wire
from tests.property.test_wire import ALL, messages

TWINS = pytest.mark.parametrize("signing, wire", [(sitl_signing, sitl_wire), (companion_signing, companion_wire)],
                                ids=["sitl", "companion"])
keys = st.binary(min_size=32, max_size=32).filter(any)
START = sitl_signing.ticks(1.7e9)  # 2023: a timestamp a clock would give


def _signed_by_pymavlink(msg, key: bytes, link_id: int, timestamp: int, sys_id=1, comp_id=1, seq=0) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    mav.seq = seq
    mav.signing.secret_key, mav.signing.link_id, mav.signing.timestamp = key, link_id, timestamp
    mav.signing.sign_outgoing = True
    return msg.pack(mav)


def _decoded(wire, frame: bytes):
    msgs = wire.read_datagram(frame)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


@TWINS
@settings(max_examples=300, deadline=None)
@given(msg=messages(ALL), key=keys, link_id=st.integers(0, 255), seq=st.integers(0, 255), sys_id=st.integers(1, 255))
def test_signed_frames_are_pymavlinks(signing, wire, msg, key, link_id, seq, sys_id):
    signer = signing.Signer(signing.SigningKey(key, START), link_id, wall_s=lambda: 0.0)
    ours = signer.sign(wire.pack(msg, seq, sys_id, 1))
    assert ours == _signed_by_pymavlink(msg, key, link_id, START + 1, sys_id, 1, seq)
    parser = mavlink.MAVLink(None)
    parser.signing.secret_key = key
    parser.signing.allow_unsigned_callback = lambda mav, msgid: False
    got = parser.parse_buffer(ours)
    assert got and got[0].get_signed() and parser.signing.goodsig_count == 1
    # and the fast decoder reads the signed frame as pymavlink does
    m = _decoded(wire, ours)
    assert bytes(m.get_msgbuf()) == ours and m.get_msgId() == msg.get_msgId()
    assert signing.Verifier(signing.SigningKey(key)).refusal(m) is None


@TWINS
@settings(max_examples=200, deadline=None)
@given(msg=messages(ALL), key=keys, other=keys, flip=st.integers(0, 10_000))
def test_the_verifier_refuses_what_the_key_did_not_sign(signing, wire, msg, key, other, flip):
    if msg.get_msgId() in signing.UNSIGNED_ALLOWED:
        return
    verifier = signing.Verifier(signing.SigningKey(key))
    assert verifier.refusal(_decoded(wire, wire.pack(msg, 0, 1, 1))) == "unsigned"
    if other != key:
        forged = _signed_by_pymavlink(msg, other, 0, START)
        assert verifier.refusal(_decoded(wire, forged)) == "bad_signature"
    good = bytearray(_signed_by_pymavlink(msg, key, 0, START, seq=1))
    k = 10 + flip % (len(good) - 10 - 13)  # a payload byte, or the CRC: the CRC no longer matches,
    good[k] ^= 0x01                         # or the signature does not (re-CRC'd by an attacker)
    tampered = wire.read_datagram(bytes(good))
    if tampered:  # a frame whose CRC still holds: the signature must not
        assert verifier.refusal(tampered[0]) == "bad_signature"
    assert verifier.refusal(_decoded(wire, _signed_by_pymavlink(msg, key, 0, START + 5))) is None
    assert verifier.refusal(_decoded(wire, _signed_by_pymavlink(msg, key, 0, START + 5))) == "replayed"
    assert verifier.refusal(_decoded(wire, _signed_by_pymavlink(msg, key, 0, START + 4))) == "replayed"
    assert verifier.refusal(_decoded(wire, _signed_by_pymavlink(msg, key, 1, START + 4))) is None  # another link
    assert verifier.refusal(_decoded(wire, _signed_by_pymavlink(msg, key, 2, START - 61 * 100_000))) == "replayed"


@TWINS
def test_radio_status_passes_unsigned_and_key_files_round_trip(signing, wire, tmp_path):
    verifier = signing.Verifier(signing.SigningKey(b"k" * 32))
    radio = mavlink.MAVLink_radio_status_message(200, 190, 100, 40, 38, 0, 0)
    assert verifier.refusal(_decoded(wire, wire.pack(radio, 0, 51, 68))) is None
    key = signing.SigningKey(bytes(range(32)), 123456789)
    signing.write_key_file(tmp_path / "fleet.key", key)
    assert signing.read_key_file(tmp_path / "fleet.key") == key
    assert (tmp_path / "fleet.key").stat().st_mode & 0o077 == 0
    (tmp_path / "short.key").write_bytes(b"x" * 39)
    with pytest.raises(ValueError, match="40 bytes"):
        signing.read_key_file(tmp_path / "short.key")
    (tmp_path / "zero.key").write_bytes(bytes(40))
    with pytest.raises(ValueError, match="all zero"):
        signing.read_key_file(tmp_path / "zero.key")
