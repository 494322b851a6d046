"""Bad input at the MAVLink boundary: nothing escapes, every rejection is counted, nothing moves.

Datagrams go straight into a vehicle endpoint of a real (socket-bound) fleet:
random bytes, valid frames with flipped bits or cut short, and well-formed
messages whose content must be refused (NaN, infinities, out-of-range values,
wrong targets).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from sitl.runtime.fleet import Fleet
from gcs.ports import sitl_port_bases
from sitl.scenario import default_scenario

ADDR = ("127.0.0.1", 40000)
INF, NAN = float("inf"), float("nan")
BAD_FLOATS = st.sampled_from([NAN, INF, -INF, 1e30, -1e30])


@pytest.fixture(scope="module")
def fleet():
    f = Fleet(default_scenario(1).on_ports(*sitl_port_bases(1)))
    for _ in range(300):  # past preflight: the vehicle would arm if asked properly
        f.step()
    yield f
    f.close()


def frame(msg) -> bytes:
    return msg.pack(mavlink.MAVLink(None, srcSystem=255, srcComponent=190))


def valid_messages():
    return [
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (1, 0, 0, 0), 0, 0, 0, 0.9),
        mavlink.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", 0.2, mavlink.MAV_PARAM_TYPE_REAL32),
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, NAN),
    ]


def invalid_messages(draw):
    """A well-formed message that must be refused, and the counter it must bump."""
    bad = draw(BAD_FLOATS)
    other = draw(st.integers(2, 254))
    return draw(
        st.sampled_from(
            [
                (mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (1, 0, 0, 0), 0, 0, 0, bad), "invalid_value"),
                (mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (bad, 0, 0, 0), 0, 0, 0, 0.9), "invalid_value"),
                (mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (0.5, 0, 0, 0), 0, 0, 0, 0.9), "invalid_value"),
                (mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, (1, 0, 0, 0), bad, 0, 0, 0.9), "invalid_value"),
                (mavlink.MAVLink_set_attitude_target_message(0, other, 1, 0, (1, 0, 0, 0), 0, 0, 0, 0.9), "wrong_target"),
                (mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, bad, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0), "invalid_value"),
                (mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, 0, 0, -5, 0, 0, 0, 0, 0, 0, bad, 0), "invalid_value"),
                (mavlink.MAVLink_set_position_target_local_ned_message(0, other, 1, 1, 0, 0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0), "wrong_target"),
                (mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 6, 0, 0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0), "unsupported"),
                (mavlink.MAVLink_command_long_message(other, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0), "wrong_target"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, bad, 0, 0, 0, 0, 0, 0), "invalid_value"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, bad, 0, 0, 0, 0, 0), "invalid_value"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, bad if not math.isnan(bad) else INF), "invalid_value"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, bad, 1000, 0, 0, 0, 0, 0), "invalid_value"),
                (mavlink.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", bad, mavlink.MAV_PARAM_TYPE_REAL32), "invalid_value"),
                (mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32), "invalid_value"),
                (mavlink.MAVLink_param_set_message(other, 1, b"MPC_THR_HOVER", 0.2, mavlink.MAV_PARAM_TYPE_REAL32), "wrong_target"),
                (mavlink.MAVLink_param_request_read_message(1, 1, b"", 9999), "invalid_value"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_REPOSITION, 0, -1, 1, 0, NAN, bad if not math.isnan(bad) else INF, 8.5, 500), "invalid_value"),
                (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 1, bad, -1, 0, 0, 0, 0), "invalid_value"),
                (mavlink.MAVLink_manual_control_message(1, draw(st.sampled_from([-1001, 1001, 5000])), 0, 500, 0, 0), "invalid_value"),
                (mavlink.MAVLink_manual_control_message(other, 0, 0, 500, 0, 0), "wrong_target"),
                (mavlink.MAVLink_mission_count_message(other, 1, 3, 0), "wrong_target"),
                (mavlink.MAVLink_mission_request_int_message(1, 1, 7, 0), "invalid_value"),
                (mavlink.MAVLink_set_mode_message(other, 1, 3 << 16), "wrong_target"),
                (mavlink.MAVLink_file_transfer_protocol_message(0, other, 1, [0] * 251), "wrong_target"),
            ]
        )
    )


@st.composite
def corrupted_frame(draw) -> bytes:
    raw = bytearray(frame(draw(st.sampled_from(valid_messages()))))
    if draw(st.booleans()):
        for pos in draw(st.lists(st.integers(1, len(raw) - 1), min_size=1, max_size=4, unique=True)):
            raw[pos] ^= 1 << draw(st.integers(0, 7))
        return bytes(raw)
    return bytes(raw[: draw(st.integers(1, len(raw) - 1))])


def assert_still(fleet, armed_before=False):
    ap = fleet.autopilots[0]
    assert ap.armed == armed_before
    for _ in range(5):
        fleet.step()
    assert np.all(fleet.sim.X[0, 0:6] == 0.0)


def rejected(fleet) -> int:
    return fleet.endpoints[0].link_errors().total


SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(data=st.binary(min_size=1, max_size=600))
def test_random_bytes_are_counted_and_harmless(fleet, data):
    ep = fleet.endpoints[0]
    before = rejected(fleet)
    ep.handle(ep.onboard, data, ADDR, fleet.t_us)
    assert rejected(fleet) > before
    assert_still(fleet)


@SETTINGS
@given(data=corrupted_frame())
def test_corrupted_frames_are_counted_and_harmless(fleet, data):
    ep = fleet.endpoints[0]
    hover = ep.params["MPC_THR_HOVER"]
    before = rejected(fleet)
    ep.handle(ep.links[1], data, ADDR, fleet.t_us)
    assert rejected(fleet) > before
    assert ep.params["MPC_THR_HOVER"] == hover
    assert_still(fleet)


@SETTINGS
@given(case=st.data())
def test_well_formed_but_invalid_messages_are_rejected_by_reason(fleet, case):
    msg, reason = invalid_messages(case.draw)
    ep = fleet.endpoints[0]
    hover = ep.params["MPC_THR_HOVER"]
    counts = dict(ep.errors)
    ep.handle(ep.onboard, frame(msg), ADDR, fleet.t_us)
    assert ep.errors[reason] == counts.get(reason, 0) + 1
    assert sum(ep.errors.values()) == sum(counts.values()) + 1
    assert ep.params["MPC_THR_HOVER"] == hover
    assert_still(fleet)


@settings(max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(junk=st.binary(min_size=1, max_size=40).filter(lambda b: 0xFD not in b and 0xFE not in b))
def test_parser_resynchronises_after_junk(fleet, junk):
    """Junk before a valid frame is counted, and the frame behind it still gets through."""
    ep = fleet.endpoints[0]
    before = rejected(fleet)
    request = mavlink.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1)
    queued = len(ep.onboard.transport._queue)
    ep.handle(ep.onboard, junk + frame(request), ADDR, fleet.t_us)
    assert rejected(fleet) == before + 1
    assert len(ep.onboard.transport._queue) == queued + 1  # the PARAM_VALUE reply
    ep.onboard.transport._queue.clear()


def test_the_same_messages_valid_do_act(fleet):
    """The control: the valid originals are accepted (so the tests above can fail)."""
    ep = fleet.endpoints[0]
    before = rejected(fleet)
    ep.handle(ep.onboard, frame(valid_messages()[0]), ADDR, fleet.t_us)
    assert fleet.autopilots[0].armed
    ep.handle(ep.onboard, frame(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)), ADDR, fleet.t_us)
    assert not fleet.autopilots[0].armed
    assert rejected(fleet) == before


FUZZ_INPUTS = 100_000


def test_a_hundred_thousand_fuzzed_inputs_move_nothing_and_are_all_counted(fleet):
    """Issue 18: 100 000 inputs from one fixed seed, on both links: random bytes, the valid
    messages above corrupted (bits flipped or cut short), and the well-formed invalid ones
    (each case drawn with numpy, not hypothesis, to afford the count). Nothing escapes the
    boundary (no internal error), nothing arms or moves the vehicle, and every input is refused
    and counted (a corrupted frame that still checks out is as likely as a CRC-16 collision)."""
    rng = np.random.default_rng(18)
    ep = fleet.endpoints[0]
    hover = ep.params["MPC_THR_HOVER"]
    templates = [bytearray(frame(m)) for m in valid_messages()]
    bad_frames = [
        frame(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, (1, 0, 0, 0), 0, 0, 0, NAN)),
        frame(mavlink.MAVLink_set_attitude_target_message(0, 7, 1, 0, (1, 0, 0, 0), 0, 0, 0, 0.9)),
        frame(mavlink.MAVLink_command_long_message(9, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)),
        frame(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, INF, 0, 0, 0, 0, 0, 0)),
        frame(mavlink.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", NAN, mavlink.MAV_PARAM_TYPE_REAL32)),
        frame(mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, INF, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)),
    ]
    before = rejected(fleet)
    for k in range(FUZZ_INPUTS):
        kind = rng.integers(3)
        if kind == 0:
            data = rng.bytes(int(rng.integers(1, 300)))
        elif kind == 1:
            raw = bytearray(templates[int(rng.integers(len(templates)))])
            if rng.random() < 0.5:
                for pos in rng.choice(np.arange(1, len(raw)), size=int(rng.integers(1, 5)), replace=False):
                    raw[pos] ^= 1 << int(rng.integers(8))
                data = bytes(raw)
            else:
                data = bytes(raw[: int(rng.integers(1, len(raw)))])
        else:
            data = bad_frames[int(rng.integers(len(bad_frames)))]
        ep.handle(ep.links[int(rng.integers(2))], data, ADDR, fleet.t_us)
        if k % 5000 == 0:
            for lk in ep.links:
                lk.transport._queue.clear()  # replies to the fuzzer (COMMAND_ACK of refusals) are not the point
            fleet.step()
    assert ep.errors["internal"] == 0
    assert rejected(fleet) - before >= FUZZ_INPUTS - 2  # all refused, but for a CRC collision or two
    assert ep.params["MPC_THR_HOVER"] == hover
    assert_still(fleet)
