"""Headless MAVProxy against real PX4 v1.16 and against the SITL: what its console prints for a
connection, a parameter download, `arm throttle`, `takeoff 2.5` and mode commands."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.processes import spawn, stop
from gcs.px4 import Px4Instance
from tests.conformance.conftest import PX4_DIR, PX4_INSTANCE, once_more_if_px4_starved
from tests.system.conftest import SitlProcess

MAVPROXY = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
#: Console lines compared: modes, command answers, arming, the autopilot's texts about takeoff.
KEPT = re.compile(r"(Mode \w+|Got COMMAND_ACK: \w+: \w+|^ARMED|^DISARMED|AP: (Already|Disarmed)[^\t]*"
                  r"|fence breach|ERROR in command)")


class Console:
    """MAVProxy on a vehicle's GCS link, commands typed on its standard input."""

    def __init__(self, port: int, folder: Path):
        folder.mkdir()
        self.log = folder / "mavproxy.out"
        self.proc = spawn(
            [sys.executable, MAVPROXY, f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={folder}",
             "--logfile", str(folder / "mav.tlog")],
            stdin=subprocess.PIPE, stdout=open(self.log, "w"), stderr=subprocess.STDOUT, cwd=folder, text=True)

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def type(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait(self, pattern: str, timeout_s: float, after: int = 0) -> float | None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if re.search(pattern, self.text()[after:]):
                return time.monotonic() - t0
            time.sleep(0.1)
        return None

    def stop(self) -> None:
        stop(self.proc, 5.0)

    def session(self) -> tuple[list[str], float | None, int]:
        assert self.wait(r"Detected vehicle", 30.0) is not None, self.text()
        self.wait(r"Mode LOITER", 10.0)
        mark = len(self.text())
        self.type("param fetch")
        fetched = self.wait(r"Received \d+ parameters", 30.0, after=mark)
        count = int(re.findall(r"Received (\d+) parameters", self.text()[mark:] or "Received 0 parameters")[-1])
        self.type("arm throttle")
        self.wait(r"ARMED", 5.0, after=mark)
        self.type("takeoff 2.5")  # param7 = 2.5 m AMSL: below the vehicle on PX4's reading
        self.wait(r"Mode TAKEOFF", 5.0, after=mark)
        self.wait(r"DISARMED", 20.0, after=mark)  # nothing climbs: the preflight auto-disarm
        self.type("mode POSCTL")  # MAVProxy 1.8.75 cannot pack PX4's mode tuple: an error on both
        time.sleep(0.5)
        # what works on PX4: COMMAND_LONGs by name
        self.type("arm throttle")
        self.wait(r"ARMED", 5.0, after=len(self.text()) - 10)
        self.type("long NAV_TAKEOFF 0 0 0 nan nan nan nan")  # MIS_TAKEOFF_ALT
        self.wait(r"Mode LOITER", 30.0, after=self.text().rfind("NAV_TAKEOFF"))
        self.type("long DO_SET_MODE 1 4 6")  # AUTO.LAND
        self.wait(r"DISARMED", 40.0, after=self.text().rfind("DO_SET_MODE"))
        lines = [m.group(0) for line in self.text().splitlines() for m in [KEPT.search(line)] if m]
        # PX4 v1.16 acknowledges a DO_SET_MODE in flight twice (measured), the SITL once: one is kept
        lines = [a for i, a in enumerate(lines) if i == 0 or a != lines[i - 1] or "DO_SET_MODE" not in a]
        return lines, fetched, count


def ftp_naks(tlog: Path) -> int:
    """How many MAVLink FTP NAKs (opcode 129) the vehicle sent, from MAVProxy's telemetry log."""
    log = mavutil.mavlink_connection(str(tlog))
    naks = 0
    while (m := log.recv_msg()) is not None:
        if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.get_srcComponent() == 1 and m.payload[3] == 129:
            naks += 1
    return naks


def both_sessions(folder: Path):
    """MAVProxy's session on PX4 and on the SITL, side by side: (PX4's, the SITL's)."""
    px4 = Px4Instance(PX4_DIR, PX4_INSTANCE["mavproxy"], log_dir=folder)
    sitl = SitlProcess(["--preflight", "1.0"], 1, folder)
    consoles = []
    try:
        px4.wait_ready()
        consoles = [Console(px4.ports.gcs[1], folder / "px4"), Console(sitl.ports.gcs_bind, folder / "sitl")]
        with ThreadPoolExecutor(2) as pool:
            return tuple(pool.map(Console.session, consoles))
    finally:
        for c in consoles:
            c.stop()
        px4.stop()
        sitl.stop()


@pytest.mark.slow
def test_mavproxy_sees_the_same(tmp_path):
    once_more_if_px4_starved(tmp_path, mavproxy_sees_the_same)


def mavproxy_sees_the_same(folder: Path) -> None:
    (px4_lines, px4_fetch, px4_count), (lines, fetch, count) = both_sessions(folder)
    assert lines == px4_lines
    # the parameter download asks for @PARAM/param.pck over FTP, is told it is not there (a NAK),
    # and falls back to PARAM_REQUEST_LIST: on both, within the console's 30 s wait
    assert ftp_naks(folder / "px4" / "mav.tlog") and ftp_naks(folder / "sitl" / "mav.tlog")
    assert px4_fetch is not None and fetch is not None
    assert count > 80 and px4_count > 900  # the SITL has fewer parameters: README, "Differences from PX4"
