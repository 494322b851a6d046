"""MAVLink 2 message signing, as PX4 implements it (`mavlink_sign_control.cpp`, PX4 main).

A signed frame has bit 0x01 of its incompatibility flags set and 13 bytes after its CRC:
the link id (1 byte), a timestamp (6 bytes, little endian, 10 us units since 2015-01-01 GMT)
and the first 6 bytes of SHA-256(secret key + the frame up to and with the timestamp)
(mavlink.io/en/guide/message_signing). pymavlink stays the codec of record: the frames this
module signs and checks are the ones its `MAVLink_message.pack` and `MAVLink.decode` give and
take with the same key, link id and timestamp (tests/unit/test_signing.py checks both ways).

As PX4: a system with a key signs everything it sends and refuses, counted, every message
that is not signed with that key, except RADIO_STATUS, ADSB_VEHICLE and COLLISION (a radio's
and a traffic receiver's own messages); a signed message whose timestamp is not newer than the
last of its stream (link id, system, component) is a replay and refused, and a new stream is
accepted up to one minute behind the newest timestamp seen. The key file is PX4's
`mavlink-signing-key.bin`: the 32-byte key, then the timestamp as a little-endian uint64.

The twin of `sitl.mavlink.signing` (the processes share no code). The companion signs with the
key the vehicles have, refuses what is not signed with it, and gives an unsigned vehicle its
key with SETUP_SIGNING (`flightstack.link.mavlink_link`).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass
from pathlib import Path

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mavlink

SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
KEY_LEN = 32
KEY_FILE_LEN = KEY_LEN + 8
EPOCH_2015_S = 1420070400
TICKS_PER_S = 100_000  # 10 us
NEW_STREAM_WINDOW = 60 * TICKS_PER_S
#: accepted unsigned even when signing is on (PX4's list)
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE,
                              mavlink.MAVLINK_MSG_ID_COLLISION})
_TIMESTAMP = struct.Struct("<Q")
_CRC = struct.Struct("<H")


def ticks(wall_s: float) -> int:
    """A signing timestamp: 10 us units since 2015-01-01 GMT."""
    return max(0, int((wall_s - EPOCH_2015_S) * TICKS_PER_S))


@dataclass(frozen=True)
class SigningKey:
    secret: bytes  # 32 bytes
    timestamp: int = 0  # 10 us units since 2015

    def __post_init__(self):
        if len(self.secret) != KEY_LEN:
            raise ValueError(f"a signing key has {KEY_LEN} bytes, not {len(self.secret)}")

    @property
    def blank(self) -> bool:
        """All zero with a zero timestamp: PX4's "no key" (SETUP_SIGNING with it disables signing)."""
        return self.timestamp == 0 and not any(self.secret)


def read_key_file(path: Path) -> SigningKey:
    """A key file (PX4's format), or ValueError naming the file and what is wrong."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror}") from None
    if len(raw) != KEY_FILE_LEN:
        raise ValueError(f"{path}: a signing key file has {KEY_FILE_LEN} bytes (the key, then a little-endian "
                         f"uint64 timestamp), this one {len(raw)}")
    key = SigningKey(raw[:KEY_LEN], _TIMESTAMP.unpack(raw[KEY_LEN:])[0])
    if key.blank:
        raise ValueError(f"{path}: the key is all zero (PX4's \"no key\")")
    return key


def write_key_file(path: Path, key: SigningKey) -> None:
    """Write a key file readable by its owner only."""
    path = Path(path)
    path.touch(mode=0o600, exist_ok=True)
    path.write_bytes(key.secret + _TIMESTAMP.pack(key.timestamp))


class Signer:
    """Signs the frames one link sends: its link id, a timestamp that only grows."""

    def __init__(self, key: SigningKey, link_id: int, wall_s):
        self.secret = key.secret
        self.link_id = bytes([link_id & 0xFF])
        self.timestamp = key.timestamp
        self._wall_s = wall_s  # the wall clock (a callable): the timestamp starts from it
        self.signed = 0

    def sign(self, frame: bytes) -> bytes:
        """The frame (one unsigned MAVLink 2 frame: `pack` or pymavlink's) signed; a frame
        already signed (a message forwarded unchanged) or a MAVLink 1 frame as it is."""
        if frame[0] != mavlink.PROTOCOL_MARKER_V2 or frame[2] & SIGNED:
            return frame
        msgid = frame[7] | frame[8] << 8 | frame[9] << 16
        body = bytearray(frame[:-2])
        body[2] |= SIGNED
        crc = mcrf4xx(bytes([mavlink.mavlink_map[msgid].crc_extra]), mcrf4xx(bytes(body[1:]), 0xFFFF))
        self.timestamp = max(self.timestamp + 1, ticks(self._wall_s()))
        head = bytes(body) + _CRC.pack(crc) + self.link_id + _TIMESTAMP.pack(self.timestamp)[:6]
        self.signed += 1
        return head + hashlib.sha256(self.secret + head).digest()[:6]


class Verifier:
    """Checks what arrives against a key: `refusal(m)` is None for a message to accept, else why
    not ("unsigned", "bad_signature", "replayed"); the refusals are counted in `refused`."""

    def __init__(self, key: SigningKey):
        self.secret = key.secret
        self.newest = key.timestamp
        self.streams: dict[tuple[int, int, int], int] = {}
        self.accepted = 0
        self.refused: dict[str, int] = {"unsigned": 0, "bad_signature": 0, "replayed": 0}

    def refusal(self, m: mavlink.MAVLink_message) -> str | None:
        why = self._check(m)
        if why is None:
            self.accepted += 1
        else:
            self.refused[why] += 1
        return why

    def _check(self, m: mavlink.MAVLink_message) -> str | None:
        h = m._header
        if h.msgId in UNSIGNED_ALLOWED:
            return None
        buf = bytes(m._msgbuf)
        if not h.incompat_flags & SIGNED or len(buf) < 12 + SIGNATURE_LEN:
            return "unsigned"
        if hashlib.sha256(self.secret + buf[:-6]).digest()[:6] != buf[-6:]:
            return "bad_signature"
        stamp = int.from_bytes(buf[-12:-6], "little")
        stream = (buf[-13], h.srcSystem, h.srcComponent)
        last = self.streams.get(stream)
        if stamp <= (last if last is not None else self.newest - NEW_STREAM_WINDOW):
            return "replayed"
        self.streams[stream] = stamp
        self.newest = max(self.newest, stamp)
        return None
