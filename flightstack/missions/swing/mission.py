"""Paper 001's flight for one vehicle: its reference, swing estimate and trajectory correction.

The mission (`swing_references`), from the vehicle's OFFBOARD hold at t0:
- approach_s: a minimum-jerk move to xi_r(0) = start_m;
- settle_s: hold there. Through the approach and the settling the trajectory correction
  acts whatever the controller, so that every run starts its t = 0 from the same state,
  the payload at rest under the vehicle (the paper's runs start at rest);
- duration_s of paper 001's reference, t from 0: xi_r = start + A (1 - exp(-c t^2)) per axis
  (simulations 1-3), tracked as it is (hierarchical, sliding mode) or corrected (eq. 4-8);
- then the vehicle lands.

`SwingFlight` holds the swing EKF (fed by the IMU through the vehicle's estimate and by the
cable-direction sensor) and the correction filter; at each control step it gives the
reference to track. The payload's motion capture is not used: it arrives 12 ms late on the
mocap link, the cable sensor on the vehicle's clock. The methods (`flightstack run
--controller`): "correction" (the hierarchical loop on xi_D), "hierarchical" and
"sliding_mode" (on xi_r).
"""

from __future__ import annotations

import math

import numpy as np

from typing import Callable, Sequence

from flightstack.control import Controller, make_controller
from flightstack.control.base import Reference, VehicleParameters
from flightstack.control.hierarchical import FeedForwardPd, HierarchicalGains, SlidingModeGains
from flightstack.control.trajectory_correction import TrajectoryCorrection
from flightstack.estimation.eskf import StateEstimate, acceleration_enu
from flightstack.geometry import rotation
from flightstack.estimation.swing_ekf import SwingEkf
from flightstack.missions.base import FleetSettings, FlyingVehicle, MissionBase
from flightstack.missions.swing.config import SwingConfig
from flightstack.reference import min_jerk
from flightstack.schema import Schema
from flightstack.topics import CableDirection, ImuSample

# the swing estimate and the uncorrected reference xi_r (ref_* of the log is what the
# controller tracks: xi_D where the correction acts)
LOG_COLUMNS = ("theta_x_rad", "theta_y_rad", "dtheta_x_rad_s", "dtheta_y_rad_s",
               "var_theta_x_rad2", "var_theta_y_rad2", "cov_theta_xy_rad2", "xr_x_m", "xr_y_m", "xr_z_m")


def paper_reference(m: SwingConfig, t: float, yaw_rad: float = 0.0) -> Reference:
    """xi_r(t) = start + A (1 - exp(-c t^2)), its velocity and acceleration (t < 0: at start)."""
    start, A, c = np.array(m.start_m), np.array(m.amplitude_m), np.array(m.rate_per_s2)
    if t <= 0.0:
        return Reference(start, np.zeros(3), np.zeros(3), yaw_rad)
    e = np.exp(-c * t * t)
    return Reference(start + A * (1.0 - e), A * 2.0 * c * t * e, A * (2.0 * c - 4.0 * c * c * t * t) * e, yaw_rad)


def trajectory_start_s(m: SwingConfig, t0: float) -> float:
    """When the paper's t = 0 is, for a mission started at t0."""
    return t0 + m.approach_s + m.settle_s


def swing_references(m: SwingConfig, holds: list[Reference], t0: float):
    hold = holds[0]
    t_traj = trajectory_start_s(m, t0)

    def reference(t: float) -> Reference:
        if t < t0 + m.approach_s:
            p, v, a = min_jerk(hold.position_enu_m, np.array(m.start_m), m.approach_s, t - t0)
            return Reference(p, v, a, hold.yaw_rad)
        return paper_reference(m, t - t_traj, hold.yaw_rad)

    return [reference], t_traj + m.duration_s


class SwingFlight:
    def __init__(self, m: SwingConfig):
        self.m = m
        self.ekf = SwingEkf(m.payload_mass_kg, m.cable_length_m, m.swing_noise)
        self.correction = TrajectoryCorrection(m.correction_gains, m.payload_mass_kg, m.cable_length_m)
        self.trajectory_t0: float | None = None  # set when the mission starts
        self.reference_r: Reference | None = None  # the last uncorrected reference (for the log)
        self.nis: list[float] = []

    def on_imu(self, imu: ImuSample, est: StateEstimate) -> None:
        """Predict with the vehicle's acceleration, R (f - b_a) - g e3 (z-up)."""
        self.ekf.predict(imu.t_s, acceleration_enu(est, imu))

    def on_cable(self, cable: CableDirection, est: StateEstimate) -> None:
        if cable.cable != 0:
            return
        n = rotation(est.q_enu_flu) @ cable.direction_flu
        self.nis.append(self.ekf.update(n, math.radians(self.m.cable_noise_deg)))

    def corrected(self, t_s: float, reference: Reference) -> Reference:
        """The reference to track: corrected before the paper's t = 0 always, after it only
        for the correction method."""
        self.reference_r = reference
        in_trajectory = self.trajectory_t0 is not None and t_s >= self.trajectory_t0
        if not self.ekf.initialised or (in_trajectory and not self.m.correction):
            return reference
        return self.correction.correct(t_s, reference, self.ekf.theta, self.ekf.dtheta)


class SwingMission(MissionBase):
    kind = "swing"
    Config = SwingConfig
    METHODS = ("correction", "hierarchical", "sliding_mode")

    def __init__(self, cfg: SwingConfig, fleet: FleetSettings, say: Callable[[str], None]):
        self.cfg = cfg
        self.say = say
        self.flight = SwingFlight(cfg)  # one vehicle
        self._reference: Callable[[float], Reference] | None = None

    def controller(self, i: int, gains: Schema, vehicle: VehicleParameters) -> Controller:
        """The baselines feed forward the payload's weight with the vehicle's."""
        if isinstance(gains, (HierarchicalGains, SlidingModeGains)):
            return FeedForwardPd(gains, vehicle, payload_mass_kg=self.cfg.payload_mass_kg)
        return make_controller(gains, vehicle)

    def on_topic(self, i: int, topic: object, estimate: Callable[[], StateEstimate | None]) -> None:
        if isinstance(topic, ImuSample) and (est := estimate()) is not None:
            self.flight.on_imu(topic, est)
        elif isinstance(topic, CableDirection) and (est := estimate()) is not None:
            self.flight.on_cable(topic, est)

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        refs, self.end_s = swing_references(self.cfg, [v.hold for v in vehicles], t0)
        self._reference = refs[0]
        self.flight.trajectory_t0 = trajectory_start_s(self.cfg, t0)
        self.say(f"flightstack: swing mission: paper's t = 0 at t={self.flight.trajectory_t0:.3f}, "
                 f"correction {'on' if self.cfg.correction else 'off'} after it")
        return self.end_s

    def reference(self, i: int, t: float) -> Reference:
        return self._reference(t)

    def control_reference(self, vehicle: FlyingVehicle, reference: Reference) -> Reference:
        return self.flight.corrected(vehicle.now, reference) if vehicle.in_mission else reference

    def log_columns(self) -> tuple[str, ...]:
        return LOG_COLUMNS

    def log_values(self, i: int) -> list[str]:
        s = self.flight
        if not s.ekf.initialised:
            return ["nan"] * len(LOG_COLUMNS)
        xr = s.reference_r.position_enu_m if s.reference_r is not None else (float("nan"),) * 3
        P = s.ekf.P
        return [f"{x:.6f}" for x in s.ekf.x] + [f"{x:.4e}" for x in (P[0, 0], P[1, 1], P[0, 1])] + \
            [f"{x:.6f}" for x in xr]

    def manifest(self) -> dict:
        return {"trajectory_t0_s": self.flight.trajectory_t0}

    @classmethod
    def method_of(cls, gains: Schema, config: SwingConfig) -> str:
        return "correction" if config.correction else gains.kind

    @classmethod
    def with_method(cls, name: str, gains: Schema, config: SwingConfig) -> tuple[Schema, SwingConfig]:
        """The scenario's gains for that kind if it gives them, §3's otherwise."""
        if name not in cls.METHODS:
            raise ValueError(f"--controller {name}: a swing mission flies one of {', '.join(cls.METHODS)}")
        kind = SlidingModeGains if name == "sliding_mode" else HierarchicalGains
        gains = gains if isinstance(gains, kind) else kind()
        return gains, config.model_copy(update={"correction": name == "correction"})


MISSION = SwingMission
