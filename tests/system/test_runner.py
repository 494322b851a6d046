"""`gcs run` and its child processes: a SITL that exits before it runs fails the run at once."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gcs.progress import StatusLine
from gcs.runner import run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def test_a_sitl_that_exits_at_start_fails_the_run_with_its_log(tmp_path, capsys):
    text = (ROOT / "configs" / "scenarios" / "formation3.toml").read_text()
    config = tmp_path / "broken.toml"
    config.write_text(re.sub(r"rate_hz = [0-9]+", "rate_hz = -5", text, count=1))
    with pytest.raises(RuntimeError) as exc:
        run_scenario(config, tmp_path / "out", "lockstep", timeout_s=60, status=StatusLine(tty=False))
    assert "sitl exited with 2 before it ran" in str(exc.value)
    assert "rate_hz" in str(exc.value)  # the SITL's own log, naming the field
    assert not (tmp_path / "out" / "companion.csv").exists()  # no companion was started
