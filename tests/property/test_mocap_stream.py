"""The compiled ATT_POS_MOCAP encoder (`sitl.mavlink.mocap_stream`) against pymavlink: every
frame byte for byte what pymavlink's `pack` gives, on random captures, with each body's own
sequence numbers."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink.mocap_stream import MocapFrameWriter, covariance
from sitl.sensors.mocap import BodyId

coord = st.floats(-1e4, 1e4, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)
pose = st.tuples(coord, coord, coord, unit, unit, unit, unit)
body = st.builds(BodyId, st.integers(1, 255), st.integers(0, 5))


def pymavlink_frame(capture_us, p, cov, seq, sys_id, comp_id) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    mav.seq = seq
    return bytes(mavlink.MAVLink_att_pos_mocap_message(capture_us, p[3:], p[0], p[1], p[2], cov).pack(mav))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2**53), st.lists(st.tuples(body, pose), min_size=1, max_size=12,
                                                          unique_by=lambda b: b[0])), min_size=1, max_size=4),
       st.floats(0.0, 1.0), st.floats(0.0, math.radians(10.0)))
def test_every_mocap_frame_is_pymavlinks(captures, sigma_p, sigma_a):
    cov = covariance(sigma_p ** 2, sigma_a ** 2)
    writer = MocapFrameWriter(cov)
    seq: dict[BodyId, int] = {}
    for capture_us, seen in captures:
        frames = writer.frames(capture_us, tuple(b for b, _ in seen), np.array([p for _, p in seen]))
        assert len(frames) == len(seen)
        for (b, p), frame in zip(seen, frames):
            assert frame == pymavlink_frame(capture_us, p, cov.tolist(), seq.get(b, 0), b.sys_id, b.comp_id)
            seq[b] = (seq.get(b, 0) + 1) % 256
