"""The companion flies the SITL over MAVLink: a formation square in lockstep, determinism,
a killed and restarted companion, and a vehicle whose link drops."""

from __future__ import annotations

import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from scipy.stats import chi2

from flightstack.estimation import eskf_aot
from gcs.manifests import RunManifests
from gcs.processes import spawn
from gcs.runner import run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs" / "scenarios" / "formation3.toml"


def short_formation(tmp_path: Path, segment_s: float = 3.0, extra: str = "") -> Path:
    """formation3 with a quicker square (same vehicles, sensors and controller)."""
    text = SCENARIO.read_text()
    text = re.sub(r"segment_s = [0-9.]+", f"segment_s = {segment_s}", text)
    text = re.sub(r"hold_s = [0-9.]+", "hold_s = 1.0", text)
    (tmp_path / "scenarios").mkdir(exist_ok=True)
    path = tmp_path / "scenarios" / "formation3_short.toml"
    path.write_text(text + extra)
    return path


START_UNIX_S = 1_798_761_600.0  # 2027-01-01T00:00:00Z: a fixed start makes the tlogs byte-identical


def test_three_vehicles_fly_the_square_in_lockstep_deterministically(tmp_path):
    config = short_formation(tmp_path)
    a = run_scenario(config, tmp_path / "a", "lockstep", timeout_s=300, start_unix_s=START_UNIX_S)
    assert a.companion_exit_code == 0 and a.sitl_exit_code == 0, (tmp_path / "a" / "companion.log").read_text()
    s = a.summary
    assert [v["sysid"] for v in s["vehicles"]] == [1, 2, 3]
    # the estimator flew from the module `make` built ahead of time (`flightstack compile`)
    kernels = RunManifests.load(tmp_path / "a").companion["estimator_kernels"]
    assert kernels.startswith("built ahead of time" if eskf_aot.module_path().exists() else "numba"), kernels
    for v in s["vehicles"]:
        # PID (wn 2 rad/s) with the reference acceleration fed forward: what remains is the
        # attitude loop's lag on a min-jerk square (peak 2.7 m/s^2); 4 cm measured, 10 cm bound
        assert v["pos_rms_error_m"] < 0.10 and v["pos_max_error_m"] < 0.25
        # 1 mm mocap at 100 Hz with a 250 Hz IMU: sub-millimetre
        assert v["est_pos_rms_error_m"] < 0.002
        # consistency: position NEES inside its 95 % chi-square(3) interval ~95 % of the time,
        # and the mean NIS (6 dof, ~2 updates per logged row) inside its 99.9 % chi-square bounds
        assert v["est_pos_nees_in_95"] > 0.88
        n = 2 * v["mission_samples"]
        lo, hi = chi2.ppf([0.0005, 0.9995], 6 * n) / n
        assert lo - 0.05 < v["est_nis_mean"] < hi + 0.05
    for name in ("flight.tlog", "truth.csv", "companion.csv", "trajectories.png", "errors.png"):
        assert (tmp_path / "a" / name).stat().st_size > 1000
    dump = subprocess.run([sys.executable, str(Path(sys.executable).parent / "mavlogdump.py"), "--types", "HEARTBEAT",
                           str(tmp_path / "a" / "flight.tlog")], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "TZ": "UTC"})
    assert dump.returncode == 0 and dump.stdout.count("HEARTBEAT") > 30
    # dated from the run's start plus simulated time, in simulated-time order
    assert a.summary["start_time_utc"] == "2027-01-01T00:00:00+00:00"
    assert dump.stdout.splitlines()[0].startswith("2027-01-01 ")
    log = mavutil.mavlink_connection(str(tmp_path / "a" / "flight.tlog"))
    stamps = []
    while (m := log.recv_msg()) is not None:
        stamps.append(m._timestamp - START_UNIX_S)
    assert stamps == sorted(stamps) and 0.0 <= stamps[0] and abs(stamps[-1] - a.summary["sim_time_s"]) < 0.1

    b = run_scenario(config, tmp_path / "b", "lockstep", timeout_s=300, start_unix_s=START_UNIX_S)
    wall = {"wall_time_s", "wall_timeline_s", "real_time_factor"}
    assert {k: v for k, v in a.summary.items() if k not in wall} == {k: v for k, v in b.summary.items() if k not in wall}
    for name in ("flight.tlog", "truth.csv", "companion.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


class Companion:
    def __init__(self, config: Path, sim, log: Path, connect_ports: list[int] | None = None):
        ports = connect_ports or [sim.ports.onboard_remote + i for i in range(3)]
        self.log = log
        self.out = open(log, "w")
        self.proc = spawn(
            [sys.executable, "-m", "flightstack", "run", str(config), "--mocap", f"udpin://127.0.0.1:{sim.ports.mocap_remote}",
             *[a for p in ports for a in ("--connect", f"udpin://127.0.0.1:{p}")]],
            stdout=self.out, stderr=subprocess.STDOUT, cwd=ROOT,
        )

    def text(self) -> str:
        return self.log.read_text()

    def wait_for(self, needle: str, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while needle not in self.text():
            assert time.monotonic() < end and self.proc.poll() is None, f"no {needle!r}:\n{self.text()}"
            time.sleep(0.1)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.out.close()
        return self.proc.returncode


def truth_rows(path: Path) -> np.ndarray:
    """(t, sysid, z_up) of the truth log written so far."""
    rows = []
    for line in path.read_text().splitlines()[1:]:
        f = line.split(",")
        if len(f) >= 5:
            rows.append((float(f[0]), int(f[1]), -float(f[4])))
    return np.array(rows)


def test_companion_killed_and_restarted_flies_on(sitl, tmp_path):
    config = short_formation(tmp_path, segment_s=2.0)
    truth = tmp_path / "truth.csv"
    sim = sitl(str(config), "--realtime", "--truth-log", str(truth), "--truth-log-rate", "10", n=3)
    first = Companion(config, sim, tmp_path / "first.log")
    try:
        first.wait_for("mission started", 60)
        time.sleep(2.0)
        first.proc.send_signal(signal.SIGKILL)  # kill -9 mid-flight
        first.proc.wait()
        time.sleep(3.0)  # the autopilots' offboard-loss failsafe holds them
    finally:
        first.stop()
    second = Companion(config, sim, tmp_path / "second.log")
    try:
        assert second.proc.wait(120) == 0, second.text()
    finally:
        second.stop()
    text = second.text()
    assert text.count("already flying: taking over") == 3
    assert text.count("landed and disarmed") == 3
    rows = truth_rows(truth)
    # between the kill and the takeover every vehicle stayed in the air (held, not fallen)
    for sysid in (1, 2, 3):
        z = rows[rows[:, 1] == sysid]
        assert z[:, 2].max() > 2.0
        assert z[-1, 2] == pytest.approx(0.0, abs=0.02)  # landed at the end
        airborne = z[z[:, 2] > 1.0]
        # from first climb to the final descent it never dropped below 1 m (no crash in the hand-over)
        span = z[(z[:, 0] >= airborne[0, 0]) & (z[:, 0] <= airborne[-1, 0])]
        assert span[:, 2].min() > 1.0


class UdpCut:
    """A forwarding proxy for one vehicle's API link that the test can cut."""

    def __init__(self, sitl_side: int, companion_side: int):
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind(("127.0.0.1", sitl_side))  # where the SITL sends this vehicle's telemetry
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind(("127.0.0.1", 0))
        self.companion = ("127.0.0.1", companion_side)
        self.sitl_addr = None
        self.cut = False
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop:
            ready, _, _ = select.select([self.a, self.b], [], [], 0.1)
            for s in ready:
                data, addr = s.recvfrom(65535)
                if self.cut:
                    continue
                if s is self.a:
                    self.sitl_addr = addr
                    self.b.sendto(data, self.companion)
                elif self.sitl_addr is not None:
                    self.a.sendto(data, self.sitl_addr)

    def close(self):
        self._stop = True
        self.thread.join(2)
        self.a.close()
        self.b.close()


def test_a_vehicle_whose_link_drops_is_reported_and_the_others_fly_on(sitl, tmp_path):
    from gcs.ports import free_port_block

    config = short_formation(tmp_path, segment_s=2.0)
    sim = sitl(str(config), "--realtime", n=3)
    relay_port = free_port_block(1)
    proxy = UdpCut(sim.ports.onboard_remote + 2, relay_port)
    ports = [sim.ports.onboard_remote, sim.ports.onboard_remote + 1, relay_port]
    c = Companion(config, sim, tmp_path / "companion.log", ports)
    try:
        c.wait_for("mission started", 60)
        time.sleep(1.0)
        proxy.cut = True
        assert c.proc.wait(120) == 1  # one vehicle failed
    finally:
        c.stop()
        proxy.close()
    text = c.text()
    assert re.search(r"sysid 3 .*FAILED: link lost", text), text
    assert "vehicle 2 sysid 3: failed (link lost" in text
    assert text.count("landed and disarmed") == 2
