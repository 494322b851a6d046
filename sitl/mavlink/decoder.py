"""Datagram -> MAVLink messages, counting what does not decode.

Each UDP datagram holds whole MAVLink frames (one or several). The parser is
reset before every datagram so that garbage in one cannot corrupt the next; a
trailing partial frame counts as malformed. Any exception from the codec is
caught and counted: nothing a peer sends can escape this boundary.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink import wire


class DatagramDecoder:
    def __init__(self) -> None:
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = True

    def decode(self, datagram: bytes, views: bool = False) -> tuple[list, int, int]:
        """(decoded messages, malformed frames or junk runs, frames of unknown message ids); with
        views, the text-free messages of a plain datagram as `wire.View`s."""
        mav = self._mav
        fast = wire.read_datagram(datagram, views)
        if fast is not None:
            return fast, 0, 0
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        good: list[mavlink.MAVLink_message] = []
        bad = unknown = 0
        try:
            msgs = mav.parse_buffer(datagram) or []
        except Exception:  # noqa: BLE001 - the codec's own errors, struct errors, anything
            return good, 1, 0
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_bad_data):
                bad += 1
            elif isinstance(m, mavlink.MAVLink_unknown):
                unknown += 1
            else:
                good.append(m)
        if mav.buf_len() > 0:
            bad += 1  # truncated frame at the end of the datagram
        return good, bad, unknown
