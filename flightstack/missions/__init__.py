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

__all__ = ["FleetSettings", "FlyingVehicle", "Mission", "MissionBase", "MissionRegistry", "ParamSetting",
           "builtin_missions"]

BUILTIN = ("square", "transport", "swing", "manipulator", "dual_arm")
ENTRY_POINT_GROUP = "flightstack.missions"


@dataclass(frozen=True)
class MissionRegistry:
    missions: tuple[type, ...] = ()  # mission classes, each with its `kind`

    @property
    def types(self) -> dict[str, type]:
        return {cls.kind: cls for cls in self.missions}

    def with_mission(self, mission_type: type) -> "MissionRegistry":
        return MissionRegistry(tuple(c for c in self.missions if c.kind != mission_type.kind) + (mission_type,))

    def get(self, kind: str) -> type:
        try:
            return self.types[kind]
        except KeyError:
            raise KeyError(f"unknown mission kind {kind!r} (known: {', '.join(self.types)})") from None

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(self.types)


@lru_cache(maxsize=1)
def builtin_missions() -> MissionRegistry:
    """The project's missions and those installed packages declare (entry points)."""
    registry = MissionRegistry()
    for kind in BUILTIN:
        registry = registry.with_mission(import_module(f"flightstack.missions.{kind}.mission").MISSION)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        registry = registry.with_mission(ep.load())
    return registry
