"""Error-state Kalman filter fusing IMU and motion capture (ENU world, FLU body).

Nominal state: position p, velocity v, attitude q (FLU -> ENU), accelerometer
bias b_a, gyro bias b_g. The IMU drives the prediction; the filter's 15-state
error x = [dp, dv, dtheta, db_a, db_g] carries the covariance, with the
attitude error a small rotation in the body frame (q_true = q (x) Exp(dtheta)),
the multiplicative ("error-state") treatment of J. Sola, "Quaternion kinematics
for the error-state Kalman filter" (2017), sec. 5 and 7:

    p <- p + v dt + 1/2 a dt^2,  v <- v + a dt,  a = R(q_mid)(f - b_a) + g,
    q_mid = q (x) Exp((w - b_g) dt / 2)  (the IMU's mean specific force, at mid-step)
    q <- q (x) Exp((w - b_g) dt)
    F: dp' = dv;  dv' = -R [f - b_a]x dtheta - R db_a;  dtheta' = -[w - b_g]x dtheta - db_g
    Q: accelerometer and gyro noise densities and bias random walks, times dt

Motion capture measures p and q: residual [p_m - p, Log(q^-1 (x) q_m)], H
picks dp and dtheta; the update is the Joseph form, then the error is injected
into the nominal state and reset to zero. The algebra is compiled
(`flightstack.estimation.eskf_kernels`, built ahead of time by `eskf_aot`).

Mocap poses arrive late (stamped with their capture time). As PX4's EKF2 does,
the filter runs on a delayed time horizon, `delay_s` behind the newest IMU
sample: IMU samples wait in a buffer until the filter reaches them, so a pose
captured up to `delay_s` ago is fused exactly at its capture time, with no
re-propagation. The output for the controllers (`estimate()`) is the filter
state carried forward to the newest IMU sample through the buffered samples
(nominal state only, as PX4's output predictor).

On a link that loses, delays and reorders datagrams (docs/faults.md) the same horizon
serves: an IMU sample that arrives after newer ones is put in the buffer at its time while
the filter has not reached it; a pose for which the buffer holds no sample newer than its
capture time waits until one arrives (up to IMU_STALL_S), so that it is fused where its time is; a pose (or a
sample) older than the filter's horizon is refused and counted (`late`). A sample that
covers a gap (dt longer than the IMU period: samples lost) is integrated over the whole
interval: the samples in between are interpolated from the ones on either side (the gap is
behind the delayed horizon, so both are in), with the noise the two samples' share gives
them; without the sample before (or room in the buffer) the one sample covers the gap, its
white-noise terms grown by dt / T_imu (it is the mean of one period T_imu, not of the gap:
the increments it gives carry sigma^2 dt^2 / T_imu of noise, not sigma^2 dt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from flightstack.estimation import eskf_aot
from flightstack.estimation.eskf_layout import BA_, BG_, IMU_ROW
from flightstack.geometry import rotation
from flightstack.schema import Real, Schema, described, real
from flightstack.topics import ImuSample, PoseMeasurement

GRAVITY_ENU = np.array([0.0, 0.0, -9.80665])
KERNELS = eskf_aot.load()  # built ahead of time when `flightstack compile` has run, else numba's
IMU_STALL_S = 0.1  # a pose this far ahead of the newest IMU sample does not wait for the samples before it


class EskfNoise(Schema):
    """[companion.estimator]: where the filter's pose measurements come from, and the noise of
    the IMU and of those poses as the filter models them.

    source = "mocap": ATT_POS_MOCAP from the motion-capture stream (world frame). "autopilot":
    the autopilot's own estimate (ODOMETRY, its local frame moved to the world by the vehicle's
    `start_ned_m`), for a vehicle without motion capture; the filter takes it as a white
    measurement with the message's covariance (or `autopilot_position_m`/`_attitude_deg`),
    which it is not quite: the autopilot's errors are correlated in time (docs/px4.md).
    """

    source: Literal["mocap", "autopilot"] = described("mocap", doc="pose measurements: the motion-capture "
                                                      "stream, or the autopilot's ODOMETRY")
    odometry_rate_hz: Real = real(50.0, ge=1.0, le=250.0, unit="Hz", doc="ODOMETRY asked of each vehicle "
                                  "(source = \"autopilot\")")

    accel_noise_density: Real = real(2.0e-3, ge=0.0, le=10.0, unit="m/s^2/sqrt(Hz)")
    gyro_noise_density: Real = real(1.7e-4, ge=0.0, le=10.0, unit="rad/s/sqrt(Hz)")
    accel_bias_random_walk: Real = real(3.0e-4, ge=0.0, le=10.0, unit="m/s^3/sqrt(Hz)")
    gyro_bias_random_walk: Real = real(2.0e-5, ge=0.0, le=10.0, unit="rad/s^2/sqrt(Hz)")
    accel_bias_initial: Real = real(0.05, ge=0.0, le=10.0, unit="m/s^2", doc="1 sigma at start")
    gyro_bias_initial: Real = real(0.005, ge=0.0, le=10.0, unit="rad/s", doc="1 sigma at start")
    mocap_position_m: Real = real(0.001, ge=0.0, le=10.0, unit="m",
                                  doc="used when the mocap message carries no covariance")
    mocap_attitude_deg: Real = real(0.1, ge=0.0, le=10.0, unit="deg",
                                    doc="used when the mocap message carries no covariance")

    autopilot_position_m: Real = real(0.05, ge=0.0, le=10.0, unit="m",
                                      doc="used when ODOMETRY carries no covariance")
    autopilot_attitude_deg: Real = real(1.0, ge=0.0, le=10.0, unit="deg",
                                        doc="used when ODOMETRY carries no covariance")

    @property
    def mocap_attitude_rad(self) -> float:
        return math.radians(self.mocap_attitude_deg)


@dataclass(frozen=True)
class StateEstimate:
    t_s: float
    position_enu_m: np.ndarray
    velocity_enu_m_s: np.ndarray
    q_enu_flu: np.ndarray
    rates_flu_rad_s: np.ndarray  # gyro minus its estimated bias
    accel_bias_flu: np.ndarray
    gyro_bias_flu: np.ndarray
    P: np.ndarray  # 15x15 error-state covariance [dp, dv, dtheta, db_a, db_g]


def acceleration_enu(est: StateEstimate, imu: ImuSample) -> np.ndarray:
    """The vehicle's acceleration (z-up world) from an IMU sample and the estimate: R (f - b_a) - g e3."""
    return rotation(est.q_enu_flu) @ (imu.accel_flu_m_s2 - est.accel_bias_flu) + GRAVITY_ENU


class Eskf:
    """predict(imu) at the IMU rate; update(pose) when a mocap pose of this body arrives.

    The numbers live in arrays that the compiled kernels (`eskf_kernels`) update in place: the
    nominal state at the filter's (delayed) horizon, its covariance, and the IMU samples not yet
    reached, as rows [t_s, f, w]."""

    BUFFER_ROWS = 256

    def __init__(self, noise: EskfNoise = EskfNoise(), delay_s: float = 0.012, imu_period_s: float = 0.004):
        self.noise = noise
        self.delay_s = delay_s
        self.imu_period_s = imu_period_s
        n = noise
        self._x: np.ndarray | None = None  # the nominal state at the delayed horizon; None until a pose
        self._t_s = 0.0  # its time
        self._sample_t_s = 0.0  # the time of the last sample it has taken whole (the next one covers from there)
        self._gap = (-math.inf, 1.0)  # the last interpolated gap: its end [s], its noise factor
        self.P = np.zeros((15, 15))
        self._q_density = np.concatenate([
            np.zeros(3), np.full(3, n.accel_noise_density**2), np.full(3, n.gyro_noise_density**2),
            np.full(3, n.accel_bias_random_walk**2), np.full(3, n.gyro_bias_random_walk**2),
        ])
        self._samples = np.zeros((self.BUFFER_ROWS, IMU_ROW))  # IMU samples newer than the filter state
        self._first = self._last = 0
        self._F = np.zeros((15, 15))
        self._scratch = np.zeros((15, 15))
        self._last_imu: ImuSample | None = None
        self._waiting: list[PoseMeasurement] = []  # poses newer than every buffered sample, by time
        self.nis: list[float] = []  # normalised innovation squared of every update (6 dof)
        self.late = {"imu": 0, "pose": 0}  # refused: older than the filter's horizon when they came

    @property
    def initialised(self) -> bool:
        return self._x is not None

    @property
    def last_imu_t_s(self) -> float | None:
        return self._last_imu.t_s if self._last_imu is not None else None

    @property
    def last_imu(self) -> ImuSample | None:
        """The newest IMU sample the filter took."""
        return self._last_imu

    def initialise(self, pose: PoseMeasurement) -> None:
        n = self.noise
        self._x = np.concatenate([pose.position_enu_m, np.zeros(3), pose.q_enu_flu, np.zeros(6)])
        self._t_s = self._sample_t_s = pose.t_s
        sp, sa = self._pose_sigmas(pose)
        self.P = np.diag(np.concatenate([
            np.full(3, sp**2), np.full(3, 0.1**2), np.full(3, sa**2),
            np.full(3, n.accel_bias_initial**2), np.full(3, n.gyro_bias_initial**2),
        ]))
        while self._first < self._last and self._samples[self._first, 0] <= pose.t_s:
            self._first += 1

    # ------------------------------------------------------------------ predict
    def predict(self, imu: ImuSample) -> None:
        """Take an IMU sample (specific force and rates over the period ending at imu.t_s)."""
        if self._last_imu is not None and imu.t_s <= self._last_imu.t_s:
            self._insert_late(imu)
            return
        self._last_imu = imu
        self._make_room()
        self._write_row(self._last, imu)
        self._last += 1
        self._advance_to(imu.t_s - self.delay_s)

    def _make_room(self) -> None:
        if self._last == self.BUFFER_ROWS:  # full: move what is left to the front
            k = self._last - self._first
            self._samples[:k] = self._samples[self._first:self._last]
            self._first, self._last = 0, k

    def _write_row(self, k: int, imu: ImuSample) -> None:
        row = self._samples[k]
        row[0] = imu.t_s
        row[1:4] = imu.accel_flu_m_s2
        row[4:7] = imu.gyro_flu_rad_s

    def _insert_late(self, imu: ImuSample) -> None:
        """A sample that arrived after newer ones: into the buffer at its time, unless the filter
        has passed it (refused, counted) or the buffer has it (a duplicate)."""
        if self._x is not None and imu.t_s <= self._t_s:
            self.late["imu"] += 1
            return
        self._make_room()
        S = self._samples
        k = self._first + int(np.searchsorted(S[self._first:self._last, 0], imu.t_s))
        if k < self._last and S[k, 0] == imu.t_s:
            return
        S[k + 1:self._last + 1] = S[k:self._last].copy()
        self._write_row(k, imu)
        self._last += 1

    def _advance_to(self, t_s: float) -> None:
        """Propagate the filter (state and covariance) through the buffered samples up to t_s."""
        S = self._samples
        if self._x is None:
            while self._last - self._first > 1 and S[self._first, 0] <= t_s:
                self._first += 1
            return
        while self._first < self._last and S[self._first, 0] <= t_s + 1e-9:
            if S[self._first, 0] - self._sample_t_s > 1.5 * self.imu_period_s:
                self._fill_gap()
            while self._waiting and self._waiting[0].t_s < S[self._first, 0]:
                self._fuse_at(self._waiting.pop(0))  # its time has come: the next sample is newer
            self._take_sample()

    def _take_sample(self) -> None:
        """Propagate through the next buffered sample, whole."""
        t = self._samples[self._first, 0]
        self._step_to(t)
        self._sample_t_s = t
        self._first += 1

    def _fill_gap(self) -> None:
        """Before the filter takes a sample that follows lost ones: samples interpolated between
        the one before the gap and this one, one per IMU period, in the buffer's free rows (the
        gap is behind the horizon: no sample of it can still come). Without room, or without a
        sample before the gap, the one sample covers the gap (its noise grown by span / T_imu)."""
        S, k, T = self._samples, self._first, self.imu_period_s
        span = S[k, 0] - self._sample_t_s
        m = int(round(span / T))
        if span <= 1.5 * T or k < m or k == 0 or S[k - 1, 0] != self._sample_t_s:
            return
        before, after = S[k - 1].copy(), S[k].copy()
        for j in range(1, m):
            S[k - m + j] = before + (after - before) * (j / m)
        self._first = k - m + 1
        # the gap's m increments share the two samples' noise: T sigma^2 ((m-1)^2 + (m+1)^2) / 4 of
        # it in all, against m T sigma^2 for m independent samples
        self._gap = (after[0], (m * m + 1) / (2.0 * m))

    def _step_to(self, t_s: float) -> None:
        """Propagate with the next buffered sample (the mean over the interval ending at its time)
        up to t_s, its time or earlier (a pose between two samples is fused at its own time)."""
        dt = t_s - self._t_s
        if dt <= 0.0:
            return
        f0, f1, f2, w0, w1, w2 = self._samples[self._first, 1:7].tolist()
        t_row = self._samples[self._first, 0]
        span = t_row - self._sample_t_s
        factor = (self._gap[1] if t_row <= self._gap[0] else
                  span / self.imu_period_s if span > 1.5 * self.imu_period_s else 1.0)
        KERNELS.propagate(self._x, self.P, f0, f1, f2, w0, w1, w2, dt, GRAVITY_ENU[2], self._q_grown(factor),
                          self._F, self._scratch)
        self._t_s = t_s

    def _q_grown(self, factor: float) -> np.ndarray:
        """The noise densities, the white-noise terms (accelerometer, gyro) times factor."""
        if factor == 1.0:
            return self._q_density
        q = self._q_density.copy()
        q[3:9] *= factor
        return q

    # ------------------------------------------------------------------- update
    def update(self, pose: PoseMeasurement) -> float | None:
        """Fuse a mocap pose taken at pose.t_s, at the newest sample not after it; returns its NIS
        (None when it initialised the filter, waits for a newer sample, or came too late)."""
        if self._x is None:
            self.initialise(pose)
            return None
        if pose.t_s < self._t_s - 1e-9:
            self.late["pose"] += 1
            return None
        self._advance_to(pose.t_s)  # a pose fresher than the horizon: bring the filter up to it
        ahead_s = pose.t_s - (self._last_imu.t_s if self._last_imu is not None else -math.inf)
        if ahead_s > IMU_STALL_S:  # no IMU stream, or it has stopped: nothing to wait for
            while self._waiting:
                self._fuse_at(self._waiting.pop(0))
        elif self._waiting or ahead_s > 0.0:
            # the IMU is behind this pose (a delayed link): wait for the samples before it, in time order
            self._waiting.append(pose)
            self._waiting.sort(key=lambda p: p.t_s)
            return None
        return self._fuse_at(pose)

    def _fuse_at(self, pose: PoseMeasurement) -> float:
        """The Joseph update at the pose's time: between two samples, the state is first carried
        to it with the later one."""
        if self._first < self._last and pose.t_s > self._t_s:
            self._fill_gap()
            while self._samples[self._first, 0] < pose.t_s:  # interpolated samples before it
                self._take_sample()
            self._step_to(pose.t_s)
        sp, sa = self._pose_sigmas(pose)
        nis = KERNELS.correct(self._x, self.P, pose.position_enu_m, pose.q_enu_flu, sp**2, sa**2, self._scratch)
        self.nis.append(nis)
        return nis

    def _pose_sigmas(self, pose: PoseMeasurement) -> tuple[float, float]:
        sp = math.sqrt(pose.position_var_m2) if pose.position_var_m2 else self.noise.mocap_position_m
        sa = math.sqrt(pose.attitude_var_rad2) if pose.attitude_var_rad2 else self.noise.mocap_attitude_rad
        return sp, sa

    # ------------------------------------------------------------------- output
    def filter_state(self) -> StateEstimate:
        """The filter itself, at its delayed horizon, with its covariance (for consistency checks)."""
        return self._output(self._x.copy(), self._t_s)

    def estimate(self, t_s: float | None = None) -> StateEstimate:
        """The state at the newest IMU sample: the filter carried forward through the buffered
        samples (nominal state only, as PX4's output predictor); given a later t_s (samples
        delayed on the link), on to t_s with the newest sample held."""
        x = self._x.copy()
        t = self._t_s
        if self._first < self._last:
            t = KERNELS.predict_through(x, t, self._samples, self._first, self._last, GRAVITY_ENU[2])
        if t_s is not None and t_s > t + 1e-9 and self._last > 0:
            held = self._samples[self._last - 1:self._last].copy()
            held[0, 0] = t_s
            t = KERNELS.predict_through(x, t, held, 0, 1, GRAVITY_ENU[2])
        return self._output(x, t)

    def _output(self, x: np.ndarray, t_s: float) -> StateEstimate:
        gyro = self._last_imu.gyro_flu_rad_s if self._last_imu is not None else np.zeros(3)
        bg = x[BG_:]
        return StateEstimate(t_s, x[0:3], x[3:6], x[6:10], gyro - bg, x[BA_:BG_], bg, self.P.copy())
