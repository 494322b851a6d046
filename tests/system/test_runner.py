"""`gcs run` and its child processes: a file the processes refuse starts nothing; a SITL that
exits before it runs fails the run at once, with its log."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from gcs.processes import ConfigError
from gcs.progress import StatusLine
from gcs.runner import run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def broken(tmp_path: Path) -> Path:
    text = (ROOT / "configs" / "scenarios" / "formation3.toml").read_text()
    config = tmp_path / "broken.toml"
    config.write_text(re.sub(r"rate_hz = [0-9]+", "rate_hz = -5", text, count=1))
    return config


def test_a_refused_file_starts_nothing_and_writes_nothing(tmp_path):
    with pytest.raises(ConfigError, match=r"sim\.rate_hz = -5: out of range \(allowed 100 \.\. 10000\)"):
        run_scenario(broken(tmp_path), tmp_path / "out", "lockstep", timeout_s=60, status=StatusLine(tty=False))
    assert not (tmp_path / "out").exists()


def test_a_sitl_that_exits_at_start_fails_the_run_with_its_log(tmp_path):
    """Past the checks (`checked` says the caller made them), the SITL refuses the file itself."""
    config = broken(tmp_path)
    with pytest.raises(RuntimeError) as exc:
        run_scenario(config, tmp_path / "out", "lockstep", timeout_s=60, status=StatusLine(tty=False),
                     checked=tomllib.loads(config.read_text()))
    assert "sitl exited with 2 before it ran" in str(exc.value)
    assert "sim.rate_hz = -5" in str(exc.value)  # the SITL's own log, naming the field
    assert not (tmp_path / "out" / "companion.csv").exists()  # no companion was started


def test_the_sitl_manifest_records_the_resolved_scenario_and_the_stop(sitl, tmp_path):
    """What gcs reads instead of the SITL's printed output: the scenario with its defaults, the
    simulated time reached and why it stopped."""
    manifest = tmp_path / "sitl.run.json"
    proc = sitl(str(ROOT / "configs" / "scenarios" / "tether3.toml"), "--unpaced", "--duration", "0.5",
                "--manifest", str(manifest), n=3)
    proc.proc.wait(60)
    m = json.loads(manifest.read_text())
    assert (m["process"], m["sim_time_s"], m["exit_reason"], m["seed"]) == ("sitl", 0.5, "duration reached", 11)
    assert m["payload_sysid"] == 4 and [c["vehicle"] for c in m["scenario"]["payload"]["cables"]] == [0, 1, 2]
    assert m["scenario"]["mocap"]["attitude_noise_deg"] == 0.1 and m["scenario"]["sim"]["rate_hz"] == 1000
    assert [v["sysid"] for v in m["vehicles"]] == [1, 2, 3] and m["versions"]["mavbridge"]
