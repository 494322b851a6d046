"""NED/FRD <-> ENU/FLU conversions of the companion's link layer (property tests)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from flightstack.link import frames

finite = st.floats(-1e3, 1e3, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)
quat = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda q: sum(c * c for c in q) > 0.01)


def unit(q):
    q = np.asarray(q, float)
    return q / np.linalg.norm(q)


def rot(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


@given(vec3)
def test_world_vectors_round_trip(v):
    assert np.allclose(frames.enu_to_ned(frames.ned_to_enu(v)), v)
    assert np.allclose(frames.flu_to_frd(frames.frd_to_flu(v)), v)


@settings(max_examples=300)
@given(quat, vec3)
def test_attitude_conversion_rotates_the_same_physical_vector(q, v_body_frd):
    q_ned = unit(q)
    q_enu = frames.q_ned_frd_to_enu_flu(q_ned)
    assert abs(np.linalg.norm(q_enu) - 1.0) < 1e-12
    world_ned = rot(q_ned) @ np.asarray(v_body_frd)
    assert np.allclose(rot(q_enu) @ frames.frd_to_flu(v_body_frd), frames.ned_to_enu(world_ned), atol=1e-9)


@settings(max_examples=300)
@given(quat)
def test_attitude_round_trip(q):
    q_ned = unit(q)
    back = frames.q_enu_flu_to_ned_frd(frames.q_ned_frd_to_enu_flu(q_ned))
    assert np.allclose(back, q_ned, atol=1e-12) or np.allclose(back, -q_ned, atol=1e-12)


@given(st.floats(-math.pi, math.pi))
def test_heading(yaw_ned):
    q_ned = np.array([math.cos(yaw_ned / 2), 0.0, 0.0, math.sin(yaw_ned / 2)])
    q_enu = frames.q_ned_frd_to_enu_flu(q_ned)
    R = rot(q_enu)
    yaw_enu = math.atan2(R[1, 0], R[0, 0])
    assert math.isclose(math.cos(yaw_enu - frames.yaw_ned_to_enu(yaw_ned)), 1.0, abs_tol=1e-12)
    assert math.isclose(frames.yaw_enu_to_ned(frames.yaw_ned_to_enu(yaw_ned)), yaw_ned, abs_tol=1e-12) or abs(yaw_ned) > math.pi - 1e-9


def test_level_north_is_level_with_yaw_90_in_enu():
    q = frames.q_ned_frd_to_enu_flu([1.0, 0.0, 0.0, 0.0])
    assert np.allclose(rot(q) @ [1, 0, 0], [0, 1, 0])  # nose points north = +y in ENU
    assert np.allclose(rot(q) @ [0, 0, 1], [0, 0, 1])  # body up is world up
