"""The companion's configuration: the `[companion]` table of a scenario file.

    [companion]             sys_id, control_rate_hz, imu_rate_hz, takeoff_alt_m, command_timeout_s,
                            command_retries, link_timeout_s, connections = ["udpin://...", ...],
                            mocap = "udpin://..."
    [companion.controller]  kind = "position_pid" (default), "fixed_time_smc" (paper 000),
                            "hierarchical", "sliding_mode" (paper 001), "cog_pd" (paper 003), and
                            that controller's gains (`flightstack.control`)
    [companion.estimator]   the filter's pose source (motion capture or the autopilot's ODOMETRY)
                            and noise model (`flightstack.estimation.eskf.EskfNoise`)
    [companion.vehicle]     mass_kg, max_thrust_n: the airframe model (default: read from the
                            autopilot's VEH_MASS, VEH_THR_MAX, which only this project's SITL has)
    [companion.mission]     kind = "square" (default), "transport", "swing", "manipulator" or a
                            plug-in's (`flightstack.missions`), and that mission's fields

Every field, its default, range and unit is declared once, in its model (`flightstack
schema` prints them all as JSON Schema; docs/configuration.md lists them). Of the rest of
the file the companion reads only the number of vehicles (`[[vehicles]]`), the name and
seed, for its default connections the ports of `[network]` and `[mocap]`, `[network.impairment]
to_companion` (what the network does to the vehicles' telemetry: the companion applies it as it
receives, `flightstack.link.impairment`), and each vehicle's `start_ned_m` (where its autopilot's local frame is in the world, for source = "autopilot");
everything else about a vehicle it learns over MAVLink.

`with_method(cfg, name)` is what `flightstack run --controller NAME` applies: the mission's
method of that name (paper 001's "correction", "hierarchical", "sliding_mode"; paper 003's
"compensated", "uncompensated", "compensated_unfiltered").
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import Field, ValidationError, create_model, model_validator

from flightstack.control import CONTROLLER_GAINS, PidGains
from flightstack.estimation.eskf import EskfNoise
from flightstack.link.impairment import LinkModel
from flightstack.link.signing import read_key_file
from flightstack.missions import MissionRegistry, builtin_missions
from flightstack.schema import (ConfigError, Int, Real, Schema, Text, check_against, describe, described, integer,
                                load_scenario_file, real)

__all__ = ["CompanionConfig", "ConfigError", "load", "parse", "schema", "with_method"]

WORLD_SCHEMA = Path(__file__).resolve().parents[1] / "configs" / "schema" / "sitl.schema.json"
ControllerGains = Annotated[Union[CONTROLLER_GAINS], Field(discriminator="kind")]


class VehicleTable(Schema):
    """[companion.vehicle]: what the controllers need of the airframe. A field left out is read
    from the autopilot (VEH_MASS, VEH_THR_MAX: this project's SITL); a real PX4 has neither."""

    mass_kg: Real | None = real(None, ge=0.01, le=1000.0, unit="kg", doc="the vehicle's mass")
    max_thrust_n: Real | None = real(None, ge=0.1, le=1e5, unit="N",
                                     doc="collective thrust at normalised thrust 1 (PX4 SIH: 4 x SIH_T_MAX)")


class CompanionTable(Schema):
    """[companion], its mission validated separately (`companion_model` adds it)."""

    sys_id: Int = integer(245, ge=1, le=254, doc="the companion's MAVLink system id")
    control_rate_hz: Real = real(250.0, ge=10.0, le=1000.0, unit="Hz")
    imu_rate_hz: Real = real(250.0, ge=10.0, le=1000.0, unit="Hz", doc="HIGHRES_IMU asked of each vehicle")
    takeoff_alt_m: Real = real(2.5, ge=0.5, le=80.0, unit="m", doc="MIS_TAKEOFF_ALT set before the takeoff")
    command_timeout_s: Real = real(0.5, ge=0.01, le=10.0, unit="s", doc="the first try's, on the vehicle's clock")
    command_backoff: Real = real(1.5, ge=1.0, le=4.0, doc="each retry of a command or parameter waits this much "
                                                          "longer than the one before")
    command_timeout_max_s: Real = real(2.0, ge=0.01, le=30.0, unit="s", doc="the longest a try waits")
    command_retries: Int = integer(8, ge=0, le=20, doc="tries after the first (9 tries: ~14 s with the defaults)")
    link_timeout_s: Real = real(3.0, ge=0.1, le=60.0, unit="s", doc="nothing heard from the vehicle for this long: "
                                                                    "link lost")
    pose_timeout_s: Real = real(1.0, ge=0.05, le=60.0, unit="s", doc="flown on motion capture, a vehicle with no "
                                                                     "pose for this long is landed by its autopilot")
    vehicle_clocks: Literal["shared", "per_vehicle"] = described(
        "shared", doc="shared: the vehicles stamp telemetry with one clock (this project's SITL); per_vehicle: each "
                      "with its own (real PX4, real vehicles), aligned at first contact")
    connections: tuple[Text, ...] | None = described(None, doc="one URL per vehicle (default: the [network] ports)")
    mocap: Text | None = described(None, doc="the motion-capture stream's URL (default: the [mocap] port)")
    controller: ControllerGains = described(PidGains(), doc="kind and gains")
    estimator: EskfNoise = EskfNoise()
    vehicle: VehicleTable = VehicleTable()

    @model_validator(mode="before")
    @classmethod
    def _default_kinds(cls, data: Any) -> Any:
        """A table without `kind` is the default one (position_pid, square)."""
        if not isinstance(data, dict):
            return data
        for key, kind in (("controller", "position_pid"), ("mission", "square")):
            if isinstance(data.get(key), dict) and "kind" not in data[key]:
                data = {**data, key: {"kind": kind, **data[key]}}
        return data


@lru_cache(maxsize=8)
def companion_model(registry: MissionRegistry) -> type[CompanionTable]:
    """[companion] with `mission` one of the registry's missions (by kind)."""
    configs = registry.configs
    mission = Annotated[Union[configs], Field(discriminator="kind")] if len(configs) > 1 else configs[0]
    default = registry.config("square")() if "square" in registry.kinds else ...
    return create_model("Companion", __base__=CompanionTable,
                        mission=(mission, described(default, doc="kind and the mission's fields")))


@dataclass(frozen=True)
class CompanionConfig:
    """The resolved configuration a companion run flies with."""

    connections: tuple[str, ...]
    mocap: str | None
    companion: CompanionTable  # [companion], its `mission` the mission's own `Config`
    name: str = "scenario"
    seed: int = 0
    scenario_dir: Path = Path(".")
    comp_id: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    #: where each vehicle's autopilot has its local frame's origin, world ENU (its start point)
    origins_enu_m: tuple[tuple[float, float, float], ...] = ()
    #: [network.impairment] to_companion, applied to what each vehicle's link receives (its
    #: `vehicles`: the ones it applies to, empty for all), and its seed
    impairment: LinkModel = LinkModel()
    impairment_vehicles: tuple[int, ...] = ()
    impairment_seed: int = 0
    #: [security] signing_key_file (or `flightstack run --signing-key`): sign with it, refuse
    #: what is not signed with it, give it to a vehicle without one (flightstack.link.signing)
    signing_key_file: Path | None = None

    def impairment_of(self, i: int) -> LinkModel:
        """Vehicle i's to_companion model (a perfect link if the table names other vehicles)."""
        return self.impairment if not self.impairment_vehicles or i in self.impairment_vehicles else LinkModel()

    @property
    def n_vehicles(self) -> int:
        return len(self.connections)

    @property
    def controller(self) -> Schema:
        return self.companion.controller

    @property
    def mission(self) -> Schema:
        return self.companion.mission


def load(path: Path, connections: list[str] | None = None, mocap: str | None = None,
         registry: MissionRegistry | None = None) -> CompanionConfig:
    """A scenario file, overlays resolved, validated whole: [companion] by its models here, the
    rest against the schema the SITL publishes (configs/schema/sitl.schema.json)."""
    path = Path(path)
    doc = load_scenario_file(path)
    check_against({k: v for k, v in doc.items() if k != "companion"}, json.loads(WORLD_SCHEMA.read_text()), str(path))
    cfg = parse(doc, str(path), connections, mocap, registry, path.parent)
    check_model_against_world(cfg.mission, doc, str(path))
    return cfg


#: the world's table of the arm a mission flies, by mission kind (the rest: [arm], paper 003's)
ARM_TABLES = {"dual_arm": "arms"}


def check_model_against_world(mission: Schema, doc: dict, where: str) -> None:
    """What the mission assumes and the scenario's world states (the payload's mass, the cables'
    lengths, the arm) must agree, unless the scenario lists the field in model_errors (a
    model-error study). The SITL checks the same, and the vehicles' mass and thrust against
    their files; the companion checks those against VEH_MASS and VEH_THR_MAX in flight."""
    intended = set(doc.get("model_errors", ()))
    cables = {}
    for k, c in enumerate(doc.get("cables", [])):
        cables.setdefault(c["vehicle"], (k, c["length_m"]))
    pairs = []
    if "payload" in doc and hasattr(mission, "payload_mass_kg"):
        pairs.append(("payload_mass_kg", mission.payload_mass_kg, "payload.mass_kg", doc["payload"]["mass_kg"]))
    for i, length in enumerate(getattr(mission, "cable_lengths_m", ())):
        if i in cables:
            pairs.append((f"cable_lengths_m[{i}]", length, f"cables[{cables[i][0]}].length_m", cables[i][1]))
    if hasattr(mission, "cable_length_m") and 0 in cables:
        pairs.append(("cable_length_m", mission.cable_length_m, f"cables[{cables[0][0]}].length_m", cables[0][1]))
    if hasattr(mission, "arm_model"):  # a mission that flies an arm: the world must have it
        table = ARM_TABLES.get(mission.kind, "arm")
        if table not in doc:
            raise ConfigError(f'{where}: companion.mission.kind = "{mission.kind}": the scenario needs [{table}] '
                              f"(the arm {mission.arm_model!r} the mission flies)")
        pairs.append(("arm_model", mission.arm_model, f"{table}.model", doc[table]["model"]))
    for name, model, world_name, world in pairs:
        field = name.split("[")[0]
        same = model == world if isinstance(world, str) else math.isclose(model, world, rel_tol=1e-3)
        if field not in intended and not same:
            raise ConfigError(f"{where}: companion.mission.{name} = {model!r} but {world_name} = {world!r}: the "
                              f"companion's model is not the world (list {field!r} in model_errors if the "
                              "difference is meant)")


def _table(doc: dict, key: str, where: str) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: {key}: must be a table")
    return value


def parse(doc: dict, where: str, connections: list[str] | None = None, mocap: str | None = None,
          registry: MissionRegistry | None = None, scenario_dir: Path = Path(".")) -> CompanionConfig:
    registry = registry or builtin_missions()
    vehicles = doc.get("vehicles", [])
    if not isinstance(vehicles, list) or not vehicles:
        raise ConfigError(f"{where}: vehicles: [[vehicles]] must list the vehicles to fly")
    n = len(vehicles)
    model = companion_model(registry)
    try:
        table = model.model_validate(_table(doc, "companion", where),
                                     context={"n_vehicles": n, "scenario_dir": scenario_dir})
    except ValidationError as exc:
        raise ConfigError(describe(exc, model.model_json_schema(), where, ("companion",))) from None
    net, mocap_t = _table(doc, "network", where), _table(doc, "mocap", where)
    if connections is None:
        connections = table.connections
    if connections is None:
        host, base = net.get("remote_host", "127.0.0.1"), net.get("onboard_remote_base", 14540)
        connections = [f"udpin://{host}:{base + i}" for i in range(n)]
    if len(connections) != n:
        raise ConfigError(f"{where}: companion.connections = {list(connections)!r}: must list one URL per vehicle ({n})")
    if mocap is None:
        mocap = table.mocap
    if mocap is None and mocap_t.get("enabled", True):
        mocap = f"udpin://{net.get('remote_host', '127.0.0.1')}:{mocap_t.get('remote_port', 14620)}"
    origins = tuple(_start_enu(v) for v in vehicles)
    seed = int(_table(doc, "sim", where).get("seed", 0))
    impairment = net.get("impairment", {})  # validated by the world's schema (`load`)
    seed_of_links = impairment.get("seed")
    to_companion = impairment.get("to_companion", {})
    key_file = _table(doc, "security", where).get("signing_key_file")
    return CompanionConfig(tuple(connections), mocap, table, name=str(doc.get("name", Path(where).stem)),
                           seed=seed, scenario_dir=scenario_dir, origins_enu_m=origins,
                           impairment=LinkModel(**{k: v for k, v in to_companion.items() if k != "vehicles"}),
                           impairment_vehicles=tuple(to_companion.get("vehicles", ())),
                           impairment_seed=seed if seed_of_links is None else int(seed_of_links),
                           signing_key_file=None if key_file is None else signing_key_path(
                               scenario_dir / Path(key_file).expanduser(), f"{where}: security.signing_key_file"))


def signing_key_path(path: Path, what: str) -> Path:
    """A signing key file, checked readable and well formed now (a ConfigError naming `what`)."""
    try:
        read_key_file(path)
    except ValueError as exc:
        raise ConfigError(f"{what}: {exc}") from None
    return path.resolve()


def _start_enu(vehicle) -> tuple[float, float, float]:
    """A [[vehicles]] entry's start_ned_m as ENU (the SITL has validated it)."""
    n, e, d = (vehicle.get("start_ned_m", (0.0, 0.0, 0.0)) if isinstance(vehicle, dict) else (0.0, 0.0, 0.0))
    return (float(e), float(n), 0.0 - float(d))


def with_method(cfg: CompanionConfig, name: str, registry: MissionRegistry | None = None) -> CompanionConfig:
    """The same scenario flown by its mission's method `name` (`flightstack run --controller`)."""
    mission_type = (registry or builtin_missions()).get(cfg.mission.kind)
    try:
        gains, mission = mission_type.with_method(name, cfg.controller, cfg.mission)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return replace(cfg, companion=cfg.companion.model_copy(update={"controller": gains, "mission": mission}))


def method_of(cfg: CompanionConfig, registry: MissionRegistry | None = None) -> str | None:
    """The method the configuration flies, if its mission has methods."""
    return (registry or builtin_missions()).get(cfg.mission.kind).method_of(cfg.controller, cfg.mission)


def schema(registry: MissionRegistry | None = None) -> dict:
    """JSON Schema of the [companion] table, every mission's included (`flightstack schema`)."""
    return companion_model(registry or builtin_missions()).model_json_schema()
