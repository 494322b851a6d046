"""`gcs run CONFIG --link-loss P --link-jitter-ms J [--link-seed S]`: the scenario flown through an
impaired network between the companion and the SITL, both directions.

Writes DIR/scenario.link.toml, an overlay of the scenario (`extends`) whose
`[network.impairment]` gives the companion's links (to_companion, from_companion) that loss
and a delay uniform in [0, J] ms; both processes fly the overlay. docs/faults.md, "Link
impairment".
"""

from __future__ import annotations

import json
from pathlib import Path

LINK_FILE = "scenario.link.toml"


def write_link_overlay(config: Path, out_dir: Path, loss: float, jitter_ms: float, seed: int | None = None) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / LINK_FILE
    table = f"loss = {float(loss)!r}\njitter_ms = {float(jitter_ms)!r}\n"
    path.write_text(
        f"# written by gcs run --link-loss {loss:g} --link-jitter-ms {jitter_ms:g}\n"
        f"extends = {json.dumps(str(config.resolve()))}\n\n"
        + ("" if seed is None else f"[network.impairment]\nseed = {int(seed)}\n\n")
        + f"[network.impairment.to_companion]\n{table}\n[network.impairment.from_companion]\n{table}")
    return path
