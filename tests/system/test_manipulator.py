"""Paper 003's arm over MAVLink: joints commanded by SET_ACTUATOR_CONTROL_TARGET (group 2) and
reported by ACTUATOR_OUTPUT_STATUS, bad commands rejected and counted."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs" / "scenarios" / "manipulator.toml"


def test_joints_follow_mavlink_commands_and_are_reported(sitl):
    sim = sitl(str(SCENARIO), "--realtime")
    p = sim.ports
    api = MavlinkUdp(bind=("127.0.0.1", p.onboard_remote))
    try:
        first = api.wait_for(lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS", 3.0)
        assert first is not None and first.active == 0b1111
        assert list(first.actuator[:4]) == pytest.approx([0.0] * 4, abs=1e-6)
        target = [0.5, -0.4, 0.3, 1.0]  # rad
        controls = [a / math.pi for a in target] + [0.0] * 4
        bad = [[math.nan] + controls[1:], [1.5] + controls[1:]]
        for c in bad:  # rejected at the boundary, the arm does not move
            api.send(mavlink.MAVLink_set_actuator_control_target_message(0, 2, 1, 1, c))
        api.send(mavlink.MAVLink_set_actuator_control_target_message(0, 3, 1, 1, controls))  # wrong group
        api.send(mavlink.MAVLink_set_actuator_control_target_message(0, 2, 7, 1, controls))  # wrong target
        still = api.collect(0.5)
        status = [m for m in still if m.get_type() == "ACTUATOR_OUTPUT_STATUS"]
        assert status and max(abs(a) for a in status[-1].actuator[:4]) < 1e-3
        api.send(mavlink.MAVLink_set_actuator_control_target_message(0, 2, 1, 1, controls))
        status = [m for m in api.collect(1.5) if m.get_type() == "ACTUATOR_OUTPUT_STATUS"]
        assert len(status) >= 50  # 50 Hz
        assert list(status[-1].actuator[:4]) == pytest.approx(target, abs=0.05)  # 2 rad/s servos, 1.5 s
        assert status[-1].time_usec > status[0].time_usec
    finally:
        api.close()
    assert sim.stop() == 0
    counters = re.search(r"rejected (\d+) \(malformed (\d+), wrong target (\d+), invalid (\d+), unsupported (\d+)\)",
                         sim.output())
    assert counters is not None
    rejected, _, wrong_target, invalid, unsupported = map(int, counters.groups())
    assert (wrong_target, invalid, unsupported) == (1, 2, 1) and rejected == 4
