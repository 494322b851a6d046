"""Scenario files (`configs/scenarios/*.toml`): what the physics process runs.

    [sim]       rate_hz, autopilot_rate_hz, seed, duration_s, preflight_s,
                autopilot = "emulated" | "px4-hil"
    [pace]      mode = "realtime" | "speedup" | "lockstep" | "unpaced", speedup,
                lockstep_timeout_s, lockstep_idle = "wait" | "run"
    [home]      lat_deg, lon_deg, alt_m             (the scenario's NED origin)
    [network]   bind_host, remote_host, onboard_bind_base, onboard_remote_base,
                gcs_bind_base, gcs_remote_port, px4_sim_port_base
    [network.impairment]  seed, and per link and direction (to_companion, from_companion,
                to_gcs, from_gcs, mocap): loss, duplicate, reorder, delay_ms, jitter_ms,
                bandwidth_kbps, queue_ms
    [sensors.imu]       accel/gyro noise density, bias random walk, initial bias
    [sensors.estimate]  the autopilot estimate's error sigmas and correlation times
    [sensors.cable]     rate_hz, noise_deg     (cable direction, per cable)
    [sensors.load_cell] enabled, rate_hz, noise_n
    [sensors.mag], [sensors.baro], [sensors.gnss], [sensors.hil]   what a real PX4 in the loop is sent
    [mocap]     enabled, rate_hz, position_noise_m, attitude_noise_deg, latency_s,
                bind_port, remote_port
    [payload]   mass_kg, start_ned_m, drag_n_s_m, baumgarte_alpha, baumgarte_beta, sys_id
    [[cables]]  vehicle (index), length_m, attach_offset_frd_m
    [arm]       model (configs/arms), vehicle, landing_gear_m, initial_joints_rad, servo_kp_nm_rad,
                servo_kd_nm_s_rad, servo_torque_max_nm, servo_rate_max_rad_s, telemetry_rate_hz
    [[arm.loads]]        t_s, mass_kg       (a grasped mass at the tool from t_s on)
    [[disturbances]]     vehicle, t_s, duration_s (0: to the end), torque_frd_nm
    [wind]      mean_ned_m_s, sigma_horizontal_m_s, sigma_vertical_m_s, length_horizontal_m, length_vertical_m
    [[faults]]  kind = "motor" | "battery" | "mocap" | "gnss", vehicle, t_s, duration_s, motor,
                thrust_fraction, drain_a
    [security]  signing_key_file    (MAVLink 2 signing: the vehicles boot with that key)
    [params]    parameter overrides for every vehicle, e.g. COM_OF_LOSS_T = 0.5
    [[vehicles]] model, start_ned_m, yaw_deg, [vehicles.params]
    [companion] the companion's (validated by its own schema)

Each table is a model here (`ScenarioFile` and the settings it holds: a field's default,
range and unit are declared once; `sitl schema` prints them as JSON Schema). A file is
validated whole on load, then the checks across tables (vehicle indices, files named,
parameters, where the payload starts); an error names the file, the field's path, the
value and the allowed range, and nothing starts.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, model_validator

from sitl.mavlink.impairment import LinkModel
from sitl.mavlink.serial_link import parse_serial_url
from sitl.mavlink.signing import read_key_file

from sitl.autopilot.params import Parameters, ParamType, default_specs, outside_range
from sitl.dynamics.arm import ServoLimits, load_arm, load_cable_driven_arm
from sitl.geo import GeoReference
from sitl.runtime.setup import (AerialArmsSetup, ArmSetup, CableSetup, DisturbanceSetup, FaultSetup, PayloadSetup,
                                RodSetup, SensorSettings, WindSetup)
from sitl.schema import (Bool, ConfigError, Int, Real, Schema, Text, check_against, described, describe, integer,
                         load_scenario_file, real, vec3, vector)
from sitl.sensors.cable_sensors import CableSensorSettings, LoadCellSettings
from sitl.sensors.estimate_error import EstimateErrors
from sitl.sensors.barometer import BaroSettings
from sitl.sensors.gnss import GnssSettings
from sitl.sensors.imu import HilImuSettings, ImuNoise
from sitl.sensors.magnetometer import MagSettings
from sitl.sensors.mocap import MocapSettings
from sitl.vehicle_model import VehicleModel, load_vehicle_model

#: The project's configuration directory (used when a scenario names a model).
CONFIGS_DIR = Path(__file__).resolve().parents[1] / "configs"
DEFAULT_MODEL = "paper000_quad"
GRID_SPACING_M = 2.0
MIN_START_SPACING_M = 0.3  # two vehicles closer than this at the start are inside each other
COMPANION_SCHEMA = CONFIGS_DIR / "schema" / "flightstack.schema.json"
_SERVO = ServoLimits()


class SimSettings(Schema):
    """[sim]"""

    rate_hz: Int = integer(1000, ge=100, le=10000, doc="physics steps per second; divides 1000000")
    autopilot_rate_hz: Int = integer(250, ge=50, le=1000, doc="control periods per second; divides rate_hz")
    seed: Int = integer(0, ge=0, le=2**63 - 1)
    duration_s: Real = real(0.0, ge=0.0, le=1e7, unit="s", doc="simulated time to run (0: until stopped)")
    preflight_s: Real = real(1.0, ge=0.0, le=1e6, unit="s", doc="until the estimator reports ready")
    autopilot: Literal["emulated", "px4-hil"] = described(
        "emulated", doc="emulated: this project's PX4-like autopilots; px4-hil: real PX4 processes on PX4's "
                        "simulator interface (TCP network.px4_sim_port_base + i), docs/px4.md")

    @model_validator(mode="after")
    def _divides(self) -> "SimSettings":
        if 1_000_000 % self.rate_hz or self.rate_hz % self.autopilot_rate_hz:
            raise ValueError(f"rate_hz = {self.rate_hz} must divide 1000000 and be a multiple of "
                             f"autopilot_rate_hz = {self.autopilot_rate_hz}")
        return self

    @property
    def physics_dt_us(self) -> int:
        return 1_000_000 // self.rate_hz

    @property
    def physics_steps_per_tick(self) -> int:
        return self.rate_hz // self.autopilot_rate_hz


class PaceSettings(Schema):
    """[pace]"""

    mode: Literal["realtime", "speedup", "lockstep", "unpaced"] = described("realtime")
    speedup: Real = real(1.0, ge=0.01, le=1000.0, doc="simulated seconds per wall second (speedup, lockstep)")
    lockstep_timeout_s: Real = real(0.5, ge=0.001, le=60.0, unit="s", doc="wall time a lockstep companion may take to answer")
    lockstep_idle: Literal["wait", "run"] = described(
        "wait", doc="lockstep with no companion: time frozen (wait) or at `speedup` (run)")

    @property
    def wall_factor(self) -> float | None:
        """Simulated seconds per wall second, or None when unpaced."""
        if self.mode == "unpaced":
            return None
        return 1.0 if self.mode == "realtime" else self.speedup


class HomeTable(Schema):
    """[home]: the scenario's NED origin (PX4 SITL's default home)."""

    lat_deg: Real = real(47.397742, ge=-89.0, le=89.0, unit="deg")
    lon_deg: Real = real(8.545594, ge=-180.0, le=180.0, unit="deg")
    alt_m: Real = real(488.0, ge=-400.0, le=9000.0, unit="m", doc="above mean sea level")

    @property
    def reference(self) -> GeoReference:
        return GeoReference(self.lat_deg, self.lon_deg, self.alt_m)


Port = Int


class LinkImpairmentTable(Schema):
    """One direction of one link (`sitl.mavlink.impairment`): all zero, a perfect link."""

    loss: Real = real(0.0, ge=0.0, le=1.0, doc="probability that a datagram is lost")
    duplicate: Real = real(0.0, ge=0.0, le=1.0, doc="probability that a datagram arrives twice")
    reorder: Real = real(0.0, ge=0.0, le=1.0, doc="probability that a datagram skips the delay (overtakes the ones "
                                                  "before it, as netem's reorder)")
    delay_ms: Real = real(0.0, ge=0.0, le=10000.0, unit="ms", doc="every datagram's delay, on simulated time")
    jitter_ms: Real = real(0.0, ge=0.0, le=10000.0, unit="ms", doc="added to the delay, uniform in [0, jitter_ms]")
    bandwidth_kbps: Real = real(0.0, ge=0.0, le=1.0e7, unit="kbit/s", doc="0: unlimited; else each datagram's bytes "
                                                                          "take their time, queued behind the ones before")
    queue_ms: Real = real(1000.0, ge=0.0, le=60000.0, unit="ms", doc="a datagram that would wait longer than this "
                                                                     "for the bandwidth is dropped")
    vehicles: tuple[Int, ...] = described((), doc="the vehicles (indices) whose links this applies to; empty: all "
                                                  "(the mocap stream and the payload's link are no vehicle's)")

    def model(self, vehicle: int | None = None) -> LinkModel:
        """The model of a vehicle's link (a perfect one if this table names other vehicles), or
        of a link that is no vehicle's (vehicle None: the mocap stream, the payload's)."""
        if self.vehicles and vehicle is not None and vehicle not in self.vehicles:
            return LinkModel()
        return LinkModel(**self.model_dump(exclude={"vehicles"}))


class ImpairmentSettings(Schema):
    """[network.impairment]: what the network does to each direction of each link, seeded and on
    simulated time (deterministic in lockstep). to_companion is applied by the companion as it
    receives (its vehicle links), the others by the SITL (docs/faults.md, "Link impairment")."""

    seed: Int | None = integer(None, ge=0, le=2**63 - 1, doc="the links' random draws (default: [sim] seed)")
    to_companion: LinkImpairmentTable = described(LinkImpairmentTable(), doc="the vehicles' telemetry to the companion")
    from_companion: LinkImpairmentTable = described(LinkImpairmentTable(), doc="the companion's commands and setpoints")
    to_gcs: LinkImpairmentTable = described(LinkImpairmentTable(), doc="the vehicles' GCS links, outbound")
    from_gcs: LinkImpairmentTable = described(LinkImpairmentTable(), doc="the GCS links, inbound")
    mocap: LinkImpairmentTable = described(LinkImpairmentTable(), doc="the motion-capture stream")


class NetworkSettings(Schema):
    """[network]: PX4's multi-instance ports; vehicle i binds BASE + i."""

    bind_host: Text = described("127.0.0.1")
    remote_host: Text = described("127.0.0.1")
    onboard_bind_base: Port = integer(14580, ge=1, le=65535)
    onboard_remote_base: Port = integer(14540, ge=1, le=65535)
    gcs_bind_base: Port = integer(18570, ge=1, le=65535)
    gcs_remote_port: Port = integer(14550, ge=1, le=65535)
    px4_sim_port_base: Port = integer(4560, ge=1, le=65535, doc="sim.autopilot = px4-hil: vehicle i's PX4 connects "
                                                             "to TCP PORT + i (PX4 instance i: 4560 + i)")
    onboard_serial: tuple[Text, ...] = described(
        (), doc="serial URLs (serial:///dev/ttyUSB0:921600) for the onboard links of vehicles 0, 1, ... instead of "
                "their UDP ports")
    impairment: ImpairmentSettings = ImpairmentSettings()

    @model_validator(mode="after")
    def _serial_urls(self) -> "NetworkSettings":
        for url in self.onboard_serial:
            parse_serial_url(url)  # a ValueError names the URL and the form it must take
        return self


class SensorsTable(Schema):
    """[sensors]"""

    imu: ImuNoise = ImuNoise()
    estimate: EstimateErrors = EstimateErrors()
    cable: CableSensorSettings = CableSensorSettings()
    load_cell: LoadCellSettings = LoadCellSettings()
    mag: MagSettings = MagSettings()
    baro: BaroSettings = BaroSettings()
    gnss: GnssSettings = GnssSettings()
    hil: HilImuSettings = HilImuSettings()


class VehicleTable(Schema):
    """[[vehicles]]: one vehicle; its sysid is its place in the list plus one."""

    model: Text = described(DEFAULT_MODEL, doc="configs/vehicles/<model>.toml, or a .toml path beside the scenario")
    start_ned_m: vec3(-1e5, 1e5) = described((0.0, 0.0, 0.0), unit="m", doc="on the ground: z = 0")
    yaw_deg: Real = real(0.0, ge=-180.0, le=180.0, unit="deg")
    params: dict[str, Real] = described({}, doc="parameter overrides for this vehicle")


class PayloadTable(Schema):
    """[payload]: a point mass on [[cables]] (paper 000 §3.1); it starts at rest."""

    mass_kg: Real = real(ge=0.001, le=1000.0, unit="kg")
    start_ned_m: vec3(-1e5, 1e5) = described(unit="m", doc="z = 0 rests on the ground")
    drag_n_s_m: Real = real(PayloadSetup.drag_n_s_m, ge=0.0, le=100.0, unit="N s/m")
    baumgarte_alpha: Real = real(PayloadSetup.baumgarte_alpha, ge=0.0, le=1000.0, unit="1/s",
                                 doc="paper 000 eq. 26 (not given in the paper)")
    baumgarte_beta: Real = real(PayloadSetup.baumgarte_beta, ge=0.0, le=1000.0, unit="1/s")
    sys_id: Int = integer(0, ge=0, le=254, doc="its MAVLink system id (0: the first after the vehicles)")


class CableTable(Schema):
    """[[cables]]"""

    vehicle: Int = integer(ge=0, le=249, doc="index of the vehicle it hangs from")
    length_m: Real = real(ge=0.05, le=100.0, unit="m")
    attach_offset_frd_m: vec3(-2.0, 2.0) = described((0.0, 0.0, 0.0), unit="m", doc="from the vehicle's CoM")


class LoadTable(Schema):
    """[[arm.loads]]: a grasped mass at the tool from t_s on."""

    t_s: Real = real(ge=0.0, le=1e7, unit="s")
    mass_kg: Real = real(ge=0.0, le=100.0, unit="kg")


class ArmTable(Schema):
    """[arm]: an arm on one vehicle (paper 003)."""

    model: Text = described(doc="configs/arms/<model>.toml")
    vehicle: Int = integer(0, ge=0, le=249)
    landing_gear_m: Real = real(ArmSetup.landing_gear_m, ge=0.0, le=10.0, unit="m",
                                doc="the platform's origin above the ground when it rests")
    initial_joints_rad: vector(-math.pi, math.pi) | None = described(None, unit="rad", doc="default: all 0")
    servo_kp_nm_rad: Real = real(_SERVO.kp_nm_rad, ge=0.0, le=1000.0, unit="N m/rad")
    servo_kd_nm_s_rad: Real = real(_SERVO.kd_nm_s_rad, ge=0.0, le=100.0, unit="N m s/rad")
    servo_torque_max_nm: Real = real(_SERVO.torque_max_nm, ge=0.0, le=1000.0, unit="N m")
    servo_rate_max_rad_s: Real = real(_SERVO.rate_max_rad_s, ge=0.01, le=100.0, unit="rad/s")
    telemetry_rate_hz: Real = real(50.0, ge=1.0, le=1000.0, unit="Hz", doc="ACTUATOR_OUTPUT_STATUS")
    loads: tuple[LoadTable, ...] = ()


class CableArmsTable(Schema):
    """[arms]: a cable-driven arm on every vehicle (paper 002), the physics on MuJoCo."""

    model: Text = described(doc="configs/arms/<model>.toml, with its [drive] table")
    landing_gear_m: Real = real(AerialArmsSetup.landing_gear_m, ge=0.05, le=10.0, unit="m",
                                doc="the platforms' origin above the ground when they rest")
    initial_joints_rad: vector(-math.pi, math.pi) | None = described(None, unit="rad", doc="default: all 0")
    flexible: Bool = described(True, doc="the cables' flexibility (false: the rigid arm)")
    platform_com_frd_m: vec3(-1.0, 1.0) = described((0.0, 0.0, 0.0), unit="m",
                                                    doc="the platform's own centre of mass (where its battery balances the arm)")
    telemetry_rate_hz: Real = real(250.0, ge=1.0, le=1000.0, unit="Hz",
                                   doc="ACTUATOR_OUTPUT_STATUS, DEBUG_FLOAT_ARRAY JOINTS and WRIST_FT on the onboard link (GCS: 50 Hz)")


class RodTable(Schema):
    """[rod]: the rod the arms grip (paper 002 §3.2), resting on a stand where it starts."""

    mass_kg: Real = real(ge=0.01, le=100.0, unit="kg")
    length_m: Real = real(ge=0.05, le=10.0, unit="m", doc="along the world's x (north)")
    width_m: Real = real(0.03, ge=0.005, le=1.0, unit="m", doc="its square section's side")
    start_ned_m: vec3(-1e4, 1e4) = described(unit="m", doc="its centre")
    friction: Real = real(0.6, ge=0.01, le=5.0, doc="Coulomb's mu (MuJoCo takes the larger of the rod's and the pad's)")
    stand: Bool = described(True, doc="a column from the ground to its underside")


class DisturbanceTable(Schema):
    """[[disturbances]]: an external torque on a vehicle's body (paper 003 §5.3)."""

    vehicle: Int = integer(0, ge=0, le=249)
    t_s: Real = real(ge=0.0, le=1e7, unit="s")
    duration_s: Real = real(0.0, ge=0.0, le=1e7, unit="s", doc="0: to the end")
    torque_frd_nm: vec3(-100.0, 100.0) = described(unit="N m")


class WindTable(Schema):
    """[wind]: a mean wind and Dryden gusts (`sitl.environment.DrydenGusts`), on the vehicles'
    drag (their model's linear_drag_n_s_m, on the air-relative velocity) and the payload's."""

    mean_ned_m_s: vec3(-30.0, 30.0) = described((0.0, 0.0, 0.0), unit="m/s", doc="where the air goes, NED")
    sigma_horizontal_m_s: Real = real(0.0, ge=0.0, le=10.0, unit="m/s", doc="the gusts' standard deviation along "
                                                                           "and across the mean wind (0: none)")
    sigma_vertical_m_s: Real = real(0.0, ge=0.0, le=10.0, unit="m/s", doc="... vertical (MIL-F-8785C near the "
                                                                         "ground: about half the horizontal)")
    length_horizontal_m: Real = real(23.0, ge=0.1, le=1000.0, unit="m", doc="Dryden's L_u = L_v (MIL-F-8785C at 3 m: 23 m)")
    length_vertical_m: Real = real(3.0, ge=0.1, le=1000.0, unit="m", doc="Dryden's L_w (the height: 3 m)")


class FaultTable(Schema):
    """[[faults]]: a scheduled fault (docs/faults.md, "Vehicle faults")."""

    kind: Literal["motor", "battery", "mocap", "gnss"] = described(
        doc="motor: a rotor gives thrust_fraction of its thrust; battery: drain_a more current; mocap: the "
            "motion-capture stream stops; gnss: the vehicle's receiver loses its fix")
    vehicle: Int = integer(0, ge=-1, le=249, doc="its index (mocap: -1 for every body)")
    t_s: Real = real(ge=0.0, le=1e7, unit="s")
    duration_s: Real = real(0.0, ge=0.0, le=1e7, unit="s", doc="0: to the end")
    motor: Int = integer(0, ge=0, le=7, doc="motor: which (PX4's order)")
    thrust_fraction: Real = real(0.0, ge=0.0, le=1.0, doc="motor: what is left of its thrust (0: it stops)")
    drain_a: Real = real(0.0, ge=0.0, le=1000.0, unit="A", doc="battery: the extra current")


class SecurityTable(Schema):
    """[security]: MAVLink 2 message signing (docs/faults.md, "Signing")."""

    signing_key_file: Text | None = described(
        None, doc="a key file (PX4's mavlink-signing-key.bin: 32-byte key, then a little-endian uint64 timestamp), "
                  "relative to the scenario, kept outside it: the vehicles boot with it (sign everything, refuse what is "
                  "not signed with it) and the companion flies with it. Without it a vehicle has no key until "
                  "SETUP_SIGNING on its onboard link gives it one")


class ScenarioFile(Schema):
    """A scenario file, as written."""

    name: Text | None = described(None, doc="default: the file's name")
    description: Text = described("")
    sim: SimSettings = SimSettings()
    pace: PaceSettings = PaceSettings()
    home: HomeTable = HomeTable()
    network: NetworkSettings = NetworkSettings()
    sensors: SensorsTable = SensorsTable()
    mocap: MocapSettings = MocapSettings()
    params: dict[str, Real] = described({}, doc="parameter overrides for every vehicle")
    vehicles: list[VehicleTable] = Field(min_length=1, max_length=250, description="1 .. 250 vehicles",
                                         json_schema_extra={"uniqueItems": True})
    payload: PayloadTable | None = None
    cables: tuple[CableTable, ...] = ()
    arm: ArmTable | None = None
    arms: CableArmsTable | None = None
    rod: RodTable | None = None
    disturbances: tuple[DisturbanceTable, ...] = ()
    wind: WindTable = WindTable()
    faults: tuple[FaultTable, ...] = ()
    security: SecurityTable = SecurityTable()
    companion: dict[str, Any] = described({}, doc="the companion's table: configs/schema/flightstack.schema.json")
    model_errors: tuple[Text, ...] = described(
        (), doc="companion.mission fields meant to differ from the world (a model-error study), e.g. payload_mass_kg")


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
    aerial_arms: AerialArmsSetup | None = None  # [arms] and [rod]
    arms_telemetry_rate_hz: float = 250.0
    disturbances: tuple[DisturbanceSetup, ...] = ()
    wind: WindSetup | None = None  # [wind], None when still
    faults: tuple[FaultSetup, ...] = ()
    signing_key_file: Path | None = None  # [security]: read by the fleet (the key itself is never in the manifest)

    @property
    def payload_system(self) -> int:
        return self.payload_sys_id or len(self.vehicles) + 1

    def on_ports(self, onboard_bind: int, onboard_remote: int, gcs_bind: int, gcs_remote: int,
                 mocap_bind: int, mocap_remote: int) -> "Scenario":
        """The same scenario on other loopback ports (tests and benchmarks pick free ones)."""
        net = self.network.model_copy(update=dict(onboard_bind_base=onboard_bind, onboard_remote_base=onboard_remote,
                                                  gcs_bind_base=gcs_bind, gcs_remote_port=gcs_remote))
        mocap = self.mocap.model_copy(update=dict(bind_port=mocap_bind, remote_port=mocap_remote))
        return replace(self, network=net, mocap=mocap)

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
        home=HomeTable().reference,
        network=NetworkSettings(),
        vehicles=tuple(VehicleEntry(model, p) for p in grid_positions(n_vehicles)),
    )


def schema() -> dict:
    """JSON Schema of a scenario file's world (`sitl schema`; configs/schema/sitl.schema.json)."""
    return ScenarioFile.model_json_schema()


def load_scenario(path: Path) -> Scenario:
    """A scenario file, overlays resolved, validated whole: the world by its models here, the
    companion's table against the schema the companion publishes (configs/schema/)."""
    return parse_scenario(load_scenario_file(path), str(path), path.parent)


def parse_scenario(table: dict, where: str, base_dir: Path) -> Scenario:
    try:
        f = ScenarioFile.model_validate(table)
    except ValidationError as exc:
        raise ConfigError(describe(exc, schema(), where)) from None
    check_against(f.companion, json.loads(COMPANION_SCHEMA.read_text()), where, ("companion",))
    vehicles = tuple(_vehicle(t, f"{where}: vehicles[{i}]", base_dir) for i, t in enumerate(f.vehicles))
    for i, ve in enumerate(vehicles):
        for j in range(i):
            if math.dist(ve.start_ned_m, vehicles[j].start_ned_m) < MIN_START_SPACING_M:
                raise ConfigError(f"{where}: vehicles[{i}].start_ned_m = {list(ve.start_ned_m)}: within "
                                  f"{MIN_START_SPACING_M:g} m of vehicles[{j}]'s (a duplicate vehicle?)")
    _check_params(f.params, f"{where}: params", vehicles[0].model)
    for i, ve in enumerate(vehicles):
        _check_params(ve.params, f"{where}: vehicles[{i}].params", ve.model)
    payload = _payload(f, where, vehicles)
    arm = _arm(f.arm, where, len(vehicles), base_dir) if f.arm is not None else None
    if arm is not None and f.sim.autopilot == "px4-hil":
        raise ConfigError(f"{where}: arm, sim.autopilot = \"px4-hil\": the arm's joints are commanded through this "
                          "project's autopilot (MAVLink to the SITL), which PX4 in the loop replaces")
    if arm is not None and payload is not None:
        raise ConfigError(f"{where}: arm, payload: an [arm] and a [payload] together are not modelled (one or the other)")
    aerial_arms = _aerial_arms(f, where, base_dir)
    for k, d in enumerate(f.disturbances):
        _index(d.vehicle, len(vehicles), f"{where}: disturbances[{k}].vehicle")
    faults = tuple(_fault(t, f"{where}: faults[{k}]", len(vehicles)) for k, t in enumerate(f.faults))
    wind = _wind(f.wind)
    if (wind is not None or any(x.kind == "motor" for x in faults)) and (arm is not None or aerial_arms is not None):
        raise ConfigError(f"{where}: wind, faults: not modelled with an [arm] or [arms] (their physics has no "
                          "wind or rotor faults)")
    _check_companion_model(f, vehicles, where)
    return Scenario(
        name=f.name if f.name is not None else Path(where).stem,
        sim=f.sim, pace=f.pace, home=f.home.reference, network=f.network, vehicles=vehicles, params=dict(f.params),
        sensors=SensorSettings(f.sensors.imu, f.sensors.estimate, f.sensors.mag, f.sensors.baro, f.sensors.gnss,
                               f.sensors.hil),
        mocap=f.mocap,
        payload=payload,
        payload_sys_id=f.payload.sys_id if f.payload is not None else 0,
        cable_sensor=f.sensors.cable,
        load_cell=f.sensors.load_cell,
        arm=arm,
        arm_telemetry_rate_hz=f.arm.telemetry_rate_hz if f.arm is not None else ArmTable.model_fields[
            "telemetry_rate_hz"].default,
        aerial_arms=aerial_arms,
        arms_telemetry_rate_hz=f.arms.telemetry_rate_hz if f.arms is not None else 250.0,
        disturbances=tuple(_disturbance(d) for d in f.disturbances),
        signing_key_file=_signing_key_file(f.security, where, base_dir),
        wind=wind,
        faults=faults,
    )


def _wind(t: WindTable) -> WindSetup | None:
    if not any(t.mean_ned_m_s) and not (t.sigma_horizontal_m_s or t.sigma_vertical_m_s):
        return None  # still air
    return WindSetup(tuple(t.mean_ned_m_s), t.sigma_horizontal_m_s, t.sigma_vertical_m_s, t.length_horizontal_m,
                     t.length_vertical_m)


def _fault(t: FaultTable, where: str, n_vehicles: int) -> FaultSetup:
    if not (t.kind == "mocap" and t.vehicle == -1):
        _index(t.vehicle, n_vehicles, f"{where}.vehicle")
    if t.kind == "motor" and t.motor > 3:
        raise ConfigError(f"{where}.motor = {t.motor}: out of range (allowed 0 .. 3: a quadrotor's)")
    start = int(round(1e6 * t.t_s))
    return FaultSetup(t.kind, t.vehicle, start, start + int(round(1e6 * t.duration_s)) if t.duration_s > 0 else 0,
                      t.motor, t.thrust_fraction, t.drain_a)


def _signing_key_file(t: SecurityTable, where: str, base_dir: Path) -> Path | None:
    """[security] signing_key_file resolved beside the scenario and read once now: a missing or
    malformed key stops the run before anything starts."""
    if t.signing_key_file is None:
        return None
    path = (base_dir / Path(t.signing_key_file).expanduser()).resolve()
    try:
        read_key_file(path)
    except ValueError as exc:
        raise ConfigError(f"{where}: security.signing_key_file = {t.signing_key_file!r}: {exc}") from None
    return path


#: the world's table of the arm a mission flies, by mission kind (the rest: [arm], paper 003's)
ARM_TABLES = {"dual_arm": "arms"}


def _check_companion_model(f: ScenarioFile, vehicles: tuple[VehicleEntry, ...], where: str) -> None:
    """What the companion's mission assumes of the world (its payload's mass, its cables'
    lengths, the vehicles' mass and thrust, the arm) must be the world's, unless the scenario
    lists the field in model_errors. The companion's defaults are read from its schema."""
    mission = f.companion.get("mission", {})
    kind = mission.get("kind", "square")
    defaults = next((d["properties"] for d in json.loads(COMPANION_SCHEMA.read_text())["$defs"].values()
                     if d.get("properties", {}).get("kind", {}).get("const") == kind), {})

    def assumed(name: str):
        return mission.get(name, defaults.get(name, {}).get("default"))

    pairs = []  # (the mission's field, its value, the world's field, its value)
    if f.payload is not None and assumed("payload_mass_kg") is not None:
        pairs.append(("payload_mass_kg", assumed("payload_mass_kg"), "payload.mass_kg", f.payload.mass_kg))
    cable_of = {c.vehicle: (k, c) for k, c in reversed(list(enumerate(f.cables)))}  # the first on each vehicle
    for i, length in enumerate(assumed("cable_lengths_m") or ()):
        if i in cable_of:
            pairs.append((f"cable_lengths_m[{i}]", length, f"cables[{cable_of[i][0]}].length_m", cable_of[i][1].length_m))
    if assumed("cable_length_m") is not None and 0 in cable_of:
        pairs.append(("cable_length_m", assumed("cable_length_m"), f"cables[{cable_of[0][0]}].length_m",
                      cable_of[0][1].length_m))
    if kind == "transport":
        for i, ve in enumerate(vehicles):
            pairs.append(("vehicle_mass_kg", assumed("vehicle_mass_kg"), f"vehicles[{i}].model.mass_kg", ve.model.mass_kg))
            pairs.append(("thrust_max_n", assumed("thrust_max_n"), f"vehicles[{i}].model (thrust at full speed)",
                          ve.model.max_thrust_n))
    if assumed("arm_model") is not None:  # a mission that flies an arm: the world must have it
        table = ARM_TABLES.get(kind, "arm")
        world_arm = getattr(f, table)
        if world_arm is None:
            raise ConfigError(f'{where}: companion.mission.kind = "{kind}": the scenario needs [{table}] (the arm '
                              f"{assumed('arm_model')!r} the mission flies)")
        pairs.append(("arm_model", assumed("arm_model"), f"{table}.model", world_arm.model))
    for name, model, world_name, world in pairs:
        if name.split("[")[0] in f.model_errors:
            continue
        same = model == world if isinstance(world, str) else math.isclose(model, world, rel_tol=1e-3)
        if not same:
            raise ConfigError(f"{where}: companion.mission.{name} = {model!r} but {world_name} = {world!r}: the "
                              f"companion's model is not the world (list {name.split('[')[0]!r} in model_errors "
                              "if the difference is meant)")


def _disturbance(d: DisturbanceTable) -> DisturbanceSetup:
    start = int(round(1e6 * d.t_s))
    return DisturbanceSetup(d.vehicle, start, start + int(round(1e6 * d.duration_s)) if d.duration_s > 0 else 0,
                            d.torque_frd_nm)


def _index(i: int, n: int, where: str) -> None:
    if not 0 <= i < n:
        raise ConfigError(f"{where} = {i}: out of range (allowed 0 .. {n - 1}: an index into [[vehicles]])")


def _vehicle(t: VehicleTable, where: str, base_dir: Path) -> VehicleEntry:
    path = (base_dir / t.model) if t.model.endswith(".toml") else _model_path(t.model, base_dir)
    if not path.exists():
        raise ConfigError(f"{where}.model = {t.model!r}: no such vehicle file {path}")
    if t.start_ned_m[2] != 0.0:
        raise ConfigError(f"{where}.start_ned_m[2] = {t.start_ned_m[2]:g}: vehicles start on the ground (z = 0)")
    return VehicleEntry(load_vehicle_model(path), t.start_ned_m, t.yaw_deg, dict(t.params))


def _model_path(name: str, base_dir: Path) -> Path:
    beside = base_dir.parent / "vehicles" / f"{name}.toml"
    return beside if beside.exists() else CONFIGS_DIR / "vehicles" / f"{name}.toml"


def _check_params(values: dict[str, float], where: str, model: VehicleModel) -> None:
    """Names and ranges against a vehicle's parameter table."""
    table = Parameters(default_specs(model, 1))
    for name, value in values.items():
        if table.spec(name) is None:
            raise ConfigError(f"{where}.{name} = {value!r}: unknown parameter")
        spec = table.spec(name)
        refusal = table.set(name, float(value))
        if refusal is None and outside_range(spec, float(value)) is not None:  # a file keeps to the range
            refusal = "out of range"
        if refusal is not None:
            kind = "an integer" if spec.kind == ParamType.INT32 else "a number"
            unit = f" {spec.unit}" if spec.unit else ""
            raise ConfigError(f"{where}.{name} = {value!r}: {refusal.split(': ')[-1] if ': ' in refusal else 'out of range'}"
                              f" ({kind}, allowed {spec.lo:g} .. {spec.hi:g}{unit})")


def _payload(f: ScenarioFile, where: str, vehicles: tuple[VehicleEntry, ...]) -> PayloadSetup | None:
    t = f.payload
    if t is None:
        if f.cables:
            raise ConfigError(f"{where}: cables: [[cables]] given without a [payload]")
        return None
    if t.start_ned_m[2] > 0.0:
        raise ConfigError(f"{where}: payload.start_ned_m[2] = {t.start_ned_m[2]:g}: below the ground "
                          "(z down; 0 rests on it)")
    if not f.cables:
        raise ConfigError(f"{where}: cables: a [payload] needs at least one [[cables]]")
    for k, c in enumerate(f.cables):
        _index(c.vehicle, len(vehicles), f"{where}: cables[{k}].vehicle")
        gap = math.dist(vehicles[c.vehicle].start_ned_m, t.start_ned_m)
        if gap > c.length_m + 1e-9:
            raise ConfigError(f"{where}: cables[{k}].length_m = {c.length_m:g}: the payload starts {gap:.3f} m from "
                              f"vehicle {c.vehicle}, farther than the cable reaches")
    if 1 <= t.sys_id <= len(vehicles):
        raise ConfigError(f"{where}: payload.sys_id = {t.sys_id}: a vehicle's (they are 1 .. {len(vehicles)}); "
                          f"0 (the default) gives {len(vehicles) + 1}")
    return PayloadSetup(t.mass_kg, t.start_ned_m, tuple(CableSetup(c.vehicle, c.length_m, c.attach_offset_frd_m)
                                                        for c in f.cables),
                        t.drag_n_s_m, t.baumgarte_alpha, t.baumgarte_beta)


def _arm_file(model: str, base_dir: Path, where: str) -> Path:
    """configs/arms/<model>.toml beside the scenario's folder, else the project's; it must exist."""
    beside = base_dir.parent / "arms" / f"{model}.toml"
    path = beside if beside.exists() else CONFIGS_DIR / "arms" / f"{model}.toml"
    if not path.exists():
        raise ConfigError(f"{where} = {model!r}: no such arm file {path}")
    return path


def _arm(t: ArmTable, where: str, n_vehicles: int, base_dir: Path) -> ArmSetup:
    _index(t.vehicle, n_vehicles, f"{where}: arm.vehicle")
    path = _arm_file(t.model, base_dir, f"{where}: arm.model")
    try:
        arm = load_arm(path)
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"{where}: arm.model: {path}: {exc}") from None
    n_joints = sum(1 for link in arm.links if link.revolute)
    joints = t.initial_joints_rad if t.initial_joints_rad is not None else (0.0,) * n_joints
    if len(joints) != n_joints:
        raise ConfigError(f"{where}: arm.initial_joints_rad = {list(joints)}: must list {n_joints} angles "
                          f"(one per joint of {t.model})")
    servo = ServoLimits(t.servo_kp_nm_rad, t.servo_kd_nm_s_rad, t.servo_torque_max_nm, t.servo_rate_max_rad_s)
    loads = tuple(sorted((int(round(1e6 * x.t_s)), x.mass_kg) for x in t.loads))
    return ArmSetup(t.vehicle, arm, servo, t.landing_gear_m, tuple(joints), loads)


def _aerial_arms(f: ScenarioFile, where: str, base_dir: Path) -> AerialArmsSetup | None:
    """[arms] (and [rod]): paper 002's cable-driven arms, one on every vehicle."""
    if f.arms is None:
        if f.rod is not None:
            raise ConfigError(f"{where}: rod: a rod needs [arms] to hold it")
        return None
    for other, present in (("arm", f.arm is not None), ("payload", f.payload is not None),
                           ('sim.autopilot = "px4-hil"', f.sim.autopilot == "px4-hil")):
        if present:
            raise ConfigError(f"{where}: arms, {other}: [arms] (MuJoCo's scene) and {other} together are not modelled")
    t = f.arms
    path = _arm_file(t.model, base_dir, f"{where}: arms.model")
    try:
        arm = load_cable_driven_arm(path)
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"{where}: arms.model: {exc}") from None
    joints = t.initial_joints_rad if t.initial_joints_rad is not None else (0.0,) * arm.n_joints
    if len(joints) != arm.n_joints:
        raise ConfigError(f"{where}: arms.initial_joints_rad = {list(joints)}: must list {arm.n_joints} angles "
                          f"(one per joint of {t.model})")
    rod = None
    if f.rod is not None:
        r = f.rod
        if r.start_ned_m[2] + r.width_m / 2 > 0.0:
            raise ConfigError(f"{where}: rod.start_ned_m = {list(r.start_ned_m)}: the rod would be under the ground")
        rod = RodSetup(r.mass_kg, r.length_m, r.width_m, tuple(r.start_ned_m), r.friction, r.stand)
    return AerialArmsSetup(arm, tuple(joints), t.landing_gear_m, rod, t.flexible, platform_com_frd_m=tuple(t.platform_com_frd_m))


def check_ports(s: Scenario) -> None:
    """Every bound port of every vehicle must be valid and distinct."""
    n, net = len(s.vehicles), s.network
    ports = [net.onboard_bind_base + i for i in range(n)] + [net.gcs_bind_base + i for i in range(n)]
    if s.payload is not None:
        ports.append(net.gcs_bind_base + n)  # the payload's own MAVLink system
    if s.mocap.enabled:
        ports.append(s.mocap.bind_port)
    if max(ports) > 65535 or len(set(ports)) != len(ports):
        raise ConfigError(
            f"{s.name}: with {n} vehicles the bound ports {min(ports)} .. {max(ports)} overlap or exceed 65535"
        )
