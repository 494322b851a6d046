"""Paper 000 end to end: tether3 flown by `gcs run` in lockstep (SITL + companion over MAVLink),
as `make demo` flies it on a fresh machine: with an empty numba cache."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("tether3_first_run")]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tether3_first_run(tmp_path_factory):
    """`gcs run configs/scenarios/tether3.toml --lockstep` (make demo's run) with NUMBA_CACHE_DIR
    pointed at an empty folder: the SITL compiles its kernels at start, as on a fresh clone."""
    tmp = tmp_path_factory.mktemp("tether3")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba-cache")}
    run = subprocess.run([sys.executable, "-m", "gcs", "run", str(ROOT / "configs" / "scenarios" / "tether3.toml"),
                          "--out", str(tmp / "run"), "--lockstep", "--timeout", "400"],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=1200)
    return run, tmp / "run"


def test_a_first_run_with_an_empty_numba_cache_compiles_and_flies(tether3_first_run):
    run, out = tether3_first_run
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    sitl_log = (out / "sitl.log").read_text()
    compiled = re.search(r"physics kernels ready in [0-9.]+ s \((\d+) compiled", sitl_log)
    assert compiled and int(compiled.group(1)) >= 1, sitl_log  # the cache really was cold
    assert "starting: sitl loading its physics kernels" in run.stdout  # waited for, with progress
    assert re.search(r"mission 3 \| t = [0-9.]+ s simulated \| x[0-9.]+ real time", run.stdout)
    assert json.loads((out / "summary.json").read_text())["companion_exit_code"] == 0


def test_tether3_carries_the_payload_through_the_plan(tether3_first_run):
    """Take off with slack cables, lift, approach, fly the min-snap plan with the tension
    distribution's formation, hold, put down, land. Bounds (measured in brackets, seed 11):
    payload RMS over the whole carry < 5 cm [1.0 cm] and, after the approach's transient,
    < 2 cm [3.6 mm] with max < 5 cm [8 mm] (what remains: the tension wobble ERRATA predicts
    for a controller that does not know the tensions, and 1 mm mocap); tensions inside the
    issue's [0.1, 10] N while carried [1.56 .. 2.47 N]; cables at least 55 deg apart once
    settled [58.8; the plan keeps phi = 60]; vehicles within 10 cm RMS [2-3 cm]."""
    _, out = tether3_first_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["companion_exit_code"] == 0 and summary["sitl_exit_code"] == 0, (out / "companion.log").read_text()
    p = summary["payload"]
    assert p["airborne_while_carried"] and p["lift_off_t_s"] < p["put_down_t_s"]
    assert p["pos_rms_error_m"] < 0.05
    assert p["pos_rms_error_settled_m"] < 0.02 and p["pos_max_error_settled_m"] < 0.05
    assert 0.1 <= p["tension_min_n"] and p["tension_max_n"] <= 10.0
    assert p["min_cable_angle_settled_deg"] >= 55.0
    vehicles = summary["vehicles"]
    assert [v["sysid"] for v in vehicles] == [1, 2, 3]
    for v in vehicles:
        assert v["pos_rms_error_m"] < 0.10
    for name in ("transport_3d.png", "transport_errors.png", "attitudes.png", "tensions.png", "flight.tlog"):
        assert (out / name).stat().st_size > 1000


def fly_through_loss(out: Path, seed: int) -> dict:
    run = subprocess.run([sys.executable, "-m", "gcs", "run", str(ROOT / "configs" / "scenarios" / "tether3.toml"),
                          "--out", str(out), "--lockstep", "--timeout", "300", "--link-loss", "0.2",
                          "--link-jitter-ms", "20", "--link-seed", str(seed)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_tether3_completes_through_20_percent_loss_and_20_ms_jitter(tether3_first_run, tmp_path, seed):
    """Issue 18: every datagram between companion and SITL lost with p = 0.2, the rest delayed
    0-20 ms (both directions), seeded and on simulated time (each seed one fixed run, the five
    differing in where their losses fall): commands are retried, lost IMU samples bridged, late
    poses fused at their time, the carry starts once the payload is still. It completes with
    payload RMS within 2x the clean run's [seeds 1-5 measured 0.0111-0.0145 m against
    0.0110 on 2026-12-24]."""
    _, clean_out = tether3_first_run
    clean = json.loads((clean_out / "summary.json").read_text())
    s = fly_through_loss(tmp_path / "run", seed)
    assert clean["outcome"] == "completed" and s["outcome"] == "completed"
    assert s["payload"]["airborne_while_carried"]
    assert s["payload"]["pos_rms_error_m"] <= 2.0 * clean["payload"]["pos_rms_error_m"]
    sitl = json.loads((tmp_path / "run" / "sitl.run.json").read_text())
    lost = sum(c.get("lost", 0) for c in sitl["impairment"].values())
    offered = sum(c["offered"] for c in sitl["impairment"].values())
    assert 0.17 < lost / offered < 0.23  # the link really lost a fifth of the companion's datagrams
