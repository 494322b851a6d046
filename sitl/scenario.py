"""Scenario files (`configs/scenarios/*.toml`): what the physics process runs.

    [sim]       rate_hz, autopilot_rate_hz, seed, duration_s, preflight_s
    [pace]      mode = "realtime" | "speedup" | "lockstep" | "unpaced", speedup,
                lockstep_timeout_s, lockstep_idle = "wait" | "run"
    [home]      lat_deg, lon_deg, alt_m             (the scenario's NED origin)
    [network]   bind_host, remote_host, onboard_bind_base, onboard_remote_base,
                gcs_bind_base, gcs_remote_port
    [sensors.imu]       accel/gyro noise density, bias random walk, initial bias
    [sensors.estimate]  the autopilot estimate's error sigmas and correlation times
    [mocap]     enabled, rate_hz, position_noise_m, attitude_noise_deg, latency_s,
                bind_port, remote_port
    [payload]   mass_kg, start_ned_m, drag_n_s_m, baumgarte_alpha, baumgarte_beta, sys_id
    [[cables]]  vehicle (index), length_m, attach_offset_frd_m
    [sensors.cable]      rate_hz, noise_deg     (cable direction, per cable)
    [sensors.load_cell]  enabled, rate_hz, noise_n
    [arm]       model (configs/arms), vehicle, landing_gear_m, initial_joints_rad, servo_kp_nm_rad,
                servo_kd_nm_s_rad, servo_torque_max_nm, servo_rate_max_rad_s, telemetry_rate_hz
    [[arm.loads]]        t_s, mass_kg       (a grasped mass at the tool from t_s on)
    [[disturbances]]     vehicle, t_s, duration_s (0: to the end), torque_frd_nm
    [params]    parameter overrides for every vehicle, e.g. COM_OF_LOSS_T = 0.5
    [[vehicles]] model, start_ned_m, yaw_deg, [vehicles.params]

Every field is validated on load; an error names the file, the field and the
allowed range, and nothing starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from sitl import validate as v
from sitl.autopilot.params import Parameters, default_specs
from sitl.geo import GeoReference
from sitl.dynamics.manipulator import ServoLimits, load_arm
from sitl.runtime.simulation import ArmSetup, CableSetup, DisturbanceSetup, PayloadSetup, SensorSettings
from sitl.sensors.cable_sensors import CableSensorSettings, LoadCellSettings
from sitl.sensors.estimate_error import EstimateErrors
from sitl.sensors.imu import ImuNoise
from sitl.sensors.mocap import MocapSettings
from sitl.vehicle_model import VehicleModel, load_vehicle_model

#: The project's configuration directory (used when a scenario names a model).
CONFIGS_DIR = Path(__file__).resolve().parents[1] / "configs"
DEFAULT_MODEL = "paper000_quad"
GRID_SPACING_M = 2.0
PACE_MODES = ("realtime", "speedup", "lockstep", "unpaced")


@dataclass(frozen=True)
class SimSettings:
    rate_hz: int = 1000
    autopilot_rate_hz: int = 250
    seed: int = 0
    duration_s: float = 0.0  # 0: run until stopped
    preflight_s: float = 1.0  # simulated time until the estimator reports ready

    @property
    def physics_dt_us(self) -> int:
        return 1_000_000 // self.rate_hz

    @property
    def physics_steps_per_tick(self) -> int:
        return self.rate_hz // self.autopilot_rate_hz


@dataclass(frozen=True)
class PaceSettings:
    mode: str = "realtime"
    speedup: float = 1.0
    lockstep_timeout_s: float = 0.5  # wall time a lockstep companion may take to answer
    lockstep_idle: str = "wait"  # no companion in lockstep: "wait" (time frozen) or "run" (at `speedup`)

    @property
    def wall_factor(self) -> float | None:
        """Simulated seconds per wall second, or None when unpaced."""
        if self.mode == "unpaced":
            return None
        return 1.0 if self.mode == "realtime" else self.speedup


@dataclass(frozen=True)
class NetworkSettings:
    bind_host: str = "127.0.0.1"
    remote_host: str = "127.0.0.1"
    onboard_bind_base: int = 14580
    onboard_remote_base: int = 14540
    gcs_bind_base: int = 18570
    gcs_remote_port: int = 14550


@dataclass(frozen=True)
class VehicleEntry:
    model: VehicleModel
    start_ned_m: tuple[float, float, float]
    yaw_deg: float = 0.0
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    name: str
    sim: SimSettings
    pace: PaceSettings
    home: GeoReference
    network: NetworkSettings
    vehicles: tuple[VehicleEntry, ...]
    params: dict[str, float] = field(default_factory=dict)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    mocap: MocapSettings = field(default_factory=MocapSettings)
    payload: PayloadSetup | None = None
    payload_sys_id: int = 0  # its MAVLink system id (0: the first after the vehicles)
    cable_sensor: CableSensorSettings = field(default_factory=CableSensorSettings)
    load_cell: LoadCellSettings = field(default_factory=LoadCellSettings)
    arm: ArmSetup | None = None
    arm_telemetry_rate_hz: float = 50.0
    disturbances: tuple[DisturbanceSetup, ...] = ()

    @property
    def payload_system(self) -> int:
        return self.payload_sys_id or len(self.vehicles) + 1

    def on_ports(self, onboard_bind: int, onboard_remote: int, gcs_bind: int, gcs_remote: int,
                 mocap_bind: int, mocap_remote: int) -> "Scenario":
        """The same scenario on other loopback ports (tests and benchmarks pick free ones)."""
        net = replace(self.network, onboard_bind_base=onboard_bind, onboard_remote_base=onboard_remote,
                      gcs_bind_base=gcs_bind, gcs_remote_port=gcs_remote)
        return replace(self, network=net, mocap=replace(self.mocap, bind_port=mocap_bind, remote_port=mocap_remote))

    def with_vehicle_count(self, n: int) -> "Scenario":
        """The same scenario with n copies of its first vehicle model on a grid."""
        model = self.vehicles[0].model
        return replace(self, vehicles=tuple(VehicleEntry(model, p) for p in grid_positions(n)))


def grid_positions(n: int) -> list[tuple[float, float, float]]:
    """n start points on a square grid, GRID_SPACING_M apart, on the ground."""
    cols = math.ceil(math.sqrt(n))
    return [((i // cols) * GRID_SPACING_M, (i % cols) * GRID_SPACING_M, 0.0) for i in range(n)]


def default_scenario(n_vehicles: int = 1, configs_dir: Path = CONFIGS_DIR) -> Scenario:
    model = load_vehicle_model(configs_dir / "vehicles" / f"{DEFAULT_MODEL}.toml")
    return Scenario(
        name="default",
        sim=SimSettings(),
        pace=PaceSettings(),
        home=GeoReference(47.397742, 8.545594, 488.0),  # PX4 SITL's default home
        network=NetworkSettings(),
        vehicles=tuple(VehicleEntry(model, p) for p in grid_positions(n_vehicles)),
    )


def load_scenario(path: Path) -> Scenario:
    return parse_scenario(v.load_toml(path, "scenario"), str(path), path.parent)


def parse_scenario(table: dict, where: str, base_dir: Path) -> Scenario:
    v.reject_unknown(
        table, {"name", "description", "sim", "pace", "home", "network", "sensors", "mocap", "params", "vehicles",
                "payload", "cables", "companion", "arm", "disturbances"}, where,
    )
    sim = _parse_sim(v.subtable(table, "sim", where), f"{where} [sim]")
    pace = _parse_pace(v.subtable(table, "pace", where), f"{where} [pace]")
    home = _parse_home(v.subtable(table, "home", where), f"{where} [home]")
    network = _parse_network(v.subtable(table, "network", where), f"{where} [network]")
    entries = table.get("vehicles", [])
    if not isinstance(entries, list) or not 1 <= len(entries) <= 250:
        raise v.ConfigError(f"{where}: [[vehicles]] must list 1 .. 250 vehicles")
    vehicles = tuple(_parse_vehicle(e, f"{where} [[vehicles]][{i}]", base_dir) for i, e in enumerate(entries))
    params = _parse_params(v.subtable(table, "params", where), f"{where} [params]", vehicles[0].model)
    for i, ve in enumerate(vehicles):
        _parse_params(ve.params, f"{where} [[vehicles]][{i}].params", ve.model)
    sensors_t = v.subtable(table, "sensors", where)
    v.reject_unknown(sensors_t, {"imu", "estimate", "cable", "load_cell"}, f"{where} [sensors]")
    payload, payload_sys_id = _parse_payload(table, where, vehicles)
    arm, arm_rate = _parse_arm(v.subtable(table, "arm", where), f"{where} [arm]", vehicles, base_dir)
    if arm is not None and payload is not None:
        raise v.ConfigError(f"{where}: an [arm] and a [payload] together are not modelled (one or the other)")
    return Scenario(
        name=v.text(table, "name", where, default=Path(where).stem),
        sim=sim, pace=pace, home=home, network=network, vehicles=vehicles, params=params,
        sensors=_parse_sensors({k: x for k, x in sensors_t.items() if k in ("imu", "estimate")}, f"{where} [sensors]"),
        mocap=_parse_mocap(v.subtable(table, "mocap", where), f"{where} [mocap]"),
        payload=payload,
        payload_sys_id=payload_sys_id,
        cable_sensor=_parse_cable_sensor(v.subtable(sensors_t, "cable", where), f"{where} [sensors.cable]"),
        load_cell=_parse_load_cell(v.subtable(sensors_t, "load_cell", where), f"{where} [sensors.load_cell]"),
        arm=arm,
        arm_telemetry_rate_hz=arm_rate,
        disturbances=_parse_disturbances(table.get("disturbances", []), where, len(vehicles)),
    )


def _parse_sim(t: dict, where: str) -> SimSettings:
    v.reject_unknown(t, {"rate_hz", "autopilot_rate_hz", "seed", "duration_s", "preflight_s"}, where)
    s = SimSettings(
        rate_hz=v.integer(t, "rate_hz", where, 100, 10000, default=1000),
        autopilot_rate_hz=v.integer(t, "autopilot_rate_hz", where, 50, 1000, default=250),
        seed=v.integer(t, "seed", where, 0, 2**63 - 1, default=0),
        duration_s=v.number(t, "duration_s", where, 0.0, 1e7, "s", default=0.0),
        preflight_s=v.number(t, "preflight_s", where, 0.0, 1e6, "s", default=1.0),
    )
    if 1_000_000 % s.rate_hz or s.rate_hz % s.autopilot_rate_hz:
        raise v.ConfigError(
            f"{where}: rate_hz = {s.rate_hz} must divide 1000000 and be a multiple of "
            f"autopilot_rate_hz = {s.autopilot_rate_hz}"
        )
    return s


def _parse_pace(t: dict, where: str) -> PaceSettings:
    v.reject_unknown(t, {"mode", "speedup", "lockstep_timeout_s", "lockstep_idle"}, where)
    return PaceSettings(
        mode=v.text(t, "mode", where, PACE_MODES, default="realtime"),
        speedup=v.number(t, "speedup", where, 0.01, 1000.0, default=1.0),
        lockstep_timeout_s=v.number(t, "lockstep_timeout_s", where, 0.001, 60.0, "s", default=0.5),
        lockstep_idle=v.text(t, "lockstep_idle", where, ("wait", "run"), default="wait"),
    )


def _parse_home(t: dict, where: str) -> GeoReference:
    v.reject_unknown(t, {"lat_deg", "lon_deg", "alt_m"}, where)
    return GeoReference(
        v.number(t, "lat_deg", where, -89.0, 89.0, "deg", default=47.397742),
        v.number(t, "lon_deg", where, -180.0, 180.0, "deg", default=8.545594),
        v.number(t, "alt_m", where, -400.0, 9000.0, "m", default=488.0),
    )


def _parse_network(t: dict, where: str) -> NetworkSettings:
    keys = ("onboard_bind_base", "onboard_remote_base", "gcs_bind_base", "gcs_remote_port")
    v.reject_unknown(t, {"bind_host", "remote_host", *keys}, where)
    d = NetworkSettings()
    ports = {k: v.integer(t, k, where, 1, 65535, default=getattr(d, k)) for k in keys}
    return NetworkSettings(
        bind_host=v.text(t, "bind_host", where, default=d.bind_host),
        remote_host=v.text(t, "remote_host", where, default=d.remote_host),
        **ports,
    )


def _parse_sensors(t: dict, where: str) -> SensorSettings:
    imu_t, est_t = v.subtable(t, "imu", where), v.subtable(t, "estimate", where)
    w_imu, w_est = f"{where[:-1]}.imu]", f"{where[:-1]}.estimate]"
    d = ImuNoise()
    imu_fields = {
        "accel_noise_density": "m/s^2/sqrt(Hz)", "accel_bias_random_walk": "m/s^3/sqrt(Hz)",
        "accel_bias_initial": "m/s^2", "gyro_noise_density": "rad/s/sqrt(Hz)",
        "gyro_bias_random_walk": "rad/s^2/sqrt(Hz)", "gyro_bias_initial": "rad/s",
    }
    v.reject_unknown(imu_t, set(imu_fields), w_imu)
    imu = ImuNoise(**{k: v.number(imu_t, k, w_imu, 0.0, 1.0, unit, default=getattr(d, k)) for k, unit in imu_fields.items()})
    e = EstimateErrors()
    est_fields = {
        "position_sigma_m": (0.0, 10.0, "m"), "position_tau_s": (0.01, 1e4, "s"),
        "velocity_sigma_m_s": (0.0, 10.0, "m/s"), "velocity_tau_s": (0.01, 1e4, "s"),
        "tilt_sigma_deg": (0.0, 10.0, "deg"), "yaw_sigma_deg": (0.0, 30.0, "deg"),
        "attitude_tau_s": (0.01, 1e4, "s"), "gyro_bias_residual_rad_s": (0.0, 0.1, "rad/s"),
        "gyro_bias_tau_s": (0.01, 1e4, "s"),
    }
    v.reject_unknown(est_t, set(est_fields), w_est)
    vals = {}
    for k, (lo, hi, unit) in est_fields.items():
        name = k.replace("_deg", "_rad")
        default = getattr(e, name)
        if unit == "deg":
            vals[name] = math.radians(v.number(est_t, k, w_est, lo, hi, unit, default=math.degrees(default)))
        else:
            vals[name] = v.number(est_t, k, w_est, lo, hi, unit, default=default)
    return SensorSettings(imu, EstimateErrors(**vals))


def _parse_payload(table: dict, where: str, vehicles) -> tuple[PayloadSetup | None, int]:
    t = v.subtable(table, "payload", where)
    entries = table.get("cables", [])
    if not t:
        if entries:
            raise v.ConfigError(f"{where}: [[cables]] given without a [payload]")
        return None, 0
    w = f"{where} [payload]"
    v.reject_unknown(t, {"mass_kg", "start_ned_m", "drag_n_s_m", "baumgarte_alpha", "baumgarte_beta", "sys_id"}, w)
    start = v.vector(t, "start_ned_m", w, 3, -1e5, 1e5, "m")
    if start[2] > 0.0:
        raise v.ConfigError(f"{w}: start_ned_m[2] = {start[2]:g} is below the ground (z down; 0 rests on it)")
    if not isinstance(entries, list) or not entries:
        raise v.ConfigError(f"{where}: a [payload] needs at least one [[cables]]")
    cables = []
    for k, c in enumerate(entries):
        wc = f"{where} [[cables]][{k}]"
        if not isinstance(c, dict):
            raise v.ConfigError(f"{wc}: must be a table")
        v.reject_unknown(c, {"vehicle", "length_m", "attach_offset_frd_m"}, wc)
        cable = CableSetup(
            vehicle=v.integer(c, "vehicle", wc, 0, len(vehicles) - 1),
            length_m=v.number(c, "length_m", wc, 0.05, 100.0, "m"),
            attach_offset_frd_m=v.vector(c, "attach_offset_frd_m", wc, 3, -2.0, 2.0, "m", default=(0.0, 0.0, 0.0)),
        )
        anchor = vehicles[cable.vehicle].start_ned_m
        gap = math.dist(anchor, start)
        if gap > cable.length_m + 1e-9:
            raise v.ConfigError(f"{wc}: the payload starts {gap:.3f} m from vehicle {cable.vehicle}, farther than "
                                f"length_m = {cable.length_m:g}")
        cables.append(cable)
    payload = PayloadSetup(
        mass_kg=v.number(t, "mass_kg", w, 0.001, 1000.0, "kg"),
        start_ned_m=start,
        cables=tuple(cables),
        drag_n_s_m=v.number(t, "drag_n_s_m", w, 0.0, 100.0, "N s/m", default=0.0),
        baumgarte_alpha=v.number(t, "baumgarte_alpha", w, 0.0, 1000.0, "1/s", default=10.0),
        baumgarte_beta=v.number(t, "baumgarte_beta", w, 0.0, 1000.0, "1/s", default=10.0),
    )
    sys_id = v.integer(t, "sys_id", w, 0, 254, default=0)
    if 1 <= sys_id <= len(vehicles):
        raise v.ConfigError(f"{w}: sys_id = {sys_id} is a vehicle's (they are 1 .. {len(vehicles)}); "
                            f"0 (the default) gives {len(vehicles) + 1}")
    return payload, sys_id


def _parse_arm(t: dict, where: str, vehicles, base_dir: Path) -> tuple[ArmSetup | None, float]:
    if not t:
        return None, 50.0
    v.reject_unknown(t, {"model", "vehicle", "landing_gear_m", "initial_joints_rad", "servo_kp_nm_rad",
                         "servo_kd_nm_s_rad", "servo_torque_max_nm", "servo_rate_max_rad_s", "telemetry_rate_hz",
                         "loads"}, where)
    name = v.text(t, "model", where)
    beside = base_dir.parent / "arms" / f"{name}.toml"
    path = beside if beside.exists() else CONFIGS_DIR / "arms" / f"{name}.toml"
    if not path.exists():
        raise v.ConfigError(f"{where}: model = {name!r}: no such arm file {path}")
    try:
        arm = load_arm(path)
    except (KeyError, ValueError) as exc:
        raise v.ConfigError(f"{where}: {path}: {exc}") from None
    n_joints = sum(1 for link in arm.links if link.revolute)
    d = ServoLimits()
    servo = ServoLimits(
        kp_nm_rad=v.number(t, "servo_kp_nm_rad", where, 0.0, 1000.0, "N m/rad", default=d.kp_nm_rad),
        kd_nm_s_rad=v.number(t, "servo_kd_nm_s_rad", where, 0.0, 100.0, "N m s/rad", default=d.kd_nm_s_rad),
        torque_max_nm=v.number(t, "servo_torque_max_nm", where, 0.0, 1000.0, "N m", default=d.torque_max_nm),
        rate_max_rad_s=v.number(t, "servo_rate_max_rad_s", where, 0.01, 100.0, "rad/s", default=d.rate_max_rad_s),
    )
    loads = []
    for k, load in enumerate(t.get("loads", [])):
        wl = f"{where} [[arm.loads]][{k}]"
        v.reject_unknown(load, {"t_s", "mass_kg"}, wl)
        loads.append((int(round(1e6 * v.number(load, "t_s", wl, 0.0, 1e7, "s"))), v.number(load, "mass_kg", wl, 0.0, 100.0, "kg")))
    setup = ArmSetup(
        vehicle=v.integer(t, "vehicle", where, 0, len(vehicles) - 1, default=0),
        arm=arm,
        servo=servo,
        landing_gear_m=v.number(t, "landing_gear_m", where, 0.0, 10.0, "m", default=0.45),
        initial_joints_rad=v.vector(t, "initial_joints_rad", where, n_joints, -math.pi, math.pi, "rad",
                                    default=(0.0,) * n_joints),
        loads=tuple(sorted(loads)),
    )
    return setup, v.number(t, "telemetry_rate_hz", where, 1.0, 1000.0, "Hz", default=50.0)


def _parse_disturbances(entries, where: str, n_vehicles: int) -> tuple[DisturbanceSetup, ...]:
    if not isinstance(entries, list):
        raise v.ConfigError(f"{where}: [[disturbances]] must be a list of tables")
    out = []
    for k, t in enumerate(entries):
        w = f"{where} [[disturbances]][{k}]"
        v.reject_unknown(t, {"vehicle", "t_s", "duration_s", "torque_frd_nm"}, w)
        start = int(round(1e6 * v.number(t, "t_s", w, 0.0, 1e7, "s")))
        duration = v.number(t, "duration_s", w, 0.0, 1e7, "s", default=0.0)
        out.append(DisturbanceSetup(v.integer(t, "vehicle", w, 0, n_vehicles - 1, default=0), start,
                                    start + int(round(1e6 * duration)) if duration > 0 else 0,
                                    v.vector(t, "torque_frd_nm", w, 3, -100.0, 100.0, "N m")))
    return tuple(out)


def _parse_cable_sensor(t: dict, where: str) -> CableSensorSettings:
    v.reject_unknown(t, {"rate_hz", "noise_deg"}, where)
    d = CableSensorSettings()
    return CableSensorSettings(
        rate_hz=v.number(t, "rate_hz", where, 1.0, 1000.0, "Hz", default=d.rate_hz),
        noise_rad=math.radians(v.number(t, "noise_deg", where, 0.0, 30.0, "deg", default=math.degrees(d.noise_rad))),
    )


def _parse_load_cell(t: dict, where: str) -> LoadCellSettings:
    v.reject_unknown(t, {"enabled", "rate_hz", "noise_n"}, where)
    d = LoadCellSettings()
    enabled = v.boolean(t, "enabled", where, d.enabled)
    return LoadCellSettings(
        enabled=enabled,
        rate_hz=v.number(t, "rate_hz", where, 1.0, 1000.0, "Hz", default=d.rate_hz),
        noise_n=v.number(t, "noise_n", where, 0.0, 100.0, "N", default=d.noise_n),
    )


def _parse_mocap(t: dict, where: str) -> MocapSettings:
    d = MocapSettings()
    v.reject_unknown(t, {"enabled", "rate_hz", "position_noise_m", "attitude_noise_deg", "latency_s",
                         "bind_port", "remote_port"}, where)
    enabled = v.boolean(t, "enabled", where, d.enabled)
    return MocapSettings(
        enabled=enabled,
        rate_hz=v.number(t, "rate_hz", where, 1.0, 1000.0, "Hz", default=d.rate_hz),
        position_noise_m=v.number(t, "position_noise_m", where, 0.0, 1.0, "m", default=d.position_noise_m),
        attitude_noise_rad=math.radians(
            v.number(t, "attitude_noise_deg", where, 0.0, 10.0, "deg", default=math.degrees(d.attitude_noise_rad))
        ),
        latency_s=v.number(t, "latency_s", where, 0.0, 1.0, "s", default=d.latency_s),
        bind_port=v.integer(t, "bind_port", where, 1, 65535, default=d.bind_port),
        remote_port=v.integer(t, "remote_port", where, 1, 65535, default=d.remote_port),
    )


def _parse_vehicle(t, where: str, base_dir: Path) -> VehicleEntry:
    if not isinstance(t, dict):
        raise v.ConfigError(f"{where}: must be a table")
    v.reject_unknown(t, {"model", "start_ned_m", "yaw_deg", "params"}, where)
    name = v.text(t, "model", where, default=DEFAULT_MODEL)
    path = (base_dir / name) if name.endswith(".toml") else _model_path(name, base_dir)
    if not path.exists():
        raise v.ConfigError(f"{where}: model = {name!r}: no such vehicle file {path}")
    start = v.vector(t, "start_ned_m", where, 3, -1e5, 1e5, "m", default=(0.0, 0.0, 0.0))
    if start[2] != 0.0:
        raise v.ConfigError(f"{where}: start_ned_m[2] = {start[2]:g}: vehicles start on the ground (z = 0)")
    return VehicleEntry(
        model=load_vehicle_model(path),
        start_ned_m=start,
        yaw_deg=v.number(t, "yaw_deg", where, -180.0, 180.0, "deg", default=0.0),
        params=dict(v.subtable(t, "params", where)),
    )


def _model_path(name: str, base_dir: Path) -> Path:
    beside = base_dir.parent / "vehicles" / f"{name}.toml"
    return beside if beside.exists() else CONFIGS_DIR / "vehicles" / f"{name}.toml"


def _parse_params(t: dict, where: str, model: VehicleModel) -> dict[str, float]:
    """Check names and ranges against a vehicle's parameter table."""
    table = Parameters(default_specs(model, 1))
    out = {}
    for name, value in t.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise v.ConfigError(f"{where}: {name} = {value!r} is not a number")
        spec = table.spec(name)
        if spec is None:
            raise v.ConfigError(f"{where}: unknown parameter {name}")
        refusal = table.set(name, float(value))
        if refusal is not None:
            raise v.ConfigError(f"{where}: {refusal}")
        out[name] = float(value)
    return out


def check_ports(s: Scenario) -> None:
    """Every bound port of every vehicle must be valid and distinct."""
    n, net = len(s.vehicles), s.network
    ports = [net.onboard_bind_base + i for i in range(n)] + [net.gcs_bind_base + i for i in range(n)]
    if s.payload is not None:
        ports.append(net.gcs_bind_base + n)  # the payload's own MAVLink system
    if s.mocap.enabled:
        ports.append(s.mocap.bind_port)
    if max(ports) > 65535 or len(set(ports)) != len(ports):
        raise v.ConfigError(
            f"{s.name}: with {n} vehicles the bound ports {min(ports)} .. {max(ports)} overlap or exceed 65535"
        )
