"""The companion's run manifest (`flightstack run --manifest FILE`): what it flew and how it
ended, as JSON.

Ground tools read this instead of the process's printed output: the resolved configuration
(every default filled in), the method, the mission's start and end and what the mission
records (`Mission.manifest`), each vehicle's outcome, the link's counters, the exit code and
reason, which estimator kernels flew, and the versions that ran.
"""

from __future__ import annotations

import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from flightstack import config
from flightstack.estimation.eskf import KERNELS
from flightstack.node import Companion

MANIFEST_FORMAT = 1


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for package in ("mavbridge", "numpy", "numba", "scipy", "pymavlink", "filterpy", "osqp", "casadi", "pydantic"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "not installed"
    return out


def _timesync(ts) -> dict:
    """TIMESYNC with the vehicle (`flightstack.timesync`): the best exchange of the last ones and
    the round trips of all."""
    best = ts.best
    r = sorted(ts.round_trips_ns)
    return {"exchanges": len(r),
            "offset_s": None if best is None else round(best.offset_ns * 1e-9, 6),
            "offset_uncertainty_ms": None if best is None else round(best.round_trip_ns * 0.5e-6, 3),
            "round_trip_ms": None if not r else {"min": round(r[0] * 1e-6, 3), "p50": round(r[len(r) // 2] * 1e-6, 3),
                                                 "max": round(r[-1] * 1e-6, 3)}}


def write(path: Path, companion: Companion, config_path: Path, exit_code: int) -> None:
    cfg = companion.cfg
    manifest = {
        "format": MANIFEST_FORMAT,
        "process": "flightstack",
        "config_file": str(config_path),
        "name": cfg.name,
        "seed": cfg.seed,
        "connections": list(cfg.connections),
        "mocap": cfg.mocap,
        "companion": cfg.companion.model_dump(mode="json", by_alias=True),
        "method": config.method_of(cfg),
        "mission": {"kind": cfg.mission.kind, "started": companion.mission_started,
                    "t0_s": companion.mission_t0_s, "end_s": companion.mission.end_s if companion.mission_started else None,
                    **companion.mission.manifest()},
        "vehicles": [{"index": a.index, "sysid": a.sys_id, "phase": a.phase.value, "failure": a.failure or None,
                      "timesync": _timesync(ts)} for a, ts in zip(companion.agents, companion.timesync)],
        "link": dict(sorted(companion.link.counters.items())),
        "signing": None if (v := companion.link.verifier) is None else {"accepted": v.accepted, **v.refused},
        "impairment": {e.name: dict(e.inbound.counts) for e in companion.link.endpoints if e.inbound is not None},
        "exit_code": exit_code,
        "exit_reason": companion.exit_reason,
        "estimator_kernels": KERNELS.origin,  # the module built ahead of time, or numba's functions
        "versions": versions(),
    }
    path.write_text(json.dumps(manifest, indent=1) + "\n")
