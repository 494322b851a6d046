"""The configuration schemas: published and current, overlays, the companion's model against the world."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from flightstack import config
from gcs.config_docs import SCHEMA_DIR, render
from sitl.scenario import load_scenario, schema
from sitl.schema import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "configs" / "scenarios"


def test_the_published_schemas_and_the_reference_are_current():
    """configs/schema/ is what the models give (`make schema` regenerates it), and
    docs/configuration.md is what those give."""
    sitl_schema = json.loads((SCHEMA_DIR / "sitl.schema.json").read_text())
    companion_schema = json.loads((SCHEMA_DIR / "flightstack.schema.json").read_text())
    assert sitl_schema == schema(), "configs/schema/sitl.schema.json is stale: make schema"
    assert companion_schema == config.schema(), "configs/schema/flightstack.schema.json is stale: make schema"
    assert (ROOT / "docs" / "configuration.md").read_text() == render(sitl_schema, companion_schema), \
        "docs/configuration.md is stale: make schema"


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / "scenarios" / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def test_an_overlay_merges_tables_and_replaces_everything_else(tmp_path):
    write(tmp_path, "base.toml", """
        name = "base"
        [sim]
        seed = 1
        preflight_s = 2.0
        [[vehicles]]
        start_ned_m = [0.0, 0.0, 0.0]
        [[vehicles]]
        start_ned_m = [0.0, 3.0, 0.0]
        [companion.mission]
        side_m = 2.0
        laps = 2
    """)
    over = write(tmp_path, "over.toml", """
        extends = "base.toml"
        [sim]
        seed = 5
        [[vehicles]]
        start_ned_m = [1.0, 0.0, 0.0]
        [companion.mission]
        laps = 3
    """)
    s, c = load_scenario(over), config.load(over)
    assert (s.sim.seed, s.sim.preflight_s, s.name) == (5, 2.0, "base")  # [sim] merged key by key
    assert [v.start_ned_m for v in s.vehicles] == [(1.0, 0.0, 0.0)]  # the array replaced whole
    assert (c.mission.side_m, c.mission.laps, c.n_vehicles) == (2.0, 3, 1)


def test_a_cycle_of_overlays_is_refused(tmp_path):
    a = write(tmp_path, "a.toml", 'extends = "b.toml"\n[[vehicles]]\n')
    write(tmp_path, "b.toml", 'extends = "a.toml"\n')
    with pytest.raises(ConfigError, match="a cycle of overlays"):
        load_scenario(a)


def test_the_shipped_overlays_are_their_bases_but_for_what_they_say():
    printed, full = config.load(SCENARIOS / "tether10_printed.toml"), config.load(SCENARIOS / "tether10.toml")
    assert (printed.controller.mu, printed.controller.eta, full.controller.mu, full.controller.eta) == (3.0, 2.0, 5.0, 8.0)
    assert printed.mission.model_copy(update={"min_spread_deg": 16.0, "load_sharing_m_per_n": 0.02}) == full.mission
    stiff, soft = load_scenario(SCENARIOS / "manipulator_stiff.toml"), load_scenario(SCENARIOS / "manipulator.toml")
    assert {k: v for k, v in stiff.params.items() if not k.startswith("BST_B")} == \
           {k: v for k, v in soft.params.items() if not k.startswith("BST_B")}
    assert stiff.params["BST_B1"] == 10.0 and soft.params["BST_B1"] == 0.5


def test_a_model_error_is_refused_unless_it_is_declared(tmp_path):
    text = (SCENARIOS / "tether3.toml").read_text().replace("payload_mass_kg = 0.5", "payload_mass_kg = 0.6")
    wrong = write(tmp_path, "wrong.toml", text)
    for load in (load_scenario, config.load):
        with pytest.raises(ValueError, match=r"companion.mission.payload_mass_kg = 0.6 but payload.mass_kg = 0.5"):
            load(wrong)
    meant = write(tmp_path, "meant.toml", 'model_errors = ["payload_mass_kg"]\n' + text)
    assert load_scenario(meant).payload.mass_kg == 0.5 and config.load(meant).mission.payload_mass_kg == 0.6


def test_a_companion_imports_only_the_mission_it_flies():
    """Loading a scenario validates its table against every mission's configuration, but imports
    only the flown mission's module (a square flight does not pay for the planners, the QP solver
    and scipy's splines at every start)."""
    probe = (
        "import sys\n"
        "from pathlib import Path\n"
        "from flightstack import config\n"
        "from flightstack.missions import builtin_missions\n"
        f"cfg = config.load(Path({str(SCENARIOS / 'square1.toml')!r}), None, None)\n"
        "builtin_missions().get(cfg.mission.kind)\n"
        "print(sorted(m for m in sys.modules if m.endswith('.mission') and m.startswith('flightstack.missions')))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "['flightstack.missions.square.mission']"
