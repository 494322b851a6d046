"""The mission interface: all the companion's generic loop (`node`, `agent`) knows of a mission.

A mission is a plug-in. Each is a package `flightstack/missions/<kind>/` (or any installed
package declaring an entry point in the group "flightstack.missions") with
- its configuration, a `Schema` with `kind: Literal["<kind>"]` (the `[companion.mission]`
  table), validated with the scenario file;
- a class implementing `Mission` (most subclass `MissionBase` for its no-op defaults),
  built once per companion run from that configuration and the `FleetSettings`;
- optionally its methods (`flightstack run --controller NAME`), what each changes in the
  configuration; and its analysis, where it has one.

During a run the node and the agents call, per vehicle index i (the order of
`[[vehicles]]`): `controller` and `autopilot_settings` while each vehicle is configured;
`on_topic`, `on_body_pose`, `messages` and `fleet_update` as telemetry arrives, from the
start; `start` once, when every vehicle still flying holds in OFFBOARD; then `reference`
and, at every control step, `control_reference` until `end_s`; `log_columns`,
`log_values` and `log_rows` for the companion's log; `manifest` for the run manifest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ClassVar, Mapping, Protocol, Sequence

import numpy as np

from flightstack.control import Controller, make_controller
from flightstack.control.base import Reference, VehicleParameters
from flightstack.estimation.eskf import StateEstimate
from flightstack.schema import Schema
from flightstack.topics import ImuSample, PoseMeasurement


@dataclass(frozen=True)
class FleetSettings:
    """What a mission is told of the fleet it flies."""

    n_vehicles: int
    control_rate_hz: float
    scenario_dir: Path  # where the scenario file is (missions find their data files from it)


@dataclass(frozen=True)
class ParamSetting:
    """An autopilot parameter a mission sets before the vehicle enters OFFBOARD."""

    name: str
    value: float
    integer: bool = False


class FlyingVehicle(Protocol):
    """What a mission may read of a vehicle the companion flies."""

    index: int
    sys_id: int | None
    now: float  # the vehicle's clock: its newest telemetry stamp [s]
    params: Mapping[str, float]  # the autopilot parameters read (MPC_THR_HOVER, ...)
    vehicle: VehicleParameters | None  # its airframe model (configured or read), once known
    hold: Reference | None  # where it holds before the mission

    @property
    def in_mission(self) -> bool: ...

    @property
    def last_imu(self) -> ImuSample | None: ...

    @property
    def thrust_n(self) -> float:
        """The collective thrust of its current setpoint [N]."""

    def estimate(self) -> StateEstimate | None: ...

    def log(self, text: str) -> None:
        """Say something about this vehicle (prefixed with its sysid and clock)."""


class Mission(Protocol):
    kind: ClassVar[str]
    Config: ClassVar[type[Schema]]
    METHODS: ClassVar[tuple[str, ...]]  # names for `flightstack run --controller`
    end_s: float  # when the mission ends (set by `start`)
    coupled: ClassVar[bool]  # the vehicles are joined: they take off together, a fault stops all

    def controller(self, i: int, gains: Schema, vehicle: VehicleParameters) -> Controller: ...

    def autopilot_settings(self, i: int) -> tuple[ParamSetting, ...]: ...

    def on_topic(self, i: int, topic: object, estimate: Callable[[], StateEstimate | None]) -> None:
        """A topic from vehicle i's link (IMU, joints, cable direction ...); estimate() is its
        filter's output, or None before the filter runs (computed only if asked for)."""

    def on_body_pose(self, pose: PoseMeasurement) -> None:
        """A motion-capture pose of a body that is not one of the vehicles (a payload)."""

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        """Begin at t0 with the vehicles still flying, each holding at `hold`; returns end_s."""

    def resume(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float | None:
        """A restarted companion found the fleet flying: resume the mission from the fleet's state
        at t0 and return its end, or None to fly it from its start (`start`)."""

    def ready_to_go(self, now_s: float) -> bool:
        """Whether the fleet, holding in OFFBOARD, is ready for `start` or a restarted companion's
        `resume` (a payload settled)."""

    def reference(self, i: int, t: float) -> Reference: ...

    def control_reference(self, vehicle: FlyingVehicle, reference: Reference) -> Reference:
        """At each control step (whatever the phase): the reference the controller tracks."""

    def fleet_update(self, now_s: float, vehicles: Sequence[FlyingVehicle]) -> None: ...

    def prepare(self, t_s: float) -> None:
        """Work the control period at t_s will need, done while the companion waits for its
        telemetry (a cache warmed: it must not change what any call returns)."""

    def messages(self, vehicle: FlyingVehicle) -> list: ...

    def log_columns(self) -> tuple[str, ...]: ...

    def log_values(self, i: int) -> list[str]: ...

    def log_rows(self, vehicle: FlyingVehicle) -> list[tuple[str, np.ndarray]]:
        """Extra rows after vehicle's log row: (name, a position ENU), e.g. the payload's reference."""

    def manifest(self) -> dict:
        """What the run manifest records of this mission (times the reports need)."""

    @classmethod
    def method_of(cls, gains: Schema, config: Schema) -> str | None:
        """The method a configuration flies (None: the mission has no methods)."""

    @classmethod
    def with_method(cls, name: str, gains: Schema, config: Schema) -> tuple[Schema, Schema]:
        """The controller gains and mission configuration that fly method `name`."""


class MissionBase:
    """Defaults for a `Mission`: the scenario's controller, no settings, topics, messages or log
    columns of its own, the reference tracked as it is, no methods."""

    METHODS: ClassVar[tuple[str, ...]] = ()
    end_s: float = 0.0
    #: the vehicles are joined (a tethered payload): they take off only together, and a fault of
    #: one stops the mission for all (the others hold, then land; docs/faults.md)
    coupled: ClassVar[bool] = False

    def controller(self, i: int, gains: Schema, vehicle: VehicleParameters) -> Controller:
        return make_controller(gains, vehicle)

    def resume(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float | None:
        return None  # flown again from its start

    def ready_to_go(self, now_s: float) -> bool:
        return True

    def autopilot_settings(self, i: int) -> tuple[ParamSetting, ...]:
        return ()

    def on_topic(self, i: int, topic: object, estimate: Callable[[], StateEstimate | None]) -> None:
        pass

    def on_body_pose(self, pose: PoseMeasurement) -> None:
        pass

    def control_reference(self, vehicle: FlyingVehicle, reference: Reference) -> Reference:
        return reference

    def fleet_update(self, now_s: float, vehicles: Sequence[FlyingVehicle]) -> None:
        pass

    def prepare(self, t_s: float) -> None:
        pass

    def messages(self, vehicle: FlyingVehicle) -> list:
        return []

    def log_columns(self) -> tuple[str, ...]:
        return ()

    def log_values(self, i: int) -> list[str]:
        return []

    def log_rows(self, vehicle: FlyingVehicle) -> list[tuple[str, np.ndarray]]:
        return []

    def manifest(self) -> dict:
        return {}

    @classmethod
    def method_of(cls, gains: Schema, config: Schema) -> str | None:
        return None

    @classmethod
    def with_method(cls, name: str, gains: Schema, config: Schema) -> tuple[Schema, Schema]:
        raise ValueError(f"--controller {name}: the {cls.kind} mission has no methods to choose from")
