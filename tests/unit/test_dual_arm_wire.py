"""Paper 002's arms on the wire (docs/dual_arm.md): the motors' torque commands checked at the
SITL's boundary, the joint state and wrist force/torque checked at the companion's, and the
companion's encoder read back by the SITL's validator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightstack.link import decode, encode
from flightstack.topics import JointState, WristWrench
from sitl.mavlink import inbound
from sitl.mavlink.cable_arm_telemetry import _float_array

LIMITS = (30.0, 30.0, 30.0)


def command(target=1, group=3, controls=(0.1, -0.5, 1.0)):
    return mavlink.MAVLink_set_actuator_control_target_message(0, group, target, 1, list(controls) + [0.0] * 5)


def test_the_companions_torques_reach_the_sitl_as_sent():
    msg = encode.arm_torques(1, [3.0, -15.0, 45.0], LIMITS)  # the last beyond the limit: clamped
    assert inbound.set_actuator_torque_target(msg, 1, LIMITS) == pytest.approx((3.0, -15.0, 30.0))


@pytest.mark.parametrize("msg, why", [
    (command(target=2), inbound.Rejection.WRONG_TARGET),
    (command(group=2), inbound.Rejection.UNSUPPORTED),
    (command(controls=(math.nan, 0.0, 0.0)), inbound.Rejection.INVALID_VALUE),
    (command(controls=(0.0, 1.5, 0.0)), inbound.Rejection.INVALID_VALUE),
])
def test_bad_torque_commands_are_rejected_with_their_reason(msg, why):
    r = inbound.set_actuator_torque_target(msg, 1, LIMITS)
    assert isinstance(r, inbound.Rejected) and r.why == why


def test_joint_state_and_wrist_decode_and_bad_values_are_rejected():
    q, qd, th, thd, tau = ([0.1, 1.0, 0.5], [0.0, -0.2, 0.3], [0.11, 1.01, 0.5], [0.0, 0.1, 0.2], [1.0, -2.0, 0.5])
    topic = decode.debug_float_array(_float_array(4_000, b"JOINTS", 3, q + qd + th + thd + tau))
    assert isinstance(topic, JointState) and topic.t_s == pytest.approx(0.004)
    assert topic.q_rad == pytest.approx(q) and topic.theta_dot_rad_s == pytest.approx(thd)
    assert topic.tau_n_m == pytest.approx(tau)
    wrist = decode.debug_float_array(_float_array(8_000, b"WRIST_FT", 0, [1.0, 0.5, -2.0, 0.01, 0.0, 0.02]))
    assert isinstance(wrist, WristWrench) and wrist.force_n == pytest.approx([1.0, 0.5, -2.0])
    for bad in (_float_array(0, b"JOINTS", 3, [math.inf] + q[1:] + qd + th + thd + tau),
                _float_array(0, b"JOINTS", 3, [100.0] + q[1:] + qd + th + thd + tau),  # beyond 4 pi
                _float_array(0, b"JOINTS", 12, np.zeros(58)),  # 12 joints need 60 values
                _float_array(0, b"WRIST_FT", 0, [math.nan] * 6),
                _float_array(0, b"OTHER", 0, [0.0])):
        assert isinstance(decode.debug_float_array(bad), decode.Rejected)
