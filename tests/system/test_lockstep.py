"""Lockstep: a scripted pymavlink companion answering every stamped telemetry period.

The companion acts on simulated time only (the stamps it receives), so two runs
of the same scenario must give the same telemetry, bit for bit.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

pytestmark = pytest.mark.slow

STAMPED_MS = {"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "SYSTEM_TIME",
              "POSITION_TARGET_LOCAL_NED"}
STAMPED_US = {"HIGHRES_IMU", "ODOMETRY", "ALTITUDE"}


def stamp_ms(m) -> int | None:
    t = m.get_type()
    if t in STAMPED_MS:
        return m.time_boot_ms
    if t in STAMPED_US:
        return m.time_usec // 1000
    return None


def q_roll(roll: float):
    return (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)


class ScriptedCompanion:
    """Arms at 0.5 s, switches to OFFBOARD at 0.6 s, climbs with a roll doublet, answers every stamp."""

    def __init__(self, port: int, hover: float):
        self.link = MavlinkUdp(bind=("127.0.0.1", port), sys_id=245, comp_id=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.hover = hover
        self.log: list[tuple] = []
        self.answered = -1
        self.sent = set()

    def setpoint(self, t_s: float):
        roll = math.radians(8.0) if 2.0 <= t_s < 2.5 else (-math.radians(8.0) if 2.5 <= t_s < 3.0 else 0.0)
        thrust = self.hover * (1.25 if 0.6 <= t_s < 2.0 else 1.0) if t_s >= 0.6 else 0.0
        return q_roll(roll), thrust

    def once(self, t_s: float, name: str, msg) -> None:
        if t_s >= {"arm": 0.5, "offboard": 0.6}[name] and name not in self.sent:
            self.link.send(msg)
            self.sent.add(name)

    def run_until(self, end_s: float, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        newest = -1
        while newest < end_s * 1000 and time.monotonic() < deadline:
            for m in self.link.poll(0.2):
                s = stamp_ms(m)
                if s is None:
                    continue
                newest = max(newest, s)
                if m.get_type() == "LOCAL_POSITION_NED":
                    self.log.append((s, m.x, m.y, m.z, m.vx, m.vy, m.vz))
                elif m.get_type() == "ATTITUDE":
                    self.log.append((s, m.roll, m.pitch, m.yaw, m.rollspeed))
            if newest > self.answered:
                t_s = newest / 1000.0
                self.once(t_s, "arm", mavlink.MAVLink_command_long_message(
                    1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
                # commands before the answer: the answer releases the SITL's period, and what comes
                # after it may arrive a period later under load (a race, not determinism)
                self.once(t_s, "offboard", mavlink.MAVLink_command_long_message(
                    1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
                q, thrust = self.setpoint(t_s)
                self.link.send(mavlink.MAVLink_set_attitude_target_message(newest, 1, 1, 0b111, q, 0, 0, 0, thrust))
                self.answered = newest
        assert newest >= end_s * 1000, "lockstep run did not reach its end"

    def close(self) -> None:
        self.link.close()


def fly(sitl) -> list[tuple]:
    sim = sitl("--lockstep", "--preflight", "0.4", "--lockstep-timeout", "10")  # a loaded machine stays in lockstep
    companion = ScriptedCompanion(sim.ports.onboard_remote, hover=0.545)
    try:
        companion.run_until(4.0)
        return companion.log
    finally:
        companion.close()


def test_lockstep_runs_are_identical_bit_for_bit(sitl):
    a = fly(sitl)
    b = fly(sitl)
    n = min(len(a), len(b))
    assert n > 500
    assert a[:n] == b[:n]
    # and the flight really happened: climbed, rolled both ways
    z = [row[3] for row in a if len(row) == 7]
    rolls = [row[1] for row in a if len(row) == 5]
    assert min(z) < -0.5
    assert max(rolls) > math.radians(6) and min(rolls) < -math.radians(6)


def test_time_waits_for_the_companion(sitl):
    sim = sitl("--lockstep", "--preflight", "0.4")
    companion = ScriptedCompanion(sim.ports.onboard_remote, hover=0.545)
    try:
        companion.run_until(1.0)
        last = companion.answered
        # stop answering for 2 s: the SITL waits, drops the companion after 0.5 s, then holds time
        # still (lockstep_idle = wait), repeating the current stamp so that a companion can rejoin
        seen = companion.link.collect(2.0)
        stamps = [stamp_ms(m) for m in seen if stamp_ms(m) is not None]
        assert stamps and max(stamps) - last <= 12  # at most the periods up to the next stamped one
        texts = [m.text for m in seen if m.get_type() == "STATUSTEXT"]
        assert any("did not answer in 0.5 s" in t for t in texts), texts
        frozen = [m for m in seen if m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms == max(stamps)]
        assert len(frozen) >= 50  # the beacon, every 10 ms (every 0.1 s would give at most ~20)
        # answering again resumes
        companion.run_until(2.0)
    finally:
        companion.close()


def test_a_signal_stops_the_sitl_while_it_waits_for_an_answer(sitl):
    """SIGTERM reaches a SITL waiting up to its lockstep timeout (60 s) for a silent companion:
    it stops and exits 0 within the 10 s `stop` grants before it kills (as `gcs run` does), not
    when the wait runs out."""
    sim = sitl("--lockstep", "--preflight", "0.4", "--lockstep-timeout", "60")
    companion = ScriptedCompanion(sim.ports.onboard_remote, hover=0.545)
    try:
        companion.run_until(0.5)  # joined, then silent: the SITL waits for the next answer
        time.sleep(0.5)
        code = sim.stop()
    finally:
        companion.close()
    assert code == 0 and "sitl: stopped at" in sim.output()
