"""Paper 000 end to end: tether3 flown by `gcs run` in lockstep (SITL + companion over MAVLink)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.runner import run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def test_tether3_carries_the_payload_through_the_plan(tmp_path):
    """Take off with slack cables, lift, approach, fly the min-snap plan with the tension
    distribution's formation, hold, put down, land. Bounds (measured in brackets, seed 11):
    payload RMS over the whole carry < 5 cm [1.0 cm] and, after the approach's transient,
    < 2 cm [3.6 mm] with max < 5 cm [8 mm] (what remains: the tension wobble ERRATA predicts
    for a controller that does not know the tensions, and 1 mm mocap); tensions inside the
    issue's [0.1, 10] N while carried [1.56 .. 2.47 N]; cables at least 55 deg apart once
    settled [58.8; the plan keeps phi = 60]; vehicles within 10 cm RMS [2-3 cm]."""
    run = run_scenario(ROOT / "configs" / "scenarios" / "tether3.toml", tmp_path, "lockstep", timeout_s=400)
    assert run.companion_exit_code == 0 and run.sitl_exit_code == 0, (tmp_path / "companion.log").read_text()
    p = run.summary["payload"]
    assert p["airborne_while_carried"] and p["lift_off_t_s"] < p["put_down_t_s"]
    assert p["pos_rms_error_m"] < 0.05
    assert p["pos_rms_error_settled_m"] < 0.02 and p["pos_max_error_settled_m"] < 0.05
    assert 0.1 <= p["tension_min_n"] and p["tension_max_n"] <= 10.0
    assert p["min_cable_angle_settled_deg"] >= 55.0
    vehicles = run.summary["vehicles"]
    assert [v["sysid"] for v in vehicles] == [1, 2, 3]
    for v in vehicles:
        assert v["pos_rms_error_m"] < 0.10
    for name in ("transport_3d.png", "transport_errors.png", "attitudes.png", "tensions.png", "flight.tlog"):
        assert (tmp_path / name).stat().st_size > 1000
