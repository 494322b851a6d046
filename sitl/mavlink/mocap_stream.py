"""The motion-capture stream's ATT_POS_MOCAP frames, a capture's in one compiled call.

One frame per body (docs/mocap.md): time_usec the capture's instant, q, x, y, z the body's noisy
pose (NED, body FRD), covariance the mocap's configured noise, from the body's system id and
component, each body's own sequence numbers. Written as `sitl.mavlink.compiled_streams` writes
its frames (`write_frame`: the layout and CRC extra read from pymavlink's class);
tests/property/test_mocap_stream.py checks every frame byte for byte against pymavlink's `pack`.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink.compiled_streams import layout, write_frame
from sitl.sensors.mocap import BodyId

MESSAGE = mavlink.MAVLink_att_pos_mocap_message
N_VALUES = 1 + 4 + 3 + 21  # time_usec, q, x, y, z, covariance (declaration order)
FRAME_BYTES = 12 + MESSAGE.unpacker.size
_codes, _sources = layout(MESSAGE)
CODES, SOURCES = np.array(_codes, dtype=np.int64), np.array(_sources, dtype=np.int64)  # constants to numba
MSG_ID, CRC_EXTRA = MESSAGE.id, MESSAGE.crc_extra


def covariance(position_var: float, attitude_var: float) -> np.ndarray:
    """The upper triangle of the 6x6 (x, y, z, roll, pitch, yaw) covariance, row by row: the diagonal only."""
    cov = np.zeros(21)
    cov[[0, 6, 11]] = position_var
    cov[[15, 18, 20]] = attitude_var
    return cov


@njit(cache=True)
def encode_mocap_frames(capture_us, poses, sys_ids, comp_ids, seqs, cov, buf, ends):
    """Body k's frame (poses[k]: position NED, q FRD to NED) after body k - 1's in buf; ends[k]
    is where it ends. Returns that of the last."""
    vals = np.zeros(N_VALUES)
    vals[0] = capture_us
    for j in range(21):
        vals[8 + j] = cov[j]
    at = 0
    for k in range(poses.shape[0]):
        for j in range(4):
            vals[1 + j] = poses[k, 3 + j]
        for j in range(3):
            vals[5 + j] = poses[k, j]
        at = write_frame(buf, at, CODES, SOURCES, vals, MSG_ID, CRC_EXTRA, seqs[k], sys_ids[k], comp_ids[k])
        ends[k] = at
    return at


class MocapFrameWriter:
    """The mocap link's frames: each body's sequence numbers, and the buffers `encode_mocap_frames` writes."""

    def __init__(self, cov: np.ndarray):
        self.cov = cov
        self._seq: dict[BodyId, int] = {}
        self._bodies: tuple[BodyId, ...] = ()
        self._sys_ids = self._comp_ids = np.zeros(0, dtype=np.int64)
        self.buf = np.zeros(0, dtype=np.uint8)
        self.ends = np.zeros(0, dtype=np.int64)

    def frames(self, capture_us: int, bodies: tuple[BodyId, ...], poses: np.ndarray) -> list[bytes]:
        """One frame per body (poses[k]: bodies[k]'s pose), from the body's system id and component."""
        n = len(bodies)
        if bodies != self._bodies:  # the bodies seen change only with a fault
            self._bodies = bodies
            self._sys_ids = np.array([b.sys_id for b in bodies], dtype=np.int64)
            self._comp_ids = np.array([b.comp_id for b in bodies], dtype=np.int64)
            self.buf, self.ends = np.zeros(n * FRAME_BYTES, dtype=np.uint8), np.zeros(n, dtype=np.int64)
        seqs = [self._seq.get(b, 0) for b in bodies]
        for b, s in zip(bodies, seqs):
            self._seq[b] = (s + 1) % 256
        end = encode_mocap_frames(capture_us, poses, self._sys_ids, self._comp_ids, np.array(seqs, dtype=np.int64),
                                  self.cov, self.buf, self.ends)
        data = self.buf[:end].tobytes()
        cuts = self.ends[:n].tolist()
        return [data[a:b] for a, b in zip([0, *cuts[:-1]], cuts)]
