"""The high-rate streams encoded in compiled code: a link's due ones in one call, frames and all.

ATTITUDE, ATTITUDE_QUATERNION, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE_TARGET,
POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW and HIGHRES_IMU are most of what a vehicle sends
(the GCS link sends the first seven at 50 Hz, the onboard link the first four at 30-100 Hz and
HIGHRES_IMU at the rate a companion asks for: every period in the lockstep loop); ODOMETRY,
ALTITUDE and TIMESYNC (the onboard link's at 30, 10 and 10 Hz) are most of the rest.
`encode_frames` computes their fields from a snapshot's row (`snapshot_row`) as
`sitl.mavlink.streams`' encoders do and writes each as the unsigned MAVLink 2 frame
`sitl.mavlink.wire.pack` gives: fields in wire order, the payload's trailing zeros dropped,
CRC-16/MCRF4XX with the CRC extra. pymavlink stays
the codec of record: the formats, wire order and CRC extras are read from its classes, and
tests/property/test_compiled_streams.py checks every frame byte for byte against pymavlink's
`pack` of `streams`' message on random snapshots.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from numba import njit
from pymavlink.dialects.v20 import common as mavlink

from sitl.environment import MAG_FIELD_NED_GAUSS, pressure_pa, temperature_c
from sitl.geo import project
from sitl.mavlink.snapshot import VehicleSnapshot
from sitl.mavlink.streams import HIGHRES_IMU_FIELDS, PWM_DISARMED, PWM_MAX, PWM_MIN
from sitl.rotation import q_rotate_inv, q_to_euler

M = mavlink
#: the messages, in slot order (a slot is an index into the tables below)
MESSAGES = (M.MAVLink_attitude_message, M.MAVLink_attitude_quaternion_message, M.MAVLink_global_position_int_message,
            M.MAVLink_local_position_ned_message, M.MAVLink_attitude_target_message,
            M.MAVLink_position_target_local_ned_message, M.MAVLink_servo_output_raw_message,
            M.MAVLink_highres_imu_message, M.MAVLink_odometry_message, M.MAVLink_altitude_message,
            M.MAVLink_timesync_message)
SLOT = {cls.id: k for k, cls in enumerate(MESSAGES)}
(ATTITUDE, ATTITUDE_QUATERNION, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE_TARGET, POSITION_TARGET, SERVO,
 HIGHRES_IMU, ODOMETRY, ALTITUDE, TIMESYNC) = range(11)
SLOT_BITS = 4  # a slot's bits in `encode_frames`' slots (a link's due ones fit an int64)

#: a snapshot's row (`snapshot_row`)
R_T_US, R_POS, R_VEL, R_Q, R_RATES = 0, 1, 4, 7, 11
R_ATT_Q, R_ATT_RATES, R_ATT_THRUST = 14, 18, 21
R_PT, R_PT_POS, R_PT_VEL, R_PT_HAS_VEL, R_PT_ACC, R_PT_HAS_ACC, R_PT_YAW, R_PT_YAWSPEED = 22, 23, 26, 29, 30, 33, 34, 35
R_MOTORS, R_MOTOR_OUT = 36, 37  # R_MOTORS: 1 with motor outputs (armed), 0 without
R_IMU_T, R_ACCEL, R_GYRO = 41, 42, 45  # the IMU sample's time [us], specific force and rates (FRD)
R_GEO = 48  # lat0, lon0 [rad], sin and cos lat0, lat0 and lon0 [deg], the reference's altitude AMSL
R_HOME_ALT, R_ORIGIN = 55, 56  # home's altitude AMSL; the vehicle's start point (north, east) from the reference
N_R = 58

_CODES = {"B": 0, "b": 1, "H": 2, "h": 3, "I": 4, "i": 5, "Q": 6, "q": 7, "f": 8, "d": 9}
_SIZES = np.array([1, 1, 2, 2, 4, 4, 8, 8, 4, 8], dtype=np.int64)
MAX_FIELDS = max(sum(cls.lengths) for cls in MESSAGES)  # elements (array members one by one) of the largest


def layout(cls) -> tuple[list[int], list[int]]:
    """Per element of the payload in wire order: its type code and its index among the
    message's values in declaration order (arrays flattened)."""
    length = dict(zip(cls.ordered_fieldnames, cls.lengths))  # 1, or an array's length
    flat_at, at = {}, 0
    for name in cls.fieldnames:
        flat_at[name] = at
        at += length[name]
    fmt = bytes(cls.native_format)[1:].decode()  # one character per wire-order field
    codes, src = [], []
    for name, n, ch in zip(cls.ordered_fieldnames, cls.lengths, fmt):
        for j in range(n):
            codes.append(_CODES[ch])
            src.append(flat_at[name] + j)
    return codes, src


def _tables():
    codes = np.full((len(MESSAGES), MAX_FIELDS), -1, dtype=np.int64)
    src = np.zeros((len(MESSAGES), MAX_FIELDS), dtype=np.int64)
    ids = np.array([cls.id for cls in MESSAGES], dtype=np.int64)
    crc_extra = np.array([cls.crc_extra for cls in MESSAGES], dtype=np.int64)
    for k, cls in enumerate(MESSAGES):
        c, s = layout(cls)
        codes[k, :len(c)], src[k, :len(s)] = c, s
    return codes, src, ids, crc_extra


#: read by `encode_frames` as constants: numba freezes global arrays into the compiled code (and
#: its cache, which a change of this file renews; these messages' layouts are fixed by MAVLink)
CODES, SOURCES, IDS, CRC_EXTRA = _tables()


_ROW = struct.Struct(f"={N_R}d")  # a row's doubles, written straight into its buffer (faster than numpy's from a tuple)


def snapshot_row(s: VehicleSnapshot, row: np.ndarray | None = None) -> np.ndarray:
    """What the compiled encoders read of a snapshot, written into row (a new one if None)."""
    row = np.empty(N_R) if row is None else row
    e, a, pt, out, imu = s.est, s.attitude_target, s.position_target, s.motor_outputs, s.imu
    if pt is None:
        target = (0.0, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, 0.0, math.nan, math.nan, math.nan,
                  0.0, math.nan, math.nan)
    else:
        p = pt.position_ned or (None, None, None)
        v, acc = pt.velocity_ned, pt.acceleration_ned
        target = (1.0, *(math.nan if c is None else c for c in p), *(v or (math.nan,) * 3), 0.0 if v is None else 1.0,
                  *(acc or (math.nan,) * 3), 0.0 if acc is None else 1.0, pt.yaw, pt.yawspeed)
    motors = (0.0, 0.0, 0.0, 0.0, 0.0) if out is None else (1.0, *out)
    _ROW.pack_into(row, 0, s.t_us, *e.position_ned_m, *e.velocity_ned_m_s, *e.q, *e.rates_frd_rad_s, *a.q,
                   *a.body_rates_rad_s, a.thrust, *target, *motors, imu.t_us, *imu.accel_frd_m_s2, *imu.gyro_frd_rad_s,
                   *s.geo.row, s.home.alt_amsl_m, s.origin_ned_m[0], s.origin_ned_m[1])
    return row


@njit(cache=True)
def _values(slot, r, vals):
    """The message's field values in declaration order (arrays flattened), as `streams` gives them."""
    t_ms = float(int(r[R_T_US]) // 1000)
    if slot == ATTITUDE:
        roll, pitch, yaw = q_to_euler((r[R_Q], r[R_Q + 1], r[R_Q + 2], r[R_Q + 3]))
        vals[0], vals[1], vals[2], vals[3] = t_ms, roll, pitch, yaw
        vals[4], vals[5], vals[6] = r[R_RATES], r[R_RATES + 1], r[R_RATES + 2]
    elif slot == ATTITUDE_QUATERNION:
        vals[0] = t_ms
        for k in range(4):
            vals[1 + k] = r[R_Q + k]
            vals[8 + k] = 0.0
        vals[5], vals[6], vals[7] = r[R_RATES], r[R_RATES + 1], r[R_RATES + 2]
    elif slot == GLOBAL_POSITION_INT:
        n, e, d = r[R_POS], r[R_POS + 1], r[R_POS + 2]
        lat, lon = project(r[R_GEO], r[R_GEO + 1], r[R_GEO + 2], r[R_GEO + 3], r[R_GEO + 4], r[R_GEO + 5],
                           n + r[R_ORIGIN], e + r[R_ORIGIN + 1])
        alt = r[R_GEO + 6] - d
        yaw = q_to_euler((r[R_Q], r[R_Q + 1], r[R_Q + 2], r[R_Q + 3]))[2]
        vals[0] = t_ms
        vals[1], vals[2] = float(int(round(lat * 1e7))), float(int(round(lon * 1e7)))
        vals[3], vals[4] = float(int(round(alt * 1000.0))), float(int(round((alt - r[R_HOME_ALT]) * 1000.0)))
        for k in range(3):
            vals[5 + k] = float(int(round(r[R_VEL + k] * 100.0)))
        vals[8] = float(int(round(math.degrees(yaw) * 100.0)) % 36000)
    elif slot == LOCAL_POSITION_NED:
        vals[0] = t_ms
        for k in range(3):
            vals[1 + k], vals[4 + k] = r[R_POS + k], r[R_VEL + k]
    elif slot == ATTITUDE_TARGET:
        vals[0], vals[1] = t_ms, 0.0
        for k in range(4):
            vals[2 + k] = r[R_ATT_Q + k]
        vals[6], vals[7], vals[8] = r[R_ATT_RATES], r[R_ATT_RATES + 1], r[R_ATT_RATES + 2]
        vals[9] = r[R_ATT_THRUST]
    elif slot == POSITION_TARGET:
        has = r[R_PT] != 0.0
        mask = 0
        if not has or math.isnan(r[R_PT_POS]) or math.isnan(r[R_PT_POS + 1]) or math.isnan(r[R_PT_POS + 2]):
            mask |= 0b111
        if not has or r[R_PT_HAS_VEL] == 0.0:
            mask |= 0b111000
        if not has or r[R_PT_HAS_ACC] == 0.0:
            mask |= 0b111000000
        vals[0], vals[1], vals[2] = t_ms, float(mavlink.MAV_FRAME_LOCAL_NED), float(mask)
        for k in range(3):
            vals[3 + k] = r[R_PT_POS + k] if has else math.nan
            vals[6 + k] = r[R_PT_VEL + k] if has else math.nan
            vals[9 + k] = r[R_PT_ACC + k] if has else math.nan
        vals[12] = r[R_PT_YAW] if has else math.nan
        vals[13] = r[R_PT_YAWSPEED] if has else math.nan
    elif slot == ODOMETRY:
        vals[0], vals[1], vals[2] = r[R_T_US], float(mavlink.MAV_FRAME_LOCAL_NED), float(mavlink.MAV_FRAME_BODY_FRD)
        q = (r[R_Q], r[R_Q + 1], r[R_Q + 2], r[R_Q + 3])
        vb = q_rotate_inv(q, (r[R_VEL], r[R_VEL + 1], r[R_VEL + 2]))
        for k in range(3):
            vals[3 + k], vals[10 + k], vals[13 + k] = r[R_POS + k], vb[k], r[R_RATES + k]
        for k in range(4):
            vals[6 + k] = q[k]
        for k in range(42):  # the covariances unknown: NaN first, as MAVLink says, then zeros
            vals[16 + k] = math.nan if k % 21 == 0 else 0.0
        vals[58], vals[59], vals[60] = 0.0, float(mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT), 100.0
    elif slot == ALTITUDE:
        alt = r[R_GEO + 6] - r[R_POS + 2]
        local = -r[R_POS + 2]
        vals[0], vals[1], vals[2], vals[3] = r[R_T_US], alt, alt, local
        vals[4], vals[5], vals[6] = alt - r[R_HOME_ALT], math.nan, local
    elif slot == TIMESYNC:  # a request (tc1 0) carrying the simulated time in ns, as PX4 sends them
        vals[0], vals[1] = 0.0, float(int(r[R_T_US]) * 1000)
    elif slot == HIGHRES_IMU:
        vals[0] = r[R_IMU_T]
        for k in range(3):
            vals[1 + k], vals[4 + k] = r[R_ACCEL + k], r[R_GYRO + k]
        mag = q_rotate_inv((r[R_Q], r[R_Q + 1], r[R_Q + 2], r[R_Q + 3]), MAG_FIELD_NED_GAUSS)
        vals[7], vals[8], vals[9] = mag
        alt = r[R_GEO + 6] - r[R_POS + 2]
        vals[10], vals[11], vals[12], vals[13] = pressure_pa(alt) / 100.0, 0.0, alt, temperature_c(alt)
        vals[14], vals[15] = float(HIGHRES_IMU_FIELDS), 0.0
    else:  # SERVO_OUTPUT_RAW
        vals[0], vals[1] = float(int(r[R_T_US]) & 0xFFFFFFFF), 0.0
        for k in range(4):
            u = r[R_MOTOR_OUT + k]
            vals[2 + k] = float(int(round(PWM_MIN + (PWM_MAX - PWM_MIN) * u))) if r[R_MOTORS] != 0.0 else PWM_DISARMED
        for k in range(6, 18):
            vals[k] = 0.0


@njit(cache=True)
def _crc(byte, crc):
    """CRC-16/MCRF4XX (MAVLink's X.25) of one more byte."""
    tmp = byte ^ (crc & 0xFF)
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def _put(buf, at, code, v):
    """v as the type code's little-endian bytes at buf[at:]; the bytes written."""
    if code == 8:  # float: its IEEE 754 bits
        x = np.float32(v).view(np.uint32)
        buf[at], buf[at + 1], buf[at + 2], buf[at + 3] = x & 0xFF, (x >> 8) & 0xFF, (x >> 16) & 0xFF, x >> 24
        return 4
    if code == 9:  # double
        y = np.float64(v).view(np.uint64)
        for k in range(8):
            buf[at + k] = (y >> np.uint64(8 * k)) & np.uint64(0xFF)
        return 8
    n = _SIZES[code]
    z = int(v)
    for k in range(n):
        buf[at + k] = (z >> (8 * k)) & 0xFF
    return n


@njit(cache=True)
def write_frame(buf, at, codes, sources, vals, msgid, crc_extra, seq, sys_id, comp_id):
    """One message's unsigned MAVLink 2 frame at buf[at:]: its payload's elements (type codes,
    and where each is among vals: `layout`) in wire order, the trailing zeros dropped, then the
    header and the CRC. Returns where the frame ends."""
    p = at + 10
    end = p
    for j in range(codes.shape[0]):
        code = codes[j]
        if code < 0:
            break
        end += _put(buf, end, code, vals[sources[j]])
    while end > p + 1 and buf[end - 1] == 0:  # MAVLink 2 drops the payload's trailing zeros, keeps one byte
        end -= 1
    buf[at], buf[at + 1], buf[at + 2], buf[at + 3] = 0xFD, end - p, 0, 0
    buf[at + 4], buf[at + 5], buf[at + 6] = seq & 0xFF, sys_id, comp_id
    buf[at + 7], buf[at + 8], buf[at + 9] = msgid & 0xFF, (msgid >> 8) & 0xFF, (msgid >> 16) & 0xFF
    crc = 0xFFFF
    for j in range(at + 1, end):
        crc = _crc(buf[j], crc)
    crc = _crc(crc_extra, crc)
    buf[end], buf[end + 1] = crc & 0xFF, crc >> 8
    return end + 2


@njit(cache=True)
def encode_frames(row, slots, n_slots, seq, sys_id, comp_id, buf, ends):
    """The frames of n_slots messages (slot k in bits 4k..4k+3 of slots, in that order,
    sequence numbers from seq) written one after another into buf; ends[k] is where frame k
    ends. Returns that of the last."""
    codes, sources, ids, crc_extra = CODES, SOURCES, IDS, CRC_EXTRA
    vals = np.zeros(MAX_FIELDS)
    at = 0
    for k in range(n_slots):
        slot = (slots >> (SLOT_BITS * k)) & 15
        _values(slot, row, vals)
        at = write_frame(buf, at, codes[slot], sources[slot], vals, ids[slot], crc_extra[slot], seq + k, sys_id,
                         comp_id)
        ends[k] = at
    return at


class FrameWriter:
    """A link's buffers for `encode_frames`: room for as many frames as there are messages here,
    each of the largest whole (10 + payload + 2 bytes; the payload's trailing zeros are dropped
    after it is written)."""

    def __init__(self):
        self.buf = np.zeros(len(MESSAGES) * max(12 + cls.unpacker.size for cls in MESSAGES), dtype=np.uint8)
        self.ends = np.zeros(len(MESSAGES), dtype=np.int64)

    def frames(self, row: np.ndarray, slots: list[int], seq: int, sys_id: int, comp_id: int) -> list[bytes]:
        """The frames of these messages (slots), sequence numbers from seq."""
        code = 0
        for k, slot in enumerate(slots):
            code |= slot << (SLOT_BITS * k)
        n = len(slots)
        end = encode_frames(row, code, n, seq, sys_id, comp_id, self.buf, self.ends)
        data = self.buf[:end].tobytes()
        if n == 1:
            return [data]
        cuts = self.ends[:n].tolist()
        return [data[a:b] for a, b in zip([0, *cuts[:-1]], cuts)]
