"""A datagram of MAVLink 2 frames split without decoding them: what the tlog recorder keeps.

The recorder needs of each frame its bytes, its header and its time stamp (`time_boot_ms`, or
`time_usec` for a message without it), not a pymavlink object per frame: building one costs
~20-40 us, and in a lockstep run the recorder shares the machine's cores with the SITL and the
companion (docs/performance.md). pymavlink stays the codec of record: its message classes give
each type's CRC extra, payload size and field layout, and `split` returns None for anything that
is not a plain run of well-formed frames of known types (the caller then uses pymavlink's robust
parser, which finds and counts what it can). tests/property/test_wire.py checks `split` against
pymavlink's parser on random messages and datagrams.
"""

from __future__ import annotations

import re
import struct
from typing import NamedTuple

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mavlink

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, msgid (24 bit)
_CRC = struct.Struct("<H")
_OVERHEAD = 12  # header 10 + CRC 2
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED


class Frame(NamedTuple):
    sys_id: int
    comp_id: int
    msg_id: int
    payload: bytes  # as sent: MAVLink 2 strips the payload's trailing zeros
    time_boot_ms: int | None
    time_usec: int | None  # only for a message without time_boot_ms, as pymavlink's object reads
    frame: bytes  # the whole frame, signature included


class _Layout(NamedTuple):
    crc_extra: bytes
    size: int  # the payload's full length
    boot_ms: tuple[struct.Struct, int] | None  # time_boot_ms: its type and byte offset in the payload
    usec: tuple[struct.Struct, int] | None  # time_usec (uint32 or uint64), for a message without time_boot_ms


def _layout(cls: type[mavlink.MAVLink_message]) -> _Layout:
    """Each field's byte offset from the class's struct: its format has one item per field, in
    the wire's order (`ordered_fieldnames`; an array is one item with its count)."""
    items = re.findall(r"\d*[a-zA-Z]", cls.unpacker.format.lstrip("<"))
    fields = {name: (struct.Struct("<" + items[k]), struct.calcsize("<" + "".join(items[:k])))
              for k, name in enumerate(cls.ordered_fieldnames)}
    boot = fields.get("time_boot_ms")
    return _Layout(bytes((cls.crc_extra,)), cls.unpacker.size, boot, fields.get("time_usec") if boot is None else None)


_LAYOUTS = {msg_id: _layout(cls) for msg_id, cls in mavlink.mavlink_map.items()}


def split(data: bytes) -> list[Frame] | None:
    """The frames of a datagram of whole, well-formed MAVLink 2 frames of the dialect's types
    (signed or not: the recorder checks no signature), or None."""
    out = []
    i, n = 0, len(data)
    while i < n:
        if n - i < _OVERHEAD or data[i] != mavlink.PROTOCOL_MARKER_V2:
            return None
        _, mlen, incompat, _, _, sys_id, comp_id, lo, hi = _HEADER.unpack_from(data, i)
        if incompat & ~_SIGNED:
            return None
        end = i + _OVERHEAD + mlen + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if incompat else 0)
        msg_id = lo | hi << 16
        layout = _LAYOUTS.get(msg_id)
        if end > n or layout is None:
            return None
        body = data[i + 1:i + 10 + mlen]
        if mcrf4xx(layout.crc_extra, mcrf4xx(body, 0xFFFF)) != _CRC.unpack_from(data, i + 10 + mlen)[0]:
            return None
        payload = body[9:]
        full = payload if mlen >= layout.size else payload + bytes(layout.size - mlen)
        boot = None if layout.boot_ms is None else layout.boot_ms[0].unpack_from(full, layout.boot_ms[1])[0]
        usec = None if layout.usec is None else layout.usec[0].unpack_from(full, layout.usec[1])[0]
        out.append(Frame(sys_id, comp_id, msg_id, payload, boot, usec, data[i:end]))
        i = end
    return out
