"""The companion's configuration: the `[companion]` table of a scenario file.

    [companion]             sys_id, control_rate_hz, imu_rate_hz, takeoff_alt_m,
                            command_timeout_s, command_retries, link_timeout_s,
                            connections = ["udpin://127.0.0.1:14540", ...], mocap = "udpin://..."
    [companion.controller]  kind = "position_pid", kp, kd, ki (3 each), integral_limit_m_s2, tilt_max_deg
    [companion.estimator]   IMU noise densities and bias random walks, initial bias sigmas,
                            mocap noise (used when the mocap message gives no covariance)
    [companion.mission]     kind = "square", side_m, altitude_m, segment_s, laps, hold_s

The companion reads from the rest of the file only the number of vehicles
(`[[vehicles]]`) and, for its default connections, the ports of `[network]`
and `[mocap]`; everything about a vehicle itself it learns over MAVLink.
Validated on load; an error names the field and the allowed range.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from flightstack.control.position_pid import PidGains
from flightstack.estimation.eskf import EskfNoise


class ConfigError(ValueError):
    pass


@dataclass(frozen=True)
class MissionConfig:
    kind: str = "square"
    side_m: float = 4.0
    altitude_m: float = 2.5
    segment_s: float = 4.0
    laps: int = 1
    hold_s: float = 2.0


@dataclass(frozen=True)
class CompanionConfig:
    connections: tuple[str, ...]
    mocap: str | None
    sys_id: int = 245
    comp_id: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    control_rate_hz: float = 250.0
    imu_rate_hz: float = 250.0
    takeoff_alt_m: float = 2.5
    command_timeout_s: float = 0.5
    command_retries: int = 3
    link_timeout_s: float = 3.0
    controller: PidGains = field(default_factory=PidGains)
    estimator: EskfNoise = field(default_factory=EskfNoise)
    mission: MissionConfig = field(default_factory=MissionConfig)
    name: str = "scenario"
    seed: int = 0

    @property
    def n_vehicles(self) -> int:
        return len(self.connections)


def _num(t: dict, key: str, where: str, lo: float, hi: float, default, unit: str = "") -> float:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
        raise ConfigError(f"{where}: {key} = {value!r} is out of range (allowed {lo:g} .. {hi:g}{' ' + unit if unit else ''})")
    return float(value)


def _int(t: dict, key: str, where: str, lo: int, hi: int, default) -> int:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{where}: {key} = {value!r} must be an integer in {lo} .. {hi}")
    return value


def _vec3(t: dict, key: str, where: str, lo: float, hi: float, default) -> tuple[float, float, float]:
    value = t.get(key, list(default))
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: {key} = {value!r} must be a list of 3 numbers")
    return tuple(_num({key: x}, key, where, lo, hi, None) for x in value)


def _known(t: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})")


def _table(t: dict, key: str, where: str) -> dict:
    value = t.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    return value


def load(path: Path, connections: list[str] | None = None, mocap: str | None = None) -> CompanionConfig:
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such scenario file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return parse(doc, str(path), connections, mocap)


def parse(doc: dict, where: str, connections: list[str] | None = None, mocap: str | None = None) -> CompanionConfig:
    vehicles = doc.get("vehicles", [])
    if not isinstance(vehicles, list) or not vehicles:
        raise ConfigError(f"{where}: [[vehicles]] must list the vehicles to fly")
    n = len(vehicles)
    net = _table(doc, "network", where)
    mocap_t = _table(doc, "mocap", where)
    c = _table(doc, "companion", where)
    w = f"{where} [companion]"
    _known(c, {"sys_id", "control_rate_hz", "imu_rate_hz", "takeoff_alt_m", "command_timeout_s", "command_retries",
               "link_timeout_s", "connections", "mocap", "controller", "estimator", "mission"}, w)
    if connections is None:
        connections = c.get("connections")
    if connections is None:
        host = net.get("remote_host", "127.0.0.1")
        base = net.get("onboard_remote_base", 14540)
        connections = [f"udpin://{host}:{base + i}" for i in range(n)]
    if not isinstance(connections, list) or len(connections) != n or not all(isinstance(u, str) for u in connections):
        raise ConfigError(f"{w}: connections must list one URL per vehicle ({n})")
    if mocap is None:
        mocap = c.get("mocap")
    if mocap is None and mocap_t.get("enabled", True):
        mocap = f"udpin://{net.get('remote_host', '127.0.0.1')}:{mocap_t.get('remote_port', 14620)}"
    return CompanionConfig(
        connections=tuple(connections),
        mocap=mocap,
        sys_id=_int(c, "sys_id", w, 1, 254, 245),
        control_rate_hz=_num(c, "control_rate_hz", w, 10.0, 1000.0, 250.0, "Hz"),
        imu_rate_hz=_num(c, "imu_rate_hz", w, 10.0, 1000.0, 250.0, "Hz"),
        takeoff_alt_m=_num(c, "takeoff_alt_m", w, 0.5, 80.0, 2.5, "m"),
        command_timeout_s=_num(c, "command_timeout_s", w, 0.01, 10.0, 0.5, "s"),
        command_retries=_int(c, "command_retries", w, 0, 20, 3),
        link_timeout_s=_num(c, "link_timeout_s", w, 0.1, 60.0, 3.0, "s"),
        controller=_controller(_table(c, "controller", w), f"{where} [companion.controller]"),
        estimator=_estimator(_table(c, "estimator", w), f"{where} [companion.estimator]"),
        mission=_mission(_table(c, "mission", w), f"{where} [companion.mission]"),
        name=str(doc.get("name", Path(where).stem)),
        seed=int(_table(doc, "sim", where).get("seed", 0)),
    )


def _controller(t: dict, where: str) -> PidGains:
    _known(t, {"kind", "kp", "kd", "ki", "integral_limit_m_s2", "integral_zone_m", "tilt_max_deg"}, where)
    kind = t.get("kind", "position_pid")
    if kind != "position_pid":
        raise ConfigError(f"{where}: kind = {kind!r} must be one of position_pid")
    d = PidGains()
    return PidGains(
        kp=_vec3(t, "kp", where, 0.0, 100.0, d.kp),
        kd=_vec3(t, "kd", where, 0.0, 100.0, d.kd),
        ki=_vec3(t, "ki", where, 0.0, 100.0, d.ki),
        integral_limit_m_s2=_num(t, "integral_limit_m_s2", where, 0.0, 20.0, d.integral_limit_m_s2, "m/s^2"),
        integral_zone_m=_num(t, "integral_zone_m", where, 0.0, 100.0, d.integral_zone_m, "m"),
        tilt_max_deg=_num(t, "tilt_max_deg", where, 5.0, 80.0, d.tilt_max_deg, "deg"),
    )


def _estimator(t: dict, where: str) -> EskfNoise:
    d = EskfNoise()
    fields = {name: getattr(d, name) for name in d.__dataclass_fields__}
    fields["mocap_attitude_deg"] = math.degrees(fields.pop("mocap_attitude_rad"))
    _known(t, set(fields), where)
    values = {k: _num(t, k, where, 0.0, 10.0, v) for k, v in fields.items()}
    values["mocap_attitude_rad"] = math.radians(values.pop("mocap_attitude_deg"))
    return EskfNoise(**values)


def _mission(t: dict, where: str) -> MissionConfig:
    _known(t, {"kind", "side_m", "altitude_m", "segment_s", "laps", "hold_s"}, where)
    kind = t.get("kind", "square")
    if kind != "square":
        raise ConfigError(f"{where}: kind = {kind!r} must be one of square")
    d = MissionConfig()
    return MissionConfig(
        kind=kind,
        side_m=_num(t, "side_m", where, 0.0, 1000.0, d.side_m, "m"),
        altitude_m=_num(t, "altitude_m", where, 0.5, 100.0, d.altitude_m, "m"),
        segment_s=_num(t, "segment_s", where, 0.5, 600.0, d.segment_s, "s"),
        laps=_int(t, "laps", where, 0, 100, d.laps),
        hold_s=_num(t, "hold_s", where, 0.0, 600.0, d.hold_s, "s"),
    )
