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
picks dp and dtheta. filterpy's `KalmanFilter` does the covariance algebra
(predict with F, Q; update with H, R) on the error state, which is reset to
zero after every injection into the nominal state.

Mocap poses arrive late (stamped with their capture time). As PX4's EKF2 does,
the filter runs on a delayed time horizon, `delay_s` behind the newest IMU
sample: IMU samples wait in a buffer until the filter reaches them, so a pose
captured up to `delay_s` ago is fused exactly at its capture time, with no
re-propagation. The output for the controllers (`estimate()`) is the filter
state carried forward to the newest IMU sample through the buffered samples
(nominal state only, as PX4's output predictor).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np

from flightstack.geometry import quat_conj, quat_exp, quat_log, quat_mul, rotation, rotation_of_vector, skew
from flightstack.schema import Real, Schema, described, real
from flightstack.topics import ImuSample, PoseMeasurement

GRAVITY_ENU = np.array([0.0, 0.0, -9.80665])
I3 = np.eye(3)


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


def _output_predictor(x: "_Nominal", samples) -> "_Nominal":
    """The nominal kinematics of `_propagate` through `samples`, in plain floats (3-vectors in
    numpy cost more in call overhead than in arithmetic)."""
    px, py, pz = x.p.tolist()
    vx, vy, vz = x.v.tolist()
    qw, qx, qy, qz = x.q.tolist()
    bax, bay, baz = x.ba.tolist()
    bgx, bgy, bgz = x.bg.tolist()
    g = GRAVITY_ENU[2]
    t = x.t_s
    for imu in samples:
        dt = imu.t_s - t
        t = imu.t_s
        fx, fy, fz = imu.accel_flu_m_s2.tolist()
        fx, fy, fz = fx - bax, fy - bay, fz - baz
        wx, wy, wz = imu.gyro_flu_rad_s.tolist()
        wx, wy, wz = (wx - bgx) * dt, (wy - bgy) * dt, (wz - bgz) * dt
        # specific force rotated with the mid-step attitude q (x) Exp(w dt / 2) (second order)
        mw, mx, my, mz = qw - 0.25 * (qx * wx + qy * wy + qz * wz), qx + 0.25 * (qw * wx + qy * wz - qz * wy), \
            qy + 0.25 * (qw * wy - qx * wz + qz * wx), qz + 0.25 * (qw * wz + qx * wy - qy * wx)
        ax = (1 - 2 * (my * my + mz * mz)) * fx + 2 * (mx * my - mw * mz) * fy + 2 * (mx * mz + mw * my) * fz
        ay = 2 * (mx * my + mw * mz) * fx + (1 - 2 * (mx * mx + mz * mz)) * fy + 2 * (my * mz - mw * mx) * fz
        az = 2 * (mx * mz - mw * my) * fx + 2 * (my * mz + mw * mx) * fy + (1 - 2 * (mx * mx + my * my)) * fz + g
        px, py, pz = px + vx * dt + 0.5 * ax * dt * dt, py + vy * dt + 0.5 * ay * dt * dt, pz + vz * dt + 0.5 * az * dt * dt
        vx, vy, vz = vx + ax * dt, vy + ay * dt, vz + az * dt
        a = math.sqrt(wx * wx + wy * wy + wz * wz)
        if a < 1e-12:
            dw, s_ = 1.0, 0.5
        else:
            dw, s_ = math.cos(0.5 * a), math.sin(0.5 * a) / a
        dx_, dy_, dz_ = s_ * wx, s_ * wy, s_ * wz
        qw, qx, qy, qz = (
            qw * dw - qx * dx_ - qy * dy_ - qz * dz_,
            qw * dx_ + qx * dw + qy * dz_ - qz * dy_,
            qw * dy_ - qx * dz_ + qy * dw + qz * dx_,
            qw * dz_ + qx * dy_ - qy * dx_ + qz * dw,
        )
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    return _Nominal(t, np.array([px, py, pz]), np.array([vx, vy, vz]), np.array([qw, qx, qy, qz]), x.ba, x.bg)


def acceleration_enu(est: StateEstimate, imu: ImuSample) -> np.ndarray:
    """The vehicle's acceleration (z-up world) from an IMU sample and the estimate: R (f - b_a) - g e3."""
    return rotation(est.q_enu_flu) @ (imu.accel_flu_m_s2 - est.accel_bias_flu) + GRAVITY_ENU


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

    def __init__(self, noise: EskfNoise = EskfNoise(), delay_s: float = 0.012):
        self.noise = noise
        self.delay_s = delay_s
        from filterpy.kalman import KalmanFilter  # here: it imports scipy.stats (~1 s), which checks do not need

        self.kf = KalmanFilter(dim_x=15, dim_z=6)
        self.x: _Nominal | None = None  # the filter state, at the delayed horizon; None until a pose
        self._buffer: deque[ImuSample] = deque()  # IMU samples newer than the filter state
        self._last_imu: ImuSample | None = None
        self._H = np.zeros((6, 15))
        self._H[0:3, 0:3] = I3
        self._H[3:6, 6:9] = I3
        self._F = np.eye(15)
        self._Q_dt: float | None = None
        self.nis: list[float] = []  # normalised innovation squared of every update (6 dof)

    @property
    def initialised(self) -> bool:
        return self.x is not None

    @property
    def last_imu_t_s(self) -> float | None:
        return self._last_imu.t_s if self._last_imu is not None else None

    @property
    def last_imu(self) -> ImuSample | None:
        """The newest IMU sample the filter took."""
        return self._last_imu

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
        while self._buffer and self._buffer[0].t_s <= pose.t_s:
            self._buffer.popleft()

    # ------------------------------------------------------------------ predict
    def predict(self, imu: ImuSample) -> None:
        """Take an IMU sample (specific force and rates over the period ending at imu.t_s)."""
        if self._last_imu is not None and imu.t_s <= self._last_imu.t_s:
            return
        self._last_imu = imu
        self._buffer.append(imu)
        self._advance_to(imu.t_s - self.delay_s)

    def _advance_to(self, t_s: float) -> None:
        """Propagate the filter (state and covariance) through the buffered samples up to t_s."""
        if self.x is None:
            while len(self._buffer) > 1 and self._buffer[0].t_s <= t_s:
                self._buffer.popleft()
            return
        while self._buffer and self._buffer[0].t_s <= t_s + 1e-9:
            imu = self._buffer.popleft()
            dt = imu.t_s - self.x.t_s
            if dt > 0.0:
                self._propagate(self.x, imu, dt)

    def _propagate(self, x: "_Nominal", imu: ImuSample, dt: float) -> None:
        """One prediction step of the filter: nominal state and error covariance (F, Q above)."""
        qw, qx, qy, qz = x.q.tolist()
        fx, fy, fz = (imu.accel_flu_m_s2 - x.ba).tolist()
        wx, wy, wz = ((imu.gyro_flu_rad_s - x.bg) * dt).tolist()
        R = (
            (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
            (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
            (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
        )
        nxt = _output_predictor(x, (imu,))
        x.t_s, x.p, x.v, x.q = nxt.t_s, nxt.p, nxt.v, nxt.q
        F = self._F
        if self._Q_dt != dt:
            n = self.noise
            self._Q_dt = dt
            F[0:3, 3:6] = I3 * dt
            F[6:9, 12:15] = -I3 * dt
            self.kf.Q = np.diag(np.concatenate([
                np.zeros(3), np.full(3, n.accel_noise_density**2 * dt), np.full(3, n.gyro_noise_density**2 * dt),
                np.full(3, n.accel_bias_random_walk**2 * dt), np.full(3, n.gyro_bias_random_walk**2 * dt),
            ]))
        # -R [f]x dt, row by row: (R [f]x)_ij = sum_k R_ik [f]x_kj
        F[3:6, 6:9] = [
            [-dt * (r[1] * fz - r[2] * fy), -dt * (r[2] * fx - r[0] * fz), -dt * (r[0] * fy - r[1] * fx)] for r in R
        ]
        F[3:6, 9:12] = [[-dt * c for c in r] for r in R]
        F[6:9, 6:9] = rotation_of_vector(wx, wy, wz).T  # Exp(w dt)^T
        self.kf.F = F
        self.kf.predict()

    # ------------------------------------------------------------------- update
    def update(self, pose: PoseMeasurement) -> float | None:
        """Fuse a mocap pose taken at pose.t_s; returns its NIS (None when it initialised the filter)."""
        if self.x is None:
            self.initialise(pose)
            return None
        self._advance_to(pose.t_s)  # a pose fresher than the horizon: bring the filter up to it
        return self._correct(pose)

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
    def filter_state(self) -> StateEstimate:
        """The filter itself, at its delayed horizon, with its covariance (for consistency checks)."""
        return self._output(self.x)

    def estimate(self) -> StateEstimate:
        """The state at the newest IMU sample: the filter carried forward through the buffered samples."""
        if self._buffer:
            return self._output(_output_predictor(self.x, self._buffer))
        return self._output(self.x)

    def _output(self, x: "_Nominal") -> StateEstimate:
        gyro = self._last_imu.gyro_flu_rad_s if self._last_imu is not None else np.zeros(3)
        return StateEstimate(x.t_s, x.p, x.v, x.q, gyro - x.bg, x.ba, x.bg, self.kf.P.copy())


