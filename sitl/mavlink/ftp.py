"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) of a vehicle without a file system: PX4's answers
for what is not there, so that clients that try FTP first (MAVProxy's parameter download
of `@PARAM/param.pck`, MAVSDK's `ftp`) get an answer at once and fall back.

Payload (PX4's and QGroundControl's encoding): seq_number u16, session u8, opcode u8,
size u8, req_opcode u8, burst_complete u8, padding u8, offset u32, data[239]. A reply
carries the request's seq_number + 1, opcode ACK (128) or NAK (129), the request's opcode
in req_opcode and, in a NAK, the error code in data[0]. The root directory lists as empty
(NAK EOF at offset 0, as PX4 does for an empty directory); any file is not found; session
commands name an invalid session (none can be opened); ResetSessions is ACKed; anything
else is an unknown command.
"""

from __future__ import annotations

import struct
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

HEADER = struct.Struct("<HBBBBBxI")
PAYLOAD_BYTES = 251


class Op(IntEnum):
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class Error(IntEnum):
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


_SESSION_OPS = {Op.TERMINATE_SESSION, Op.READ_FILE, Op.WRITE_FILE, Op.BURST_READ_FILE}
_PATH_OPS = {Op.OPEN_FILE_RO, Op.OPEN_FILE_WO, Op.CREATE_FILE, Op.REMOVE_FILE, Op.CREATE_DIRECTORY,
             Op.REMOVE_DIRECTORY, Op.TRUNCATE_FILE, Op.RENAME, Op.CALC_FILE_CRC32}


def answer(payload: bytes) -> bytes | None:
    """The reply payload to a request payload, or None if it is too short to be one."""
    if len(payload) < HEADER.size:
        return None
    seq, session, opcode, size, _, _, offset = HEADER.unpack_from(payload)
    data = payload[HEADER.size:HEADER.size + size]
    if opcode == Op.RESET_SESSIONS:
        return _reply(seq, session, Op.ACK, opcode, offset, b"")
    if opcode == Op.LIST_DIRECTORY:
        path = data.split(b"\0", 1)[0].rstrip(b"/")
        return _nak(seq, session, opcode, offset, Error.EOF if path == b"" else Error.FILE_NOT_FOUND)
    if opcode in _SESSION_OPS:
        return _nak(seq, session, opcode, offset, Error.INVALID_SESSION)
    if opcode in _PATH_OPS:
        return _nak(seq, session, opcode, offset, Error.FILE_NOT_FOUND)
    return _nak(seq, session, opcode, offset, Error.UNKNOWN_COMMAND)


def _nak(seq: int, session: int, req_opcode: int, offset: int, error: Error) -> bytes:
    return _reply(seq, session, Op.NAK, req_opcode, offset, bytes([error]))


def _reply(seq: int, session: int, opcode: Op, req_opcode: int, offset: int, data: bytes) -> bytes:
    head = HEADER.pack((seq + 1) % 65536, session, opcode, len(data), req_opcode, 0, offset)
    return (head + data).ljust(PAYLOAD_BYTES, b"\0")


def reply_message(m, payload: bytes) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_file_transfer_protocol_message(0, m.get_srcSystem(), m.get_srcComponent(), list(payload))
