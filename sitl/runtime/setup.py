"""What a simulation is built from: each vehicle, the payload on its cables, the arm, the
disturbances, the sensors' noise. Plain data (the scenario's loader fills them), read without
the physics kernels."""

from __future__ import annotations

from dataclasses import dataclass, field

from sitl.dynamics.arm import Arm, CableDrivenArm, ServoLimits
from sitl.sensors.estimate_error import EstimateErrors
from sitl.sensors.barometer import BaroSettings
from sitl.sensors.gnss import GnssSettings
from sitl.sensors.imu import HilImuSettings, ImuNoise
from sitl.sensors.magnetometer import MagSettings
from sitl.vehicle_model import VehicleModel


@dataclass(frozen=True)
class VehicleSetup:
    model: VehicleModel
    start_ned_m: tuple[float, float, float]  # world NED, on the ground (z = 0)
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class CableSetup:
    vehicle: int  # index of the vehicle it hangs from
    length_m: float
    attach_offset_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # from the vehicle's CoM


@dataclass(frozen=True)
class PayloadSetup:
    """A point-mass payload on cables (paper 000 §3.1); it starts at rest."""

    mass_kg: float
    start_ned_m: tuple[float, float, float]  # world NED; z = 0 rests on the ground
    cables: tuple[CableSetup, ...]
    drag_n_s_m: float = 0.0
    baumgarte_alpha: float = 10.0  # [1/s], paper 000 eq. 26 (not given in the paper)
    baumgarte_beta: float = 10.0  # [1/s]


@dataclass(frozen=True)
class ArmSetup:
    """An arm on one vehicle (paper 003): that vehicle's physics is the floating-base multibody
    of `sitl.dynamics.manipulator` instead of the quadrotor kernel."""

    vehicle: int
    arm: Arm
    servo: ServoLimits = field(default_factory=ServoLimits)
    landing_gear_m: float = 0.45  # the platform's origin above the ground when it rests
    initial_joints_rad: tuple[float, ...] = ()
    loads: tuple[tuple[int, float], ...] = ()  # (t_us, grasped mass [kg] from then on)


@dataclass(frozen=True)
class RodSetup:
    """The rod (paper 002 §3.2's "light long rod"), resting on a stand until it is gripped."""

    mass_kg: float
    length_m: float
    width_m: float
    start_ned_m: tuple[float, float, float]  # its centre; along the world x (north)
    friction: float = 0.6
    stand: bool = True  # a column from the ground to its underside, under its centre
    stand_half_width_m: float = 0.08


@dataclass(frozen=True)
class AerialArmsSetup:
    """Every vehicle carries one arm of this model; optionally the rod."""

    arm: CableDrivenArm
    initial_joints_rad: tuple[float, ...]
    landing_gear_m: float = 0.40  # the platform's origin above the ground when it rests
    rod: RodSetup | None = None
    flexible: bool = True
    platform_com_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the platform's own (its battery's place)
    integrator: str = "implicitfast"  # MuJoCo's; "RK4" conserves energy (the tests' check)
    fixed_base: bool = False  # the platforms welded where they start (an arm on a bench: the tests')


@dataclass(frozen=True)
class DisturbanceSetup:
    """An external torque on a vehicle's body (paper 003 §5.3), from start_us to end_us."""

    vehicle: int
    start_us: int
    end_us: int  # 0: to the end
    torque_frd_nm: tuple[float, float, float]


@dataclass(frozen=True)
class FaultSetup:
    """A scheduled fault ([[faults]], docs/faults.md "Vehicle faults"), from start_us to end_us
    (0: to the end). kind "motor": that rotor gives only thrust_fraction of its thrust (it
    turns at sqrt(thrust_fraction) of its command); "battery": drain_a more current drawn;
    "mocap": the motion-capture stream stops (vehicle -1: every body); "gnss": the vehicle's
    receiver loses its fix (its autopilot's estimate dead-reckons)."""

    kind: str
    vehicle: int
    start_us: int
    end_us: int
    motor: int = 0
    thrust_fraction: float = 1.0
    drain_a: float = 0.0

    def active(self, t_us: int) -> bool:
        return t_us >= self.start_us and (self.end_us == 0 or t_us < self.end_us)


@dataclass(frozen=True)
class WindSetup:
    """[wind]: a mean wind plus Dryden turbulence (`sitl.environment.DrydenGusts`)."""

    mean_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma_horizontal_m_s: float = 0.0
    sigma_vertical_m_s: float = 0.0
    length_horizontal_m: float = 23.0
    length_vertical_m: float = 3.0


@dataclass(frozen=True)
class SensorSettings:
    imu: ImuNoise = field(default_factory=ImuNoise)
    estimate: EstimateErrors = field(default_factory=EstimateErrors)
    # what a real autopilot in the loop is sent besides the IMU (sitl.runtime.hil_fleet)
    mag: MagSettings = field(default_factory=MagSettings)
    baro: BaroSettings = field(default_factory=BaroSettings)
    gnss: GnssSettings = field(default_factory=GnssSettings)
    hil: HilImuSettings = field(default_factory=HilImuSettings)


#: Noise-free IMU and an estimate equal to truth (for tests of the control laws alone).
PERFECT_SENSORS = SensorSettings(
    ImuNoise(accel_noise_density=0.0, accel_bias_random_walk=0.0, accel_bias_initial=0.0,
             gyro_noise_density=0.0, gyro_bias_random_walk=0.0, gyro_bias_initial=0.0),
    EstimateErrors(position_sigma_m=0.0, velocity_sigma_m_s=0.0, tilt_sigma_deg=0.0, yaw_sigma_deg=0.0,
                   gyro_bias_residual_rad_s=0.0),
)
