"""The companion's missions, found by their `kind` in a `MissionRegistry`.

The built-in missions are `square`, `transport` (paper 000), `swing` (paper 001),
`manipulator` (paper 003) and `dual_arm` (paper 002). Another package adds one by declaring
an entry point in the group "flightstack.missions" that names its mission class (a `Mission`, see
`flightstack.missions.base`), or, in-process, with `builtin_missions().with_mission(cls)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import import_module
from importlib.metadata import entry_points

from flightstack.missions.base import FleetSettings, FlyingVehicle, Mission, MissionBase, ParamSetting

__all__ = ["BuiltinMission", "FleetSettings", "FlyingVehicle", "Mission", "MissionBase", "MissionRegistry",
           "ParamSetting", "builtin_missions"]

# kind, and the class in flightstack/missions/<kind>/config.py that validates its table
BUILTIN = (("square", "SquareConfig"), ("transport", "TransportConfig"), ("swing", "SwingConfig"),
           ("manipulator", "ManipulatorConfig"), ("dual_arm", "DualArmConfig"))
ENTRY_POINT_GROUP = "flightstack.missions"


@dataclass(frozen=True)
class BuiltinMission:
    """A built-in mission before it is flown: its kind and configuration, its class imported by
    `load` (a companion imports only the mission it flies, not every mission's planners)."""

    kind: str
    Config: type
    module: str  # the module whose MISSION is the mission's class

    def load(self) -> type:
        return import_module(self.module).MISSION


@dataclass(frozen=True)
class MissionRegistry:
    missions: tuple = ()  # mission classes (each with its `kind` and `Config`), or BuiltinMission entries

    def with_mission(self, mission_type: type) -> "MissionRegistry":
        return MissionRegistry(tuple(c for c in self.missions if c.kind != mission_type.kind) + (mission_type,))

    def _entry(self, kind: str):
        entry = next((e for e in self.missions if e.kind == kind), None)
        if entry is None:
            raise KeyError(f"unknown mission kind {kind!r} (known: {', '.join(self.kinds)})")
        return entry

    def get(self, kind: str) -> type:
        """The mission class of `kind` (a built-in one imported now)."""
        entry = self._entry(kind)
        return entry.load() if isinstance(entry, BuiltinMission) else entry

    def config(self, kind: str) -> type:
        """The configuration class of `kind`, without importing its mission."""
        return self._entry(kind).Config

    @property
    def configs(self) -> tuple[type, ...]:
        return tuple(entry.Config for entry in self.missions)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(entry.kind for entry in self.missions)


@lru_cache(maxsize=1)
def builtin_missions() -> MissionRegistry:
    """The project's missions and those installed packages declare (entry points)."""
    registry = MissionRegistry()
    for kind, config in BUILTIN:
        entry = BuiltinMission(kind, getattr(import_module(f"flightstack.missions.{kind}.config"), config),
                               f"flightstack.missions.{kind}.mission")
        registry = registry.with_mission(entry)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        registry = registry.with_mission(ep.load())
    return registry
