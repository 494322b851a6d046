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
cable-direction sensor) and the correction filter; the agent asks it for the reference to
track at each control step. The payload's motion capture is not used: it arrives 12 ms
late on the mocap link, the cable sensor on the vehicle's clock.
"""

from __future__ import annotations

import math

import numpy as np

from flightstack.config import SwingMissionConfig
from flightstack.control.base import Reference
from flightstack.control.trajectory_correction import TrajectoryCorrection
from flightstack.estimation.eskf import StateEstimate, acceleration_enu, rotation
from flightstack.estimation.swing_ekf import SwingEkf
from flightstack.reference import min_jerk
from flightstack.topics import CableDirection, ImuSample



def paper_reference(m: SwingMissionConfig, t: float, yaw_rad: float = 0.0) -> Reference:
    """xi_r(t) = start + A (1 - exp(-c t^2)), its velocity and acceleration (t < 0: at start)."""
    start, A, c = np.array(m.start_m), np.array(m.amplitude_m), np.array(m.rate_per_s2)
    if t <= 0.0:
        return Reference(start, np.zeros(3), np.zeros(3), yaw_rad)
    e = np.exp(-c * t * t)
    return Reference(start + A * (1.0 - e), A * 2.0 * c * t * e, A * (2.0 * c - 4.0 * c * c * t * t) * e, yaw_rad)


def trajectory_start_s(m: SwingMissionConfig, t0: float) -> float:
    """When the paper's t = 0 is, for a mission started at t0."""
    return t0 + m.approach_s + m.settle_s


def swing_references(m: SwingMissionConfig, holds: list[Reference], t0: float):
    hold = holds[0]
    t_traj = trajectory_start_s(m, t0)

    def reference(t: float) -> Reference:
        if t < t0 + m.approach_s:
            p, v, a = min_jerk(hold.position_enu_m, np.array(m.start_m), m.approach_s, t - t0)
            return Reference(p, v, a, hold.yaw_rad)
        return paper_reference(m, t - t_traj, hold.yaw_rad)

    return [reference], t_traj + m.duration_s


class SwingFlight:
    def __init__(self, m: SwingMissionConfig):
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
