"""Broken scenario files, fed to every entry point: `sitl run`, `flightstack run` and `gcs run`
each exit non-zero naming the field's path, start nothing (no port opened, no child
process) and leave no files."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "configs" / "scenarios" / "tether3.toml").read_text()
V1 = '[[vehicles]]\nmodel = "paper000_quad"\nstart_ned_m = [0.567, -1.75, 0.0]\n'
V2 = '[[vehicles]]\nmodel = "paper000_quad"\nstart_ned_m = [0.567, -0.25, 0.0]\n'

# (name, the file's text, what every entry point's error must name)
BROKEN = [
    ("missing field", BASE.replace("mass_kg = 0.5                      # table 1: m_p\n", ""),
     r"payload\.mass_kg: missing \(allowed 0\.001 \.\. 1000 kg\)"),
    ("wrong type", BASE.replace("seed = 11", 'seed = "eleven"'), r"sim\.seed = 'eleven': not an integer"),
    ("out of range", BASE.replace("lockstep_timeout_s = 2.0", "lockstep_timeout_s = 600.0"),
     r"pace\.lockstep_timeout_s = 600\.0: out of range \(allowed 0\.001 \.\. 60 s\)"),
    ("unknown key", BASE.replace("takeoff_alt_m = 2.2247", "takeoff_alt_m = 2.2247\ntakeoff_colour = 3"),
     r"companion\.takeoff_colour = 3: unknown field"),
    ("unknown key in the world", BASE.replace("[mocap]\n", "[mocap]\nframe_rate_hz = 100\n"),
     r"mocap\.frame_rate_hz = 100: unknown field"),
    ("NaN", BASE.replace("hold_s = 3.0", "hold_s = nan"), r"companion\.mission\.hold_s = nan: not a finite number"),
    ("malformed TOML", BASE.replace("[payload]", "[payload"), r"not valid TOML"),
    ("unknown kind", BASE.replace('kind = "transport"', 'kind = "teleport"'),
     r"companion\.mission\.kind = 'teleport': must be one of 'square', 'transport'"),
    ("duplicate vehicle", BASE.replace(V2, V1), r"vehicles(\[2\]\.start_ned_m = .*a duplicate vehicle|: two entries are the same)"),
    ("empty vehicle list", re.sub(r"\[\[vehicles\]\]\nmodel = \"paper000_quad\"\nstart_ned_m = \[[^\]]*\]\n", "", BASE),
     r"vehicles: missing \(a list of 1 \.\. 250\)"),
    ("companion/world mismatch", BASE.replace("cable_lengths_m = [1.5, 1.5, 1.5]", "cable_lengths_m = [1.5, 1.6, 1.5]"),
     r"companion\.mission\.cable_lengths_m\[1\] = 1\.6 but cables\[1\]\.length_m = 1\.5"),
]


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.mark.parametrize("name, text, needle", BROKEN, ids=[b[0] for b in BROKEN])
def test_every_entry_point_refuses_a_broken_file_and_starts_nothing(tmp_path, name, text, needle):
    (tmp_path / "scenarios").mkdir()
    config = tmp_path / "scenarios" / "broken.toml"
    config.write_text(text)
    out = tmp_path / "out"
    commands = {
        "sitl": ("sitl", "run", str(config), "--lockstep", "--truth-log", str(out / "truth.csv"),
                 "--manifest", str(out / "sitl.run.json")),
        "flightstack": ("flightstack", "run", str(config), "--log", str(out / "companion.csv"),
                        "--manifest", str(out / "companion.run.json"), "--timeout", "5"),
        "gcs": ("gcs", "run", str(config), "--out", str(out), "--lockstep"),
    }
    for tool, args in commands.items():
        result = run(*args, cwd=tmp_path)
        said = result.stdout + result.stderr
        assert result.returncode == 2, f"{tool}: exit {result.returncode}\n{said}"
        assert re.search(needle, said), f"{tool} did not name the field ({needle}):\n{said}"
        assert "broken.toml" in said  # the file, then the field
        assert "sitl: running" not in said and "the companion started alongside" not in said and " vehicle(s) on " not in said
        assert not out.exists(), f"{tool} left {sorted(p.name for p in out.rglob('*'))}"
