"""MAVLink 2 frames in and out without pymavlink's byte-by-byte parser: the companion's hot path.

pymavlink stays the codec of record: its message classes give every format, field order,
array length and CRC extra, and the messages these functions return or take are its message
objects. What is skipped is its per-byte parser state machine (~40 us a frame here) and its
packing machinery: a datagram from the SITL holds whole frames, so `read_datagram` splits it
at the frames' length bytes, checks each CRC (fastcrc, as pymavlink uses it) and unpacks the
payload with the class's own struct; `pack` builds a frame from a message object, or from a
`Payload` (its values without the object: the setpoint sent every period), the way
`MAVLink_message._pack` does (trailing zeros of the payload stripped, CRC extra, unsigned). A
text field is packed from the bytes pymavlink keeps raw (`_<name>_raw`) and decoded trimmed of
its trailing NULs, as pymavlink's own `pack` and `decode` do.

With `views` (a link that does not check signatures: the checks need pymavlink's objects) a
text-free frame comes as a `View`: a tuple of its header and its payload's values, read by field
name as the pymavlink object is (arrays as tuples), built in one call instead of ~4 us of
pymavlink's constructor; the decoders (`flightstack.link.decode`) read either.

`read_datagram` returns None for anything that is not a plain sequence of well-formed
MAVLink 2 frames, signed or not (a MAVLink 1 frame, garbage, a bad CRC, a cut frame; the
signature is the link's to check, `flightstack.link.signing`):
the caller then hands the datagram to pymavlink's robust parser, which finds and counts what
it can, so such datagrams are treated exactly as before. tests/property/test_wire.py checks
both directions, and the views, against pymavlink on random field values.
"""

from __future__ import annotations

import struct
from operator import attrgetter, itemgetter
from typing import NamedTuple

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mavlink

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, msgid (24 bit)
_CRC = struct.Struct("<H")
_MAGIC_V2 = mavlink.PROTOCOL_MARKER_V2
_OVERHEAD = 12  # header 10 + CRC 2
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN


class Payload(NamedTuple):
    """A message to send as its payload's values, flat and in wire order (as its class's struct
    packs them: an array's items in its place, a text field as bytes): `pack` frames it without
    a pymavlink object, whose constructor and attribute reads cost ~3.5 us of a setpoint's 6
    (`flightstack.link.encode.attitude_target`: every period and vehicle)."""

    msgid: int
    values: tuple


class View(tuple):
    """A frame as the decoders read a pymavlink message: (sysid, compid, seq, *the payload's
    values as its struct unpacks them), each field a property by name (`view_class`)."""

    __slots__ = ()
    _msgid = -1
    _type = ""

    def get_srcSystem(self) -> int:  # noqa: N802 - pymavlink's names
        return self[0]

    def get_srcComponent(self) -> int:  # noqa: N802
        return self[1]

    def get_seq(self) -> int:
        return self[2]

    def get_msgId(self) -> int:  # noqa: N802
        return self._msgid

    def get_type(self) -> str:
        return self._type


def view_class(cls) -> type[View]:
    """The `View` of a pymavlink message class: each field by name, an array as a tuple slice."""
    fields, at = {}, 3
    for name, n in zip(cls.ordered_fieldnames, cls.lengths):
        fields[name] = property(itemgetter(at if n == 1 else slice(at, at + n)))
        at += n
    return type(f"{cls.__name__}_view", (View,), {"__slots__": (), "_msgid": cls.id, "_type": cls.msgname, **fields})


class _Codec:
    """What packing and unpacking one message type needs, from its pymavlink class."""

    __slots__ = ("cls", "msgid", "unpacker", "size", "crc_extra", "lengths", "arrays", "fields", "pick", "values",
                 "view", "runs", "text")

    def __init__(self, msgid: int, cls):
        self.cls, self.msgid = cls, msgid
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        self.crc_extra = bytes([cls.crc_extra])
        self.lengths = tuple(cls.lengths)  # per field in wire order: 1, or an array's length
        self.arrays = any(n > 1 for n in self.lengths)
        # declaration order -> (start, length) in the wire-ordered tuple the struct unpacks
        starts = [sum(self.lengths[:k]) for k in range(len(self.lengths))]
        self.fields = tuple((starts[o], self.lengths[o]) for o in cls.orders)
        # without arrays: the unpacked tuple in declaration order (itself, when the orders agree)
        at = [s for s, _ in self.fields]
        self.pick = None if self.arrays else (lambda t: t) if at == sorted(at) else itemgetter(*at)
        # a text field is one item of the struct ("10s"): its bytes as pymavlink keeps them raw
        # (`_<name>_raw`) are packed, and trimmed of trailing NULs when decoded, as pymavlink does
        codes = bytes(cls.native_format)[1:].decode()  # a code per field in wire order; "c": text
        self.text = tuple(starts[k] for k, code in enumerate(codes) if code == "c")
        getter = attrgetter(*(f"_{name}_raw" if code == "c" else name
                              for name, code in zip(cls.ordered_fieldnames, codes)))  # wire order, one C call
        self.values = getter if len(cls.ordered_fieldnames) > 1 else (lambda m: (getter(m),))
        self.view = view_class(cls)
        # the fields in wire order as runs to pack: (start, end, False) of scalars, (k, k + 1, True) of an array
        runs: list[tuple[int, int, bool]] = []
        for k, n in enumerate(self.lengths):
            if n == 1 and runs and not runs[-1][2]:
                runs[-1] = (runs[-1][0], k + 1, False)
            else:
                runs.append((k, k + 1, n > 1))
        self.runs = tuple(runs)


def has_text(cls) -> bool:
    """A message with character fields (never a `View`: the decoders read pymavlink's text)."""
    return b"c" in bytes(cls.native_format)


class _Codecs(dict):
    """Each message type's `_Codec`, built when it is first needed (a process uses a few dozen of
    the dialect's ~230: building them all cost ~12 ms of its start-up)."""

    def __missing__(self, msgid: int) -> _Codec:
        codec = self[msgid] = _Codec(msgid, mavlink.mavlink_map[msgid])
        return codec


_CODECS = _Codecs()


def read_datagram(data: bytes, views: bool = False) -> list | None:
    """The messages of a datagram of whole MAVLink 2 frames, or None (hand it to pymavlink's
    parser: also for a frame of an id the dialect does not know); with views, those without
    text fields come as `View`s."""
    out = []
    i, n = 0, len(data)
    while i < n:
        if n - i < _OVERHEAD or data[i] != _MAGIC_V2:
            return None
        _, mlen, incompat, compat, seq, sysid, compid, lo, hi = _HEADER.unpack_from(data, i)
        if incompat & ~_SIGNED:
            return None
        sig = _SIGNATURE_LEN if incompat else 0  # a signed frame: checked by the link's `signing.Verifier`
        end = i + _OVERHEAD + mlen + sig
        if end > n:
            return None
        msgid = lo | hi << 16
        if msgid not in mavlink.mavlink_map:  # unknown to the dialect: counted by pymavlink's parser
            return None
        codec = _CODECS[msgid]
        frame = data[i:end]
        i = end
        crc = _CRC.unpack_from(frame, mlen + 10)[0]
        if mcrf4xx(codec.crc_extra, mcrf4xx(frame[1:mlen + 10], 0xFFFF)) != crc:
            return None
        payload = frame[10:mlen + 10]
        if mlen < codec.size:
            payload += bytes(codec.size - mlen)
        elif mlen > codec.size:
            payload = payload[:codec.size]
        t = codec.unpacker.unpack(payload)
        if codec.text:
            t = list(t)
            for k in codec.text:
                t[k] = t[k].rstrip(b"\0")
        elif views:
            out.append(codec.view((sysid, compid, seq, *t)))
            continue
        if not codec.arrays:
            m = codec.cls(*codec.pick(t))
        else:
            m = codec.cls(*[t[s] if length == 1 else list(t[s:s + length]) for s, length in codec.fields])
        m._msgbuf = bytearray(frame)
        m._payload = m._msgbuf[6:mlen + 10]  # as pymavlink's decode sets it
        m._crc = crc
        m._header = mavlink.MAVLink_header(msgid, incompat, compat, mlen, seq, sysid, compid)
        out.append(m)
    return out


def _flat_values(c: _Codec, msg: mavlink.MAVLink_message):
    """msg's payload values, flat in wire order (what its struct packs)."""
    values = c.values(msg)
    if c.arrays:
        flat = []
        for start, end, array in c.runs:
            flat += values[start] if array else values[start:end]
        return flat
    return values


def as_payload(msg: mavlink.MAVLink_message) -> Payload:
    """msg as a `Payload`."""
    c = _CODECS[msg._header.msgId]  # (not msg.id: a field of some messages)
    return Payload(c.msgid, tuple(_flat_values(c, msg)))


def pack(msg: mavlink.MAVLink_message | Payload, seq: int, sys_id: int, comp_id: int) -> bytes:
    """The unsigned MAVLink 2 frame `msg.pack(mav)` gives for a MAVLink(seq, sys_id, comp_id)
    (of a `Payload`: that of the message it holds)."""
    if type(msg) is Payload:
        c, values = _CODECS[msg.msgid], msg.values
    else:
        c = _CODECS[msg._header.msgId]  # (not msg.id: a field of some messages)
        values = _flat_values(c, msg)
    payload = c.unpacker.pack(*values)
    payload = payload.rstrip(b"\0") or payload[:1]  # MAVLink 2 drops trailing zeros, keeps one byte
    body = _HEADER.pack(_MAGIC_V2, len(payload), 0, 0, seq, sys_id, comp_id, c.msgid & 0xFFFF, c.msgid >> 16) + payload
    return body + _CRC.pack(mcrf4xx(c.crc_extra, mcrf4xx(body[1:], 0xFFFF)))
