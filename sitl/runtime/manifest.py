"""The SITL's run manifest (`sitl run --manifest FILE`): what it ran and how it ended, as JSON.

Ground tools read this instead of the process's printed output: the resolved scenario
(every default filled in), the seed and pace, the simulated and wall time at the stop, why
it stopped, per vehicle what the links rejected and the telemetry-to-setpoint latency, and
the versions that ran.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from sitl.runtime.fleet import Fleet

MANIFEST_FORMAT = 1


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for package in ("mavbridge", "numpy", "numba", "pymavlink", "pin"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "not installed"
    return out


def plain(x):
    """A JSON-able copy of a scenario's models, dataclasses, tuples, arrays and paths."""
    if hasattr(x, "model_dump"):  # a configuration model
        return x.model_dump(mode="json")
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, enum.Enum):
        return x.value
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def latency_ms(samples_s: list[float]) -> dict | None:
    """p50 and p99 of telemetry-to-setpoint latencies [ms], None without answers."""
    if not samples_s:
        return None
    lat = sorted(samples_s)
    return {"p50": lat[len(lat) // 2] * 1e3, "p99": lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e3,
            "answers": len(lat)}


def write(path: Path, fleet: Fleet, config_path: Path | None, wall_s: float, exit_reason: str) -> None:
    scenario = fleet.scenario
    vehicles = []
    for ep in fleet.endpoints:
        e = ep.link_errors()
        vehicles.append({"sysid": ep.sys_id, "rejected": {"total": e.total, "malformed": e.malformed,
                                                          "wrong_target": e.wrong_target, "invalid": e.invalid_value,
                                                          "unsupported": e.unsupported},
                         "ignored": dict(ep.ignored), "latency_ms": latency_ms(ep.answers.latency_s),
                         # datagrams from peers other than a link's remote beyond a period's budget (a flood)
                         "dropped_over_budget": sum(link.transport.over_budget for link in ep.links),
                         # MAVLink 2 signing: on at the end?, what was accepted and refused (by why)
                         "signing": {"on": ep.verifier is not None, **dict(ep.signing),
                                     "signed_sent": sum(lk.transport.signer.signed for lk in ep.links
                                                        if lk.transport.signer is not None)}})
    for i, link in enumerate(getattr(fleet, "px4_links", ())):  # real PX4 in the loop (hil_fleet)
        vehicles.append({"sysid": i + 1, "autopilot": "px4-hil", "px4_lockstep": dataclasses.asdict(link.counts),
                         "px4_disconnected_at_s": None if link.closed_at_us is None else link.closed_at_us * 1e-6})
    manifest = {
        "format": MANIFEST_FORMAT,
        "process": "sitl",
        "config_file": str(config_path) if config_path else None,
        "scenario": plain(scenario),
        "seed": scenario.sim.seed,
        "pace": scenario.pace.mode,
        "payload_sysid": scenario.payload_system if scenario.payload is not None else None,
        "sim_time_s": fleet.t_us * 1e-6,
        "wall_time_s": wall_s,
        "exit_reason": exit_reason,
        "vehicles": vehicles,
        "vehicle_sysids": fleet.vehicle_sys_ids(),
        "impairment": fleet.impairment_counts(),  # [network.impairment]: what each impaired link did
        "versions": versions(),
    }
    path.write_text(json.dumps(manifest, indent=1) + "\n")
