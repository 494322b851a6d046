"""Issue 18 end to end: a tethered fleet stops together when one of its vehicles is taken from
the companion, and a killed companion's successor resumes the carry (docs/faults.md). The
flights through a lossy link are in tests/system/test_transport.py (beside the clean run
they are measured against)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from tests.system.test_signals import stop_all

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("faults")]
ROOT = Path(__file__).resolve().parents[2]
TETHER3 = ROOT / "configs" / "scenarios" / "tether3.toml"
PX4_AUTO, PX4_AUTO_LOITER = 4, 3


def gcs_port(sitl_log: str, sysid: int) -> int:
    return int(re.search(rf"sysid {sysid} .* gcs 127\.0\.0\.1:(\d+)", sitl_log).group(1))


def test_a_vehicle_taken_out_of_offboard_mid_carry_stops_the_fleet(tmp_path):
    """A ground station switches vehicle 2 of the tethered fleet to Hold in the middle of the
    carry: its autopilot flies it; the companion stops claiming it, the two others hold, then
    land; the outcome is that failsafe and the exit code non-zero."""
    out = tmp_path / "run"
    gcs = subprocess.Popen([sys.executable, "-m", "gcs", "run", str(TETHER3), "--out", str(out), "--lockstep"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    gs = None
    try:
        deadline = time.monotonic() + 240
        log = out / "companion.csv"
        while not (log.exists() and log.read_text().count(",mission,") > 3 * 50 * 3):  # 3 s into the carry
            assert gcs.poll() is None and time.monotonic() < deadline, gcs.communicate()[1][-2000:]
            time.sleep(0.2)
        gs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{gcs_port((out / 'sitl.log').read_text(), 2)}",
                                        source_system=255)
        gs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gs.mav.command_long_send(2, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                                 mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_AUTO, PX4_AUTO_LOITER,
                                 0, 0, 0, 0)
        gcs.communicate(timeout=300)
    finally:
        if gs is not None:
            gs.close()
        stop_all(gcs, out)
    assert gcs.returncode != 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"].startswith("failsafe: sysid 2, AUTO.LOITER"), summary["outcome"]
    companion = json.loads((out / "companion.run.json").read_text())
    phases = {v["sysid"]: v["phase"] for v in companion["vehicles"]}
    assert phases == {1: "done", 2: "failsafe", 3: "done"}
    text = (out / "companion.log").read_text()
    assert text.count("the fleet is coupled and sysid 2 is out") == 2 and "holding, then landing" in text
    # the two landed: on the ground at the end of the truth log, and the tensions stayed bounded
    last = {}
    for line in (out / "truth.csv").read_text().splitlines()[1:]:
        f = line.split(",")
        last[int(f[1])] = (float(f[4]), float(f[12]))
    assert last[1][0] > -0.1 and last[3][0] > -0.1  # z NED: on the ground
    assert last[2][0] < -1.0  # held in the air by its autopilot
    assert summary["payload"]["tension_max_n"] < 3 * 2.07  # the plan's tensions: 2.00 .. 2.07 N


def payload_track(truth: Path, payload_sysid: int = 4) -> tuple[np.ndarray, np.ndarray, float]:
    """The payload's truth (t, ENU position) and the highest cable tension of any vehicle."""
    t, p, tensions = [], [], []
    for line in truth.read_text().splitlines()[1:]:
        f = line.split(",")
        if int(f[1]) == payload_sysid:
            t.append(float(f[0]))
            p.append((float(f[3]), float(f[2]), -float(f[4])))
        else:
            tensions.append(float(f[12]))
    return np.array(t), np.array(p), max(tensions)


def test_a_companion_killed_mid_carry_resumes_where_the_payload_is(sitl, tmp_path):
    """SIGKILL to the companion 9 s into tether3's carry, in lockstep: the SITL freezes time
    when its last lockstep peer is gone; a new companion joins, takes the three vehicles over
    in the air, finds the plan's time nearest to where the payload is and flies on from there
    (the plan's clock started from rest), then holds, puts down and lands. Not back to the
    first waypoint: the payload's error to the plan stays small and no cable is pulled hard."""
    truth = tmp_path / "truth.csv"
    sim = sitl(str(TETHER3), "--lockstep", "--truth-log", str(truth), n=3)
    ports = [f"udpin://127.0.0.1:{sim.ports.onboard_remote + i}" for i in range(3)]

    def companion(name: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "flightstack", "run", str(TETHER3), "--log",
                                 str(tmp_path / f"{name}.csv"), "--mocap", f"udpin://127.0.0.1:{sim.ports.mocap_remote}",
                                 *[a for p in ports for a in ("--connect", p)]],
                                stdout=open(tmp_path / f"{name}.log", "w"), stderr=subprocess.STDOUT, cwd=ROOT)

    first = companion("first")
    try:
        deadline = time.monotonic() + 240
        log = tmp_path / "first.csv"
        while not (log.exists() and log.read_text().count(",mission,") > 9 * 50 * 3):  # 9 s into the carry
            assert first.poll() is None and time.monotonic() < deadline, (tmp_path / "first.log").read_text()
            time.sleep(0.1)
        first.kill()
        first.wait()
    finally:
        if first.poll() is None:
            first.kill()
    second = companion("second")
    try:
        assert second.wait(300) == 0, (tmp_path / "second.log").read_text()
    finally:
        if second.poll() is None:
            second.kill()
            second.wait()
    said = (tmp_path / "second.log").read_text()
    assert said.count("already flying: taking over") == 3 and said.count("landed and disarmed") == 3
    resumed = re.search(r"resuming the carry at plan time ([0-9.]+) s", said)
    assert resumed and float(resumed.group(1)) > 2.0, said  # from where it was, not the start
    t, p, tension_max = payload_track(truth)
    errors = []
    for line in (tmp_path / "second.csv").read_text().splitlines()[1:]:
        f = line.split(",")
        if f[1] == "0" and f[2] == "payload":
            at = float(f[0])
            truth_at = np.array([np.interp(at, t, p[:, k]) for k in range(3)])
            errors.append(np.linalg.norm(np.array([float(x) for x in f[9:12]]) - truth_at))
    assert len(errors) > 200
    assert math.sqrt(np.mean(np.square(errors))) <= 0.05
    assert tension_max <= 3 * 2.07  # the plan's tensions: 2.00 .. 2.07 N


def test_a_lockstep_run_through_an_impaired_link_is_the_same_run_twice(tmp_path):
    """The link's draws are seeded and on simulated time, and what the companion sends is timed
    by the vehicles' clocks (TIMESYNC too): square1 through 20 % loss and 0-20 ms jitter flown
    twice gives byte-identical logs."""
    for name in ("a", "b"):
        run = subprocess.run([sys.executable, "-m", "gcs", "run", str(ROOT / "configs" / "scenarios" / "square1.toml"),
                              "--out", str(tmp_path / name), "--lockstep", "--link-loss", "0.2", "--link-jitter-ms", "20"],
                             capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
    for log in ("companion.csv", "truth.csv"):
        assert (tmp_path / "a" / log).read_bytes() == (tmp_path / "b" / log).read_bytes(), log
    counts = json.loads((tmp_path / "a" / "companion.run.json").read_text())["impairment"]
    assert counts["vehicle 0"]["lost"] > 0.15 * counts["vehicle 0"]["offered"]


def test_a_motor_failure_on_one_vehicle_of_tether3_ends_in_a_controlled_descent(tmp_path):
    """configs/scenarios/tether3_motor_failure.toml: 11.5 s into the carry vehicle 2's motor 1
    loses 35 % of its thrust; its failure detector (PX4's FD_ACT_*) reports it in SYS_STATUS,
    the companion stops the mission, and all three hold, then land together; the summary's
    outcome names the motor failure. Controlled: every vehicle upright (tilt under 60 deg),
    descending at under 2 m/s, landed and disarmed, the cables' tensions bounded."""
    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "gcs", "run", str(ROOT / "configs" / "scenarios" /
                                                                  "tether3_motor_failure.toml"),
                          "--out", str(out), "--lockstep"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 1, run.stdout[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"].startswith("aborted: sysid 2: the autopilot reports a motor failure"), summary["outcome"]
    text = (out / "companion.log").read_text()
    assert "Motor failure detected: motor 1" in text and text.count("the fleet is coupled and sysid 2 is out") == 2
    companion = json.loads((out / "companion.run.json").read_text())
    assert [v["phase"] for v in companion["vehicles"]] == ["done"] * 3  # all landed and disarmed
    rows = [line.split(",") for line in (out / "truth.csv").read_text().splitlines()[1:]]
    after = [f for f in rows if float(f[0]) >= 23.5]  # from the failure on
    vehicles = [f for f in after if int(f[1]) != 4]
    tilt_deg = max(2 * math.degrees(math.asin(min(1.0, math.hypot(float(f[9]), float(f[10]))))) for f in vehicles)
    assert tilt_deg < 60.0 and max(float(f[7]) for f in vehicles) < 2.0  # upright, no fall
    last = {int(f[1]): float(f[4]) for f in rows}
    assert all(z > -0.1 for z in last.values())  # everything on the ground, the payload too
    assert max(float(f[12]) for f in vehicles) < 4 * 2.07  # the plan's tensions: 2.00 .. 2.07 N


def test_a_mocap_dropout_is_ridden_through_and_a_long_one_lands_the_vehicle(tmp_path):
    """square1 with two motion-capture dropouts ([[faults]] kind mocap): 0.5 s at t = 10 s, which
    the filter rides through on its IMU (estimate error under 1 cm), then one from t = 14 s
    that outlasts pose_timeout_s (1 s): the companion hands the vehicle to its autopilot, which
    lands it on its own estimate; the outcome says why."""
    scenario = tmp_path / "dropouts.toml"
    scenario.write_text(f'extends = "{ROOT / "configs" / "scenarios" / "square1.toml"}"\n'
                        '[[faults]]\nkind = "mocap"\nt_s = 10.0\nduration_s = 0.5\n'
                        '[[faults]]\nkind = "mocap"\nt_s = 14.0\nduration_s = 10.0\n')
    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "gcs", "run", str(scenario), "--out", str(out), "--lockstep"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 1, run.stdout[-3000:]
    outcome = json.loads((out / "summary.json").read_text())["outcome"]
    assert outcome == "aborted: sysid 1: no motion-capture pose for 1.0 s", outcome
    truth = {}
    for line in (out / "truth.csv").read_text().splitlines()[1:]:
        f = line.split(",")
        truth[round(float(f[0]), 3)] = (float(f[3]), float(f[2]), -float(f[4]))  # ENU
    errors = []
    for line in (out / "companion.csv").read_text().splitlines()[1:]:
        f = line.split(",")
        t = round(float(f[0]), 3)
        if 10.0 <= t <= 10.6 and t in truth:
            errors.append(math.dist((float(f[3]), float(f[4]), float(f[5])), truth[t]))
    assert errors and max(errors) < 0.01
    assert "no motion-capture pose for 1.0 s: its autopilot lands it" in (out / "companion.log").read_text()
    assert truth[max(truth)][2] < 0.05  # landed
    assert json.loads((out / "companion.run.json").read_text())["vehicles"][0]["phase"] == "done"


def test_square1_flies_through_gusts_and_a_draining_battery_ends_in_its_failsafe(tmp_path):
    """configs/scenarios/square1_gusts.toml completes (its error above still air's: the wind is
    felt); the same with a battery drain ([[faults]] kind battery) ends in PX4's battery failsafe:
    Return at the critical level, Land at the emergency level (COM_LOW_BAT_ACT = 3), which the
    companion respects and reports."""
    gusts = ROOT / "configs" / "scenarios" / "square1_gusts.toml"
    drain = tmp_path / "drain.toml"
    drain.write_text(f'extends = "{gusts}"\n[[faults]]\nkind = "battery"\nt_s = 9.0\ndrain_a = 1000.0\n')
    errors, outcomes = {}, {}
    for name, scenario in (("gusts", gusts), ("drain", drain)):
        run = subprocess.run([sys.executable, "-m", "gcs", "run", str(scenario), "--out", str(tmp_path / name),
                              "--lockstep"], capture_output=True, text=True, cwd=ROOT, timeout=300)
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        errors[name], outcomes[name] = summary["vehicles"][0]["pos_rms_error_m"], (run.returncode, summary["outcome"])
    assert outcomes["gusts"] == (0, "completed") and 0.03 < errors["gusts"] < 0.15, (errors, outcomes)
    code, outcome = outcomes["drain"]
    # the drain (1000 A) takes the pack from critical to emergency in 0.36 s, within a heartbeat
    # (1 Hz): the companion may first see Return or already Land
    assert code == 1 and outcome.startswith(("failsafe: sysid 1, AUTO.RTL", "failsafe: sysid 1, AUTO.LAND")), outcome
    text = (tmp_path / "drain" / "companion.log").read_text()
    assert text.index("says: Low battery level!") < text.index("Failsafe activated: critical battery, action: Return") \
        < text.index("Failsafe activated: emergency battery, action: Land")
