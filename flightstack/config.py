"""The companion's configuration: the `[companion]` table of a scenario file.

    [companion]             sys_id, control_rate_hz, imu_rate_hz, takeoff_alt_m,
                            command_timeout_s, command_retries, link_timeout_s,
                            connections = ["udpin://127.0.0.1:14540", ...], mocap = "udpin://..."
    [companion.controller]  kind = "position_pid": kp, kd, ki (3 each), integral_limit_m_s2,
                                integral_zone_m, tilt_max_deg
                            kind = "fixed_time_smc" (paper 000 eq. 28-32): mu, lambda, eta, p,
                                k1, k2, alpha1, beta1, tilt_max_deg
                            kind = "hierarchical" (paper 001 §3, ref. [21]): K_p, K_d (3 each,
                                N/m, N s/m), tilt_max_deg
                            kind = "sliding_mode" (paper 001 §3): K_s (N s/m), alpha (1/s),
                                tilt_max_deg
                            kind = "cog_pd" (paper 003 eq. 14-16): K_p, K_d, K_dd, tilt_max_deg
    [companion.estimator]   IMU noise densities and bias random walks, initial bias sigmas,
                            mocap noise (used when the mocap message gives no covariance)
    [companion.mission]     kind = "square": side_m, altitude_m, segment_s, laps, hold_s
                            kind = "transport" (paper 000 §2, z-up ENU): payload_mass_kg,
                                cable_lengths_m, initial_directions, waypoints_m,
                                waypoint_times_s, vehicle_mass_kg, thrust_max_n,
                                tension_min_n, tension_max_n, min_cable_angle_deg, min_spread_deg,
                                sample_hz, approach_s, hold_s, put_down_s, damping_gamma_x,
                                damping_gamma_theta (paper 001's correction on the formation;
                                0: off, paper 000 as printed), payload_sys_id (0: N + 1),
                                load_sharing_m_per_n (internal tensions to the plan's, N > 3;
                                0: off, paper 000 as printed)
                                (cable i hangs from vehicle i, in [[vehicles]] order; the
                                plan is made at start-up, for the vehicle mass and thrust
                                given, which the vehicles' VEH_MASS, VEH_THR_MAX must match)
                            kind = "swing" (paper 001, one vehicle and its payload, z-up ENU):
                                payload_mass_kg, cable_length_m, start_m, amplitude_m,
                                rate_per_s2 (xi_r = start + A (1 - exp(-c t^2)) per axis),
                                duration_s, approach_s, settle_s, correction (true: the
                                vehicle tracks the corrected xi_D, eq. 4-8), gamma_x,
                                gamma_theta, cable_noise_deg, payload_sys_id (0: N + 1),
                                swing_accel_noise_m_s2, swing_noise_rad_s2

                            kind = "manipulator" (paper 003, one vehicle with an arm, z-up ENU):
                                arm_model (configs/arms), center_m, amplitude_m, omega_rad_s,
                                phase_rad (xi_d = center + A cos(omega t + phase) per axis),
                                duration_s, approach_s, joint_rate_rad_s, joint_offset_rad
                                (theta_i = rate t + offset), compensation ("filtered", "off",
                                "unfiltered"), thrust_noise_n, cog_rate_hz

`with_controller(cfg, name)` is what `flightstack run --controller NAME` applies: paper
001's "correction" (hierarchical on xi_D), "hierarchical" or "sliding_mode" on xi_r; paper
003's "compensated", "uncompensated", "compensated_unfiltered".

The companion reads from the rest of the file only the number of vehicles
(`[[vehicles]]`) and, for its default connections, the ports of `[network]`
and `[mocap]`; everything about a vehicle itself it learns over MAVLink.
Validated on load; an error names the field and the allowed range.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from flightstack.control.cog_compensated import CogPdGains
from flightstack.control.fixed_time_smc import FixedTimeGains
from flightstack.control.hierarchical import HierarchicalGains, SlidingModeGains
from flightstack.control.trajectory_correction import CorrectionGains
from flightstack.control.position_pid import PidGains
from flightstack.estimation.eskf import EskfNoise
from flightstack.estimation.swing_ekf import SwingNoise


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
class TransportMissionConfig:
    """Paper 000's cooperative transport (z-up ENU world, the mocap origin)."""

    payload_mass_kg: float
    cable_lengths_m: tuple[float, ...]
    initial_directions: tuple[tuple[float, float, float], ...]
    waypoints_m: tuple[tuple[float, float, float], ...]
    waypoint_times_s: tuple[float, ...]
    vehicle_mass_kg: float = 1.0  # what the plan assumes (checked against VEH_MASS at the start)
    thrust_max_n: float = 18.0  # f_imax of eq. 8 (checked against VEH_THR_MAX)
    tension_min_n: float = 0.1
    tension_max_n: float = 10.0
    min_cable_angle_deg: float = 60.0
    min_spread_deg: float = 0.0  # every cable at least this far off the payload's force axis (0: off)
    sample_hz: float = 20.0
    approach_s: float = 0.0  # 0: the plan starts at once, wherever the payload hangs (the paper's run)
    hold_s: float = 3.0
    put_down_s: float = 4.0
    # paper 001's correction on the formation (flightstack/control/formation_damping.py):
    # gamma_theta = 0 is paper 000 as printed
    damping: CorrectionGains = field(default_factory=lambda: CorrectionGains(gamma_x=1.0, gamma_theta=0.0))
    payload_sys_id: int = 0  # the payload's motion-capture body (0: N + 1)
    # internal tensions (N > 3 cables) brought to the plan's (flightstack/control/load_sharing.py):
    # k_f [m/N]; 0 is paper 000 as printed
    load_sharing_m_per_n: float = 0.0
    kind: str = "transport"


@dataclass(frozen=True)
class SwingMissionConfig:
    """Paper 001's transport by one vehicle (z-up ENU, the mocap origin)."""

    payload_mass_kg: float  # m
    cable_length_m: float  # l
    start_m: tuple[float, float, float]  # xi_r(0)
    amplitude_m: tuple[float, float, float]  # xi_r(inf) - xi_r(0)
    rate_per_s2: tuple[float, float, float]  # c of 1 - exp(-c t^2)
    duration_s: float = 20.0
    approach_s: float = 4.0  # from the takeoff hold to the start
    settle_s: float = 6.0  # at the start, the swing damped by the correction, before t = 0
    correction: bool = True
    correction_gains: CorrectionGains = field(default_factory=CorrectionGains)
    cable_noise_deg: float = 0.5  # the cable-direction sensor's
    payload_sys_id: int = 0  # 0: N + 1
    swing_noise: SwingNoise = field(default_factory=SwingNoise)
    kind: str = "swing"


@dataclass(frozen=True)
class ManipulatorMissionConfig:
    """Paper 003's flight (z-up ENU, the mocap origin): eq. 30's trajectory, eq. 29's joints."""

    arm_path: Path
    center_m: tuple[float, float, float] = (0.0, 0.0, 3.0)
    amplitude_m: tuple[float, float, float] = (2.0, 4.0, 3.0)
    omega_rad_s: tuple[float, float, float] = (0.02 * math.pi, 0.02 * math.pi, 0.04 * math.pi)
    phase_rad: tuple[float, float, float] = (0.0, -0.5 * math.pi, 0.0)
    duration_s: float = 100.0
    approach_s: float = 10.0
    joint_rate_rad_s: tuple[float, ...] = (0.01 * math.pi, -0.01 * math.pi, 0.01 * math.pi, 0.02 * math.pi)
    joint_offset_rad: tuple[float, ...] = (-0.5 * math.pi, 0.5 * math.pi, -0.5 * math.pi, 0.0)
    compensation: str = "filtered"  # BST_COMP 1; "off" 0; "unfiltered" 2
    thrust_noise_n: float = 0.1  # for the grasped-mass estimate
    cog_rate_hz: float = 50.0
    kind: str = "manipulator"


COMPENSATION = {"off": 0, "filtered": 1, "unfiltered": 2}
ControllerGains = PidGains | FixedTimeGains | HierarchicalGains | SlidingModeGains | CogPdGains
PAPER001_CONTROLLERS = ("correction", "hierarchical", "sliding_mode")
PAPER003_CONTROLLERS = {"compensated": "filtered", "uncompensated": "off", "compensated_unfiltered": "unfiltered"}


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
    controller: ControllerGains = field(default_factory=PidGains)
    estimator: EskfNoise = field(default_factory=EskfNoise)
    mission: MissionConfig | TransportMissionConfig | SwingMissionConfig | ManipulatorMissionConfig = field(
        default_factory=MissionConfig)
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
    value = t.get(key, None if default is None else list(default))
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
    mission = _mission(_table(c, "mission", w), f"{where} [companion.mission]", n, Path(where).parent)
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
        controller=_controller(_table(c, "controller", w), f"{where} [companion.controller]", mission),
        estimator=_estimator(_table(c, "estimator", w), f"{where} [companion.estimator]"),
        mission=mission,
        name=str(doc.get("name", Path(where).stem)),
        seed=int(_table(doc, "sim", where).get("seed", 0)),
    )


def _controller(t: dict, where: str, mission) -> ControllerGains:
    kind = t.get("kind", "position_pid")
    if kind == "fixed_time_smc":
        return _fixed_time(t, where)
    payload_kg = mission.payload_mass_kg if isinstance(mission, SwingMissionConfig) else 0.0
    if kind == "hierarchical":
        _known(t, {"kind", "K_p", "K_d", "tilt_max_deg"}, where)
        d = HierarchicalGains()
        return HierarchicalGains(K_p=_vec3(t, "K_p", where, 0.0, 1000.0, d.K_p), K_d=_vec3(t, "K_d", where, 0.0, 1000.0, d.K_d),
                                 payload_mass_kg=payload_kg,
                                 tilt_max_deg=_num(t, "tilt_max_deg", where, 5.0, 80.0, d.tilt_max_deg, "deg"))
    if kind == "sliding_mode":
        _known(t, {"kind", "K_s", "alpha", "tilt_max_deg"}, where)
        d = SlidingModeGains()
        return SlidingModeGains(K_s=_vec3(t, "K_s", where, 0.0, 1000.0, d.K_s),
                                alpha=_vec3(t, "alpha", where, 0.0, 1000.0, d.alpha), payload_mass_kg=payload_kg,
                                tilt_max_deg=_num(t, "tilt_max_deg", where, 5.0, 80.0, d.tilt_max_deg, "deg"))
    if kind == "cog_pd":
        _known(t, {"kind", "K_p", "K_d", "K_dd", "tilt_max_deg"}, where)
        d = CogPdGains()
        return CogPdGains(K_p=_vec3(t, "K_p", where, 0.0, 1000.0, d.K_p), K_d=_vec3(t, "K_d", where, 0.0, 1000.0, d.K_d),
                          K_dd=_vec3(t, "K_dd", where, 0.0, 1000.0, d.K_dd),
                          tilt_max_deg=_num(t, "tilt_max_deg", where, 5.0, 80.0, d.tilt_max_deg, "deg"))
    if kind != "position_pid":
        raise ConfigError(f"{where}: kind = {kind!r} must be one of position_pid, fixed_time_smc, hierarchical, "
                          "sliding_mode, cog_pd")
    _known(t, {"kind", "kp", "kd", "ki", "integral_limit_m_s2", "integral_zone_m", "tilt_max_deg"}, where)
    d = PidGains()
    return PidGains(
        kp=_vec3(t, "kp", where, 0.0, 100.0, d.kp),
        kd=_vec3(t, "kd", where, 0.0, 100.0, d.kd),
        ki=_vec3(t, "ki", where, 0.0, 100.0, d.ki),
        integral_limit_m_s2=_num(t, "integral_limit_m_s2", where, 0.0, 20.0, d.integral_limit_m_s2, "m/s^2"),
        integral_zone_m=_num(t, "integral_zone_m", where, 0.0, 100.0, d.integral_zone_m, "m"),
        tilt_max_deg=_num(t, "tilt_max_deg", where, 5.0, 80.0, d.tilt_max_deg, "deg"),
    )


def _fixed_time(t: dict, where: str) -> FixedTimeGains:
    _known(t, {"kind", "mu", "lambda", "eta", "p", "k1", "k2", "alpha1", "beta1", "tilt_max_deg"}, where)
    d = FixedTimeGains()
    return FixedTimeGains(
        mu=_num(t, "mu", where, 0.0, 1000.0, d.mu),
        lam=_num(t, "lambda", where, 0.0, 1000.0, d.lam),
        eta=_num(t, "eta", where, 0.0, 1000.0, d.eta),
        p=_num(t, "p", where, 1.01, 5.0, d.p),
        k1=_num(t, "k1", where, 0.0, 1000.0, d.k1),
        k2=_num(t, "k2", where, 0.0, 1000.0, d.k2),
        alpha1=_num(t, "alpha1", where, 0.01, 0.99, d.alpha1),
        beta1=_num(t, "beta1", where, 1.01, 5.0, d.beta1),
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


def _mission(t: dict, where: str, n_vehicles: int, base_dir: Path):
    kind = t.get("kind", "square")
    if kind == "transport":
        return _transport(t, where, n_vehicles)
    if kind == "swing":
        return _swing(t, where, n_vehicles)
    if kind == "manipulator":
        return _manipulator(t, where, n_vehicles, base_dir)
    if kind != "square":
        raise ConfigError(f"{where}: kind = {kind!r} must be one of square, transport, swing, manipulator")
    _known(t, {"kind", "side_m", "altitude_m", "segment_s", "laps", "hold_s"}, where)
    d = MissionConfig()
    return MissionConfig(
        kind=kind,
        side_m=_num(t, "side_m", where, 0.0, 1000.0, d.side_m, "m"),
        altitude_m=_num(t, "altitude_m", where, 0.5, 100.0, d.altitude_m, "m"),
        segment_s=_num(t, "segment_s", where, 0.5, 600.0, d.segment_s, "s"),
        laps=_int(t, "laps", where, 0, 100, d.laps),
        hold_s=_num(t, "hold_s", where, 0.0, 600.0, d.hold_s, "s"),
    )


def _list_of_vec3(t: dict, key: str, where: str, count: int | None, lo: float, hi: float) -> tuple:
    value = t.get(key)
    if not isinstance(value, list) or (count is not None and len(value) != count) or not value:
        need = f"{count}" if count is not None else "one or more"
        raise ConfigError(f"{where}: {key} must list {need} [x, y, z] vectors")
    return tuple(_vec3({key: v}, key, where, lo, hi, None) for v in value)


def _transport(t: dict, where: str, n: int) -> TransportMissionConfig:
    _known(t, {"kind", "payload_mass_kg", "cable_lengths_m", "initial_directions", "waypoints_m", "waypoint_times_s",
               "vehicle_mass_kg", "thrust_max_n", "tension_min_n", "tension_max_n", "min_cable_angle_deg", "sample_hz",
               "min_spread_deg",
               "approach_s", "hold_s", "put_down_s", "damping_gamma_x", "damping_gamma_theta", "payload_sys_id",
               "load_sharing_m_per_n"},
           where)
    d = TransportMissionConfig(0.0, (), (), (), ())
    lengths = t.get("cable_lengths_m")
    if not isinstance(lengths, list) or len(lengths) != n:
        raise ConfigError(f"{where}: cable_lengths_m must list one length per vehicle ({n})")
    lengths = tuple(_num({"cable_lengths_m": x}, "cable_lengths_m", where, 0.05, 100.0, None, "m") for x in lengths)
    directions = _list_of_vec3(t, "initial_directions", where, n, -1.0, 1.0)
    for q in directions:
        if abs(math.hypot(*q) - 1.0) > 1e-3 or q[2] <= 0.0:
            raise ConfigError(f"{where}: initial_directions: {list(q)} must be a unit vector pointing up (z > 0)")
    waypoints = _list_of_vec3(t, "waypoints_m", where, None, -1e4, 1e4)
    times = t.get("waypoint_times_s")
    if not isinstance(times, list) or len(times) != len(waypoints) or len(times) < 2:
        raise ConfigError(f"{where}: waypoint_times_s must give one time per waypoint (>= 2)")
    times = tuple(_num({"waypoint_times_s": x}, "waypoint_times_s", where, 0.0, 1e5, None, "s") for x in times)
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ConfigError(f"{where}: waypoint_times_s must increase")
    t_min = _num(t, "tension_min_n", where, 0.0, 1e4, d.tension_min_n, "N")
    return TransportMissionConfig(
        payload_mass_kg=_num(t, "payload_mass_kg", where, 0.001, 1000.0, None, "kg"),
        cable_lengths_m=lengths,
        initial_directions=directions,
        waypoints_m=waypoints,
        waypoint_times_s=times,
        vehicle_mass_kg=_num(t, "vehicle_mass_kg", where, 0.01, 1000.0, d.vehicle_mass_kg, "kg"),
        thrust_max_n=_num(t, "thrust_max_n", where, 0.1, 1e5, d.thrust_max_n, "N"),
        tension_min_n=t_min,
        tension_max_n=_num(t, "tension_max_n", where, max(t_min, 1e-3), 1e4, d.tension_max_n, "N"),
        min_cable_angle_deg=_num(t, "min_cable_angle_deg", where, 0.0, 120.0, d.min_cable_angle_deg, "deg"),
        min_spread_deg=_num(t, "min_spread_deg", where, 0.0, 60.0, d.min_spread_deg, "deg"),
        sample_hz=_num(t, "sample_hz", where, 1.0, 200.0, d.sample_hz, "Hz"),
        approach_s=_num(t, "approach_s", where, 0.0, 600.0, d.approach_s, "s"),
        hold_s=_num(t, "hold_s", where, 0.0, 600.0, d.hold_s, "s"),
        put_down_s=_num(t, "put_down_s", where, 0.5, 600.0, d.put_down_s, "s"),
        damping=CorrectionGains(_num(t, "damping_gamma_x", where, 0.01, 100.0, d.damping.gamma_x),
                                _num(t, "damping_gamma_theta", where, 0.0, 100.0, d.damping.gamma_theta)),
        payload_sys_id=_int(t, "payload_sys_id", where, 0, 255, 0) or n + 1,
        load_sharing_m_per_n=_num(t, "load_sharing_m_per_n", where, 0.0, 1.0, d.load_sharing_m_per_n, "m/N"),
    )


def _swing(t: dict, where: str, n: int) -> SwingMissionConfig:
    _known(t, {"kind", "payload_mass_kg", "cable_length_m", "start_m", "amplitude_m", "rate_per_s2", "duration_s",
               "approach_s", "settle_s", "correction", "gamma_x", "gamma_theta", "cable_noise_deg", "payload_sys_id",
               "swing_accel_noise_m_s2", "swing_noise_rad_s2"}, where)
    if n != 1:
        raise ConfigError(f"{where}: kind = \"swing\" flies one vehicle ([[vehicles]] lists {n})")
    correction = t.get("correction", True)
    if not isinstance(correction, bool):
        raise ConfigError(f"{where}: correction = {correction!r} must be true or false")
    d = SwingMissionConfig(0.0, 0.0, (0, 0, 0), (0, 0, 0), (0, 0, 0))
    dg, dn = CorrectionGains(), SwingNoise()
    return SwingMissionConfig(
        payload_mass_kg=_num(t, "payload_mass_kg", where, 0.001, 100.0, None, "kg"),
        cable_length_m=_num(t, "cable_length_m", where, 0.05, 20.0, None, "m"),
        start_m=_vec3(t, "start_m", where, -1e4, 1e4, None),
        amplitude_m=_vec3(t, "amplitude_m", where, -1e3, 1e3, None),
        rate_per_s2=_vec3(t, "rate_per_s2", where, 0.001, 100.0, None),
        duration_s=_num(t, "duration_s", where, 1.0, 3600.0, d.duration_s, "s"),
        approach_s=_num(t, "approach_s", where, 0.5, 600.0, d.approach_s, "s"),
        settle_s=_num(t, "settle_s", where, 0.0, 600.0, d.settle_s, "s"),
        correction=correction,
        correction_gains=CorrectionGains(_num(t, "gamma_x", where, 0.01, 100.0, dg.gamma_x),
                                         _num(t, "gamma_theta", where, 0.0, 100.0, dg.gamma_theta)),
        cable_noise_deg=_num(t, "cable_noise_deg", where, 0.01, 30.0, d.cable_noise_deg, "deg"),
        payload_sys_id=_int(t, "payload_sys_id", where, 0, 255, 0) or n + 1,
        swing_noise=SwingNoise(
            accel_noise_m_s2=_num(t, "swing_accel_noise_m_s2", where, 0.0, 100.0, dn.accel_noise_m_s2, "m/s^2"),
            swing_noise_rad_s2=_num(t, "swing_noise_rad_s2", where, 0.0, 100.0, dn.swing_noise_rad_s2, "rad/s^2")),
    )


def _manipulator(t: dict, where: str, n: int, base_dir: Path) -> ManipulatorMissionConfig:
    _known(t, {"kind", "arm_model", "center_m", "amplitude_m", "omega_rad_s", "phase_rad", "duration_s", "approach_s",
               "joint_rate_rad_s", "joint_offset_rad", "compensation", "thrust_noise_n", "cog_rate_hz"}, where)
    if n != 1:
        raise ConfigError(f"{where}: kind = \"manipulator\" flies one vehicle ([[vehicles]] lists {n})")
    name = t.get("arm_model")
    if not isinstance(name, str):
        raise ConfigError(f"{where}: arm_model must name an arm file (configs/arms/<name>.toml)")
    beside = base_dir.parent / "arms" / f"{name}.toml"
    path = beside if beside.exists() else Path(__file__).resolve().parents[1] / "configs" / "arms" / f"{name}.toml"
    if not path.exists():
        raise ConfigError(f"{where}: arm_model = {name!r}: no such arm file {path}")
    compensation = t.get("compensation", "filtered")
    if compensation not in COMPENSATION:
        raise ConfigError(f"{where}: compensation = {compensation!r} must be one of {', '.join(COMPENSATION)}")
    d = ManipulatorMissionConfig(path)

    def joints(key, default):
        value = t.get(key, list(default))
        if not isinstance(value, list) or len(value) != len(default):
            raise ConfigError(f"{where}: {key} must list {len(default)} numbers (one per joint)")
        return tuple(_num({key: x}, key, where, -100.0, 100.0, None) for x in value)

    return ManipulatorMissionConfig(
        arm_path=path,
        center_m=_vec3(t, "center_m", where, -1e4, 1e4, d.center_m),
        amplitude_m=_vec3(t, "amplitude_m", where, -1e3, 1e3, d.amplitude_m),
        omega_rad_s=_vec3(t, "omega_rad_s", where, 0.0, 100.0, d.omega_rad_s),
        phase_rad=_vec3(t, "phase_rad", where, -10.0, 10.0, d.phase_rad),
        duration_s=_num(t, "duration_s", where, 1.0, 3600.0, d.duration_s, "s"),
        approach_s=_num(t, "approach_s", where, 0.5, 600.0, d.approach_s, "s"),
        joint_rate_rad_s=joints("joint_rate_rad_s", d.joint_rate_rad_s),
        joint_offset_rad=joints("joint_offset_rad", d.joint_offset_rad),
        compensation=compensation,
        thrust_noise_n=_num(t, "thrust_noise_n", where, 1e-4, 100.0, d.thrust_noise_n, "N"),
        cog_rate_hz=_num(t, "cog_rate_hz", where, 1.0, 500.0, d.cog_rate_hz, "Hz"),
    )


def with_controller(cfg: CompanionConfig, name: str) -> CompanionConfig:
    """The same scenario flown by `name`: paper 001's PAPER001_CONTROLLERS (the scenario's gains
    for that kind if it gives them, §3's otherwise) or paper 003's PAPER003_CONTROLLERS."""
    m = cfg.mission
    if name in PAPER003_CONTROLLERS and isinstance(m, ManipulatorMissionConfig):
        return replace(cfg, mission=replace(m, compensation=PAPER003_CONTROLLERS[name]))
    if name not in PAPER001_CONTROLLERS or not isinstance(m, SwingMissionConfig):
        raise ConfigError(f"--controller {name}: needs a swing mission and one of {', '.join(PAPER001_CONTROLLERS)}, "
                          f"or a manipulator mission and one of {', '.join(PAPER003_CONTROLLERS)}")
    if name == "sliding_mode":
        gains = cfg.controller if isinstance(cfg.controller, SlidingModeGains) else SlidingModeGains(payload_mass_kg=m.payload_mass_kg)
    else:
        gains = cfg.controller if isinstance(cfg.controller, HierarchicalGains) else HierarchicalGains(payload_mass_kg=m.payload_mass_kg)
    return replace(cfg, controller=gains, mission=replace(m, correction=name == "correction"))
