"""Paper 002 end to end over MAVLink in lockstep: §3.1's joint step flown by the three
controllers (`--compare`), §3.2's transport carried by the NFTSM impedance controller, and the
same transport with the pads letting go mid-flight, where the rod must drop (the contact is
MuJoCo's, not assumed)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs import dual_arm_report
from gcs.manifests import RunManifests
from gcs.runner import compare_controllers, run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "configs" / "scenarios"


def test_the_step_is_flown_by_the_three_controllers(tmp_path):
    """Measured on the scenario's 10 s (docs/dual_arm.md): PID settles in 0.8-1.8 s, SMC in
    2.0-3.9 s, NFTSM in 6.3 s, 9.3 s and not within the 10 s (table 1's small reaching gains);
    none overshoots 1 %. Flown here for 7 s (the suite's time)."""
    scenario = tmp_path / "dual_arm_step_7s.toml"
    scenario.write_text(f'extends = "{SCENARIOS / "dual_arm_step.toml"}"\n[companion.mission]\nstep_s = 7.0\n')
    summary = compare_controllers(scenario, tmp_path, "lockstep", 300)
    assert all(c == {"sitl": 0, "companion": 0} for c in summary["exit_codes"].values()), summary["exit_codes"]
    results = summary["controllers"]
    assert set(results) == set(dual_arm_report.METHODS)
    for name in ("pid", "smc"):
        for joint in results[name]["joints"]:
            assert joint["ts_s"] < 6.0 and joint["mp_percent"] < 5.0 and joint["me_deg"] < 1.0, (name, joint)
    nftsm = results["nftsm"]["joints"]
    assert all(j["mp_percent"] < 5.0 for j in nftsm)
    assert nftsm[0]["ts_s"] < 7.0  # joint 1 (the smallest step, 20 deg) settles within the run
    assert all(n["ts_s"] > s["ts_s"] for n, s in zip(nftsm, results["smc"]["joints"]))  # and slower than SMC
    table = (tmp_path / "table.md").read_text()
    assert all(f"| {name} |" in table for name in dual_arm_report.METHODS)
    assert (tmp_path / "dual_arm_joints.png").stat().st_size > 0 and (tmp_path / "dual_arm_torques.png").exists()


def overlay(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "dual_arm_overlay.toml"
    path.write_text(f'extends = "{SCENARIOS / "dual_arm.toml"}"\n[companion.mission]\n{text}\n')
    return path


def flown(tmp_path: Path, scenario: Path) -> tuple[dual_arm_report.DualArmRun, dict]:
    out = tmp_path / "run"
    run = run_scenario(scenario, out, "lockstep", 300, controller="nftsm")
    assert run.companion_exit_code == 0 and run.sitl_exit_code == 0, (out / "companion.log").read_text()[-3000:]
    return dual_arm_report.load_run(out, RunManifests.load(out)), run.summary["dual_arm"]


def test_the_nftsm_impedance_carries_the_rod_and_drops_it_when_the_pads_let_go(tmp_path):
    """§3.2 with the pads opened at the paper's 14 s (one flight for both checks): until then the
    rod is lifted off its stand, carried 1 m up, 2 m north and most of the way down between
    the two pads and never dropped; then it drops (the contact is MuJoCo's, not assumed).
    Measured without the release: 8.1 N of mean contact force per pad (F_d = 10 N), the pads
    within 9 mm RMS of their desired pose."""
    run, summary = flown(tmp_path, overlay(tmp_path, "release_s = 14.0"))
    assert summary["rod_dropped"] and 14.0 <= summary["rod_dropped_t_s"] < 15.0, summary
    arm = run.arms[0]
    rod = arm.rod_ned_m
    start, cruise_end = rod[arm.t_s <= 0.0][-1], rod[np.argmin(np.abs(arm.t_s - 10.0))]
    assert cruise_end - start == pytest.approx([2.0, 0.0, -1.0], abs=0.1)  # 2 m north, 1 m up
    assert rod[-1, 2] > -0.1  # then on the ground
    for a in summary["arms"].values():  # over the 15 s, the release's 4 cm opening included (measured 1.7-2.1 cm)
        assert 5.0 < a["contact_force_mean_n"] < 12.0 and a["ee_rms_error_m"] < 0.03, a
