"""Paper 001 end to end: swing1 flown by each method in lockstep (`gcs run --compare`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.runner import compare_controllers, run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
START_UNIX_S = 1_798_761_600.0  # a fixed start: the tlogs byte-identical


def test_swing1_the_correction_suppresses_the_swing_and_every_method_arrives(tmp_path):
    """Measured (seed 21): theta_x/theta_y max 3.5/4.5 deg and RMS 0.66/0.84 deg with the
    correction, 4.2/5.5 and 1.0/1.3 hierarchical, 4.7/6.3 and 1.1/1.4 sliding mode; final
    position errors 3.4, 3.3, 0.2 cm (the hierarchical loop's K_p = 1 N/m has no integral: a
    0.03 N side force, a quarter degree of thrust tilt, holds it 3 cm off). Bounds: the
    correction below both baselines on every figure, every method within 5 cm of xi_d, the
    swing estimate's error under 0.5 deg RMS and its NEES (2 dof) on average inside 0.5 .. 4."""
    s = compare_controllers(ROOT / "configs" / "scenarios" / "swing1.toml", tmp_path, timeout_s=300,
                            start_unix_s=START_UNIX_S)
    assert all(codes == {"sitl": 0, "companion": 0} for codes in s["exit_codes"].values()), s["exit_codes"]
    c = s["controllers"]
    for name in ("hierarchical", "sliding_mode"):
        for figure in ("theta_x_max_deg", "theta_y_max_deg", "theta_x_rms_deg", "theta_y_rms_deg"):
            assert c["correction"][figure] < c[name][figure], (figure, name, c)
    for m in c.values():
        assert m["final_pos_error_m"] < 0.05
        assert m["swing_est_rms_error_deg"] < 0.5
        assert 0.5 < m["swing_est_nees_mean"] < 4.0
        assert m["window_s"] == pytest.approx(20.0, abs=0.05)
    assert s["table"].count("\n") == 4  # header, rule, three methods
    for name in ("swing_position_angles.png", "swing_inputs.png", "swing_correction.png", "table.md",
                 "correction/flight.tlog", "sliding_mode/summary.json"):
        assert (tmp_path / name).stat().st_size > 100

    # lockstep is deterministic here too (it was not: a vehicle's telemetry and its motion
    # capture poses were taken in the order they happened to arrive): the correction again
    again = run_scenario(ROOT / "configs" / "scenarios" / "swing1.toml", tmp_path / "again", "lockstep", 300,
                         controller="correction", start_unix_s=START_UNIX_S)
    for name in ("truth.csv", "companion.csv", "flight.tlog"):
        assert (tmp_path / "again" / name).read_bytes() == (tmp_path / "correction" / name).read_bytes(), name
    assert again.summary["swing"] == c["correction"] | {"controller": "correction"}
