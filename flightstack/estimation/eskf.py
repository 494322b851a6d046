"""Error-state Kalman filter fusing IMU and motion capture (ENU world, FLU body).

Nominal state: position p, velocity v, attitude q (FLU -> ENU), accelerometer
bias b_a, gyro bias b_g. The IMU drives the prediction; the filter's 15-state
error x = [dp, dv, dtheta, db_a, db_g] carries the covariance, with the
attitude error a small rotation in the body frame (q_true = q (x) Exp(dtheta)),
the multiplicative ("error-state") treatment of J. Sola, "Quaternion kinematics
for the error-state Kalman filter" (2017), sec. 5 and 7:

    p <- p + v dt + 1/2 a dt^2,  v <- v + a dt,  a = R(q)(f - b_a) + g
    q <- q (x) Exp((w - b_g) dt)
    F: dp' = dv;  dv' = -R [f - b_a]x dtheta - R db_a;  dtheta' = -[w - b_g]x dtheta - db_g
    Q: accelerometer and gyro noise densities and bias random walks, times dt

Motion capture measures p and q: residual [p_m - p, Log(q^-1 (x) q_m)], H
picks dp and dtheta. Mocap poses arrive late (their stamp is the capture
time): the filter keeps the last `HISTORY_S` of states and IMU samples, rolls
back to the capture time, updates, and re-propagates, so the latency costs no
accuracy. filterpy's `KalmanFilter` does the covariance algebra (predict with
F, Q; update with H, R) on the error state, which is reset to zero after every
injection into the nominal state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from flightstack.link.frames import quat_conj, quat_mul
from flightstack.topics import ImuSample, PoseMeasurement

GRAVITY_ENU = np.array([0.0, 0.0, -9.80665])
HISTORY_S = 0.25
I3 = np.eye(3)


@dataclass(frozen=True)
class EskfNoise:
    accel_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    gyro_noise_density: float = 1.7e-4  # rad/s/sqrt(Hz)
    accel_bias_random_walk: float = 3.0e-4  # m/s^3/sqrt(Hz)
    gyro_bias_random_walk: float = 2.0e-5  # rad/s^2/sqrt(Hz)
    accel_bias_initial: float = 0.05  # m/s^2 (1 sigma at start)
    gyro_bias_initial: float = 0.005  # rad/s
    mocap_position_m: float = 0.001  # used when the mocap message carries no covariance
    mocap_attitude_rad: float = math.radians(0.1)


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


def skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_exp(theta: np.ndarray) -> np.ndarray:
    """Exp: rotation vector -> unit quaternion."""
    a = math.sqrt(float(theta @ theta))
    if a < 1e-12:
        return np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * theta[0], s * theta[1], s * theta[2]])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Log: unit quaternion -> rotation vector (shortest)."""
    if q[0] < 0.0:
        q = -q
    v = q[1:]
    n = math.sqrt(float(v @ v))
    if n < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(n, q[0]) / n * v


@dataclass
class _Nominal:
    t_s: float
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    ba: np.ndarray
    bg: np.ndarray

    def copy(self) -> "_Nominal":
        return _Nominal(self.t_s, self.p.copy(), self.v.copy(), self.q.copy(), self.ba.copy(), self.bg.copy())


class Eskf:
    """predict(imu) at the IMU rate; update(pose) when a mocap pose of this body arrives."""

    def __init__(self, noise: EskfNoise = EskfNoise()):
        self.noise = noise
        self.kf = KalmanFilter(dim_x=15, dim_z=6)
        self.x: _Nominal | None = None  # None until the first pose initialises the filter
        self._history: deque[tuple[_Nominal, np.ndarray, ImuSample]] = deque()  # state and P before each IMU step
        self._last_imu: ImuSample | None = None
        self._H = np.zeros((6, 15))
        self._H[0:3, 0:3] = I3
        self._H[3:6, 6:9] = I3
        self.nis: list[float] = []  # normalised innovation squared of every update (6 dof)

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def initialise(self, pose: PoseMeasurement) -> None:
        n = self.noise
        self.x = _Nominal(pose.t_s, pose.position_enu_m.copy(), np.zeros(3), pose.q_enu_flu.copy(),
                          np.zeros(3), np.zeros(3))
        sp, sa = self._pose_sigmas(pose)
        self.kf.x = np.zeros(15)
        self.kf.P = np.diag(np.concatenate([
            np.full(3, sp**2), np.full(3, 0.1**2), np.full(3, sa**2),
            np.full(3, n.accel_bias_initial**2), np.full(3, n.gyro_bias_initial**2),
        ]))
        self._history.clear()

    # ------------------------------------------------------------------ predict
    def predict(self, imu: ImuSample) -> None:
        """Propagate to the IMU sample's time with the sample (specific force and rates over the last period)."""
        if self.x is None:
            self._last_imu = imu
            return
        dt = imu.t_s - self.x.t_s
        if dt <= 0.0:
            return
        self._history.append((self.x.copy(), self.kf.P.copy(), imu))
        while self._history and imu.t_s - self._history[0][0].t_s > HISTORY_S:
            self._history.popleft()
        self._propagate(imu, dt)
        self._last_imu = imu

    def _propagate(self, imu: ImuSample, dt: float) -> None:
        x, n = self.x, self.noise
        f = imu.accel_flu_m_s2 - x.ba
        w = imu.gyro_flu_rad_s - x.bg
        R = rotation(x.q)
        a = R @ f + GRAVITY_ENU
        x.p = x.p + x.v * dt + 0.5 * a * dt * dt
        x.v = x.v + a * dt
        x.q = quat_mul(x.q, quat_exp(w * dt))
        x.q /= math.sqrt(float(x.q @ x.q))
        x.t_s = imu.t_s
        F = np.eye(15)
        F[0:3, 3:6] = I3 * dt
        F[3:6, 6:9] = -R @ skew(f) * dt
        F[3:6, 9:12] = -R * dt
        F[6:9, 6:9] = rotation(quat_exp(w * dt)).T
        F[6:9, 12:15] = -I3 * dt
        q = np.concatenate([
            np.zeros(3), np.full(3, n.accel_noise_density**2 * dt), np.full(3, n.gyro_noise_density**2 * dt),
            np.full(3, n.accel_bias_random_walk**2 * dt), np.full(3, n.gyro_bias_random_walk**2 * dt),
        ])
        self.kf.F = F
        self.kf.Q = np.diag(q)
        self.kf.predict()

    # ------------------------------------------------------------------- update
    def update(self, pose: PoseMeasurement) -> float | None:
        """Fuse a mocap pose taken at pose.t_s; returns its NIS (None when it initialised the filter)."""
        if self.x is None:
            self.initialise(pose)
            return None
        replay: list[ImuSample] = []
        # roll back to the last state at or before the capture time, then replay the IMU after it
        while self.x.t_s > pose.t_s and self._history:
            state, P, imu = self._history.pop()
            replay.append(imu)
            self.x, self.kf.P = state, P
        if self.x.t_s > pose.t_s:
            for imu in reversed(replay):  # older than the history: nothing sound to do with it
                self.predict(imu)
            return None
        replay.reverse()
        nis = self._correct(pose)
        for imu in replay:
            self.predict(imu)
        return nis

    def _correct(self, pose: PoseMeasurement) -> float:
        x = self.x
        sp, sa = self._pose_sigmas(pose)
        z = np.concatenate([pose.position_enu_m - x.p, quat_log(quat_mul(quat_conj(x.q), pose.q_enu_flu))])
        R = np.diag([sp**2] * 3 + [sa**2] * 3)
        self.kf.x = np.zeros(15)
        self.kf.update(z, R=R, H=self._H)
        y, S = self.kf.y, self.kf.S
        nis = float(y @ np.linalg.solve(S, y))
        self.nis.append(nis)
        dx = self.kf.x
        x.p = x.p + dx[0:3]
        x.v = x.v + dx[3:6]
        x.q = quat_mul(x.q, quat_exp(dx[6:9]))
        x.q /= math.sqrt(float(x.q @ x.q))
        x.ba = x.ba + dx[9:12]
        x.bg = x.bg + dx[12:15]
        G = np.eye(15)
        G[6:9, 6:9] = I3 - skew(0.5 * dx[6:9])  # reset Jacobian of the attitude error
        self.kf.P = G @ self.kf.P @ G.T
        self.kf.x = np.zeros(15)
        return nis

    def _pose_sigmas(self, pose: PoseMeasurement) -> tuple[float, float]:
        sp = math.sqrt(pose.position_var_m2) if pose.position_var_m2 else self.noise.mocap_position_m
        sa = math.sqrt(pose.attitude_var_rad2) if pose.attitude_var_rad2 else self.noise.mocap_attitude_rad
        return sp, sa

    # ------------------------------------------------------------------- output
    def estimate(self) -> StateEstimate:
        x = self.x
        gyro = self._last_imu.gyro_flu_rad_s if self._last_imu is not None else np.zeros(3)
        return StateEstimate(x.t_s, x.p.copy(), x.v.copy(), x.q.copy(), gyro - x.bg, x.ba.copy(), x.bg.copy(),
                             self.kf.P.copy())
