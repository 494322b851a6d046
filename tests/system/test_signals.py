"""A signal to `gcs run` mid-flight stops every process it started, writes a readable tlog and a
summary that says the run was interrupted, and prints no traceback (issue 18)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest
from pymavlink import mavutil

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def stop_all(gcs: subprocess.Popen, out: Path) -> None:
    """Teardown of a test that failed midway: gcs stopped as a user would (its children with it),
    then anything of the run left over."""
    if gcs.poll() is None:
        gcs.send_signal(signal.SIGTERM)
        try:
            gcs.wait(30)
        except subprocess.TimeoutExpired:
            gcs.kill()
    for pid in processes_mentioning(str(out)):
        os.kill(pid, signal.SIGKILL)


def processes_mentioning(text: str) -> list[int]:
    """Live processes whose command line contains text (the run's folder is in its children's)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmdline and state != "Z":
            found.append(int(entry.name))
    return found


def fly_square1(out: Path, pace: str, until: Callable[[str], bool]) -> subprocess.Popen:
    """`gcs run square1.toml --PACE`, returned once the companion's log satisfies until."""
    gcs = subprocess.Popen([sys.executable, "-m", "gcs", "run", str(ROOT / "configs" / "scenarios" / "square1.toml"),
                            "--out", str(out), f"--{pace}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    log = out / "companion.csv"
    while not (log.exists() and until(log.read_text())):
        if gcs.poll() is not None or time.monotonic() > deadline:
            stop_all(gcs, out)
            raise AssertionError(f"the flight did not get there: {gcs.communicate()[1][-2000:]}")
        time.sleep(0.2)
    return gcs


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_flight_stops_everything_and_keeps_the_record(tmp_path, signum):
    out = tmp_path / "out"
    gcs = fly_square1(out, "lockstep", lambda log: log.count("\n") > 100)  # flying: 2 s of its log
    try:
        assert len(set(processes_mentioning(str(out))) - {gcs.pid}) == 2  # the SITL and the companion
        gcs.send_signal(signum)
        _, err = gcs.communicate(timeout=60)
    finally:
        stop_all(gcs, out)
    assert gcs.returncode == 128 + signum
    assert "Traceback" not in err and f"interrupted by {signal.Signals(signum).name}" in err
    assert processes_mentioning(str(out)) == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == f"interrupted: {signal.Signals(signum).name}"
    assert summary["sim_time_s"] > 2.0
    tlog = mavutil.mavlink_connection(str(out / "flight.tlog"))
    kinds = []
    while (m := tlog.recv_msg()) is not None:
        kinds.append(m.get_type())
    assert summary["tlog_frames"] == len(kinds) > 500 and "BAD_DATA" not in kinds and "HEARTBEAT" in kinds


def test_a_stalled_companion_ends_in_the_autopilots_failsafe_and_says_so(tmp_path):
    """In real time, a companion stopped for 2 s mid-mission: the autopilot's offboard-loss
    failsafe (COM_OF_LOSS_T 1 s, then COM_OBL_RC_ACT: Hold) takes the vehicle; the companion,
    resumed, stops claiming it, and the run's outcome and exit code say so (issue 18)."""
    out = tmp_path / "out"
    gcs = fly_square1(out, "realtime", lambda log: ",mission," in log)
    try:
        time.sleep(1.0)
        companion = [p for p in processes_mentioning(str(out)) if "flightstack" in
                     Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")]
        assert len(companion) == 1
        os.kill(companion[0], signal.SIGSTOP)
        time.sleep(2.0)
        os.kill(companion[0], signal.SIGCONT)
        _, err = gcs.communicate(timeout=120)
    finally:
        stop_all(gcs, out)
    assert gcs.returncode == 1, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"].startswith("failsafe: sysid 1, AUTO.LOITER, t="), summary["outcome"]
    assert summary["companion_exit_code"] == 1
    companion_log = (out / "companion.log").read_text()
    assert "the autopilot left OFFBOARD for AUTO.LOITER" in companion_log
    assert processes_mentioning(str(out)) == []
