"""The run manifests the two processes write (`sitl run --manifest`, `flightstack run
--manifest`): what `gcs` knows of a run besides its own recordings.

`RunManifests.load(out_dir)` reads `sitl.run.json` and `companion.run.json`; the accessors
name what the reports use (the payload's system id and its carriers, the mission's resolved
configuration and method, the paper's t = 0, the disturbances).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

SITL_FILE = "sitl.run.json"
COMPANION_FILE = "companion.run.json"


@dataclass(frozen=True)
class RunManifests:
    sitl: dict
    companion: dict

    @classmethod
    def load(cls, out_dir: Path) -> "RunManifests":
        missing = [name for name in (SITL_FILE, COMPANION_FILE) if not (out_dir / name).exists()]
        if missing:
            raise RuntimeError(f"{out_dir}: no {', '.join(missing)} (did the process start?)")
        return cls(*(json.loads((out_dir / name).read_text()) for name in (SITL_FILE, COMPANION_FILE)))

    @property
    def sim_time_s(self) -> float:
        return float(self.sitl["sim_time_s"])

    @property
    def payload_sysid(self) -> int | None:
        return self.sitl["payload_sysid"]

    @property
    def carriers(self) -> list[int]:
        """The system ids of the vehicles the payload's cables hang from."""
        payload = self.sitl["scenario"]["payload"]
        ids = self.sitl.get("vehicle_sysids") or [i + 1 for i in range(len(self.sitl["scenario"]["vehicles"]))]
        return sorted({ids[c["vehicle"]] for c in payload["cables"]}) if payload else []

    @property
    def disturbance_starts_s(self) -> list[float]:
        return [d["start_us"] * 1e-6 for d in self.sitl["scenario"]["disturbances"]]

    @property
    def mission(self) -> dict:
        """The mission's resolved configuration (every field, defaults filled in)."""
        return self.companion["companion"]["mission"]

    @property
    def method(self) -> str | None:
        return self.companion["method"]

    @property
    def trajectory_t0_s(self) -> float:
        """When the paper's t = 0 was (swing and manipulator missions)."""
        t0 = self.companion["mission"].get("trajectory_t0_s")
        if t0 is None:
            raise RuntimeError(f"the {self.mission['kind']} mission did not start ({self.companion['exit_reason']})")
        return float(t0)
