"""Sensor models: their statistics are the ones configured (seeded, so exact runs repeat)."""

import math

import numpy as np
import pytest

from sitl.rotation import q_conj, q_mul
from sitl.sensors.estimate_error import EstimateErrorProcess, EstimateErrors
from sitl.sensors.imu import Imu, ImuNoise
from sitl.sensors.mocap import BodyId, Mocap, MocapSettings

DT = 0.004


def test_imu_white_noise_and_bias_walk_match_the_densities():
    noise = ImuNoise(accel_bias_initial=0.0, gyro_bias_initial=0.0)
    imu = Imu(noise, np.random.default_rng(1))
    n = 50_000
    acc, gyr, bias_g = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        bias_g[k] = imu.gyro_bias
        s = imu.sample(k, (0.0, 0.0, -9.8), (0.1, 0.0, 0.0), DT)
        acc[k], gyr[k] = s.accel_frd_m_s2, s.gyro_frd_rad_s
    white_g = gyr - bias_g - [0.1, 0.0, 0.0]
    assert white_g.std(axis=0) == pytest.approx([noise.gyro_noise_density / math.sqrt(DT)] * 3, rel=0.03)
    # bias random walk: variance of increments over T = sigma_b^2 T
    T = 100
    incr = bias_g[T::T] - bias_g[:-T:T]
    assert incr.std() == pytest.approx(noise.gyro_bias_random_walk * math.sqrt(T * DT), rel=0.1)
    assert acc[:, 2].mean() == pytest.approx(-9.8, abs=0.01)


def test_imu_is_deterministic_for_a_seed():
    a = Imu(ImuNoise(), np.random.default_rng(5)).sample(0, (0, 0, -9.8), (0, 0, 0), DT)
    b = Imu(ImuNoise(), np.random.default_rng(5)).sample(0, (0, 0, -9.8), (0, 0, 0), DT)
    assert a == b


def test_estimate_errors_are_stationary_with_the_configured_sigma():
    cfg = EstimateErrors()
    proc = EstimateErrorProcess(cfg, np.random.default_rng(2))
    samples = []
    for _ in range(100_000):
        proc.step(DT)
        samples.append(proc.e.copy())
    e = np.array(samples)
    assert e[:, 3].std() == pytest.approx(cfg.velocity_sigma_m_s, rel=0.1)  # tau 1 s: 400 s is plenty
    lag = int(cfg.velocity_tau_s / DT)
    corr = np.corrcoef(e[:-lag, 3], e[lag:, 3])[0, 1]
    assert corr == pytest.approx(math.exp(-1.0), abs=0.05)


def test_mocap_rate_latency_and_noise():
    cfg = MocapSettings(rate_hz=100.0, position_noise_m=0.002, attitude_noise_deg=0.5, latency_s=0.012)
    mocap = Mocap(cfg, np.random.default_rng(3))
    bodies, truth = (BodyId(1),), np.array([[1.0, 2.0, -3.0, 1.0, 0.0, 0.0, 0.0]])
    released = []
    for k in range(2500):  # 10 s at 250 Hz
        t_us = k * 4000
        for capture in mocap.update(t_us, bodies, truth):
            released.append((t_us, capture))
    assert len(released) == pytest.approx(1000, abs=2)
    delays = {t - c.capture_us for t, c in released}
    assert delays <= {12_000, 16_000} and min(delays) >= 12_000  # delivered at the first tick after the latency
    pos = np.array([c.poses[0, :3] for _, c in released])
    assert pos.mean(axis=0) == pytest.approx([1.0, 2.0, -3.0], abs=3e-4)
    assert pos.std(axis=0) == pytest.approx([0.002] * 3, rel=0.1)
    angles = [2.0 * math.acos(min(1.0, abs(q_mul(q_conj((1.0, 0.0, 0.0, 0.0)), tuple(c.poses[0, 3:]))[0])))
              for _, c in released]
    # a rotation with independent N(0, s^2) components has an angle with RMS s sqrt(3)
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(math.radians(0.5) * math.sqrt(3), rel=0.1)
    assert released[0][1].bodies[0].comp_id == 25


def test_the_mocap_noise_kernel_is_the_rotation_helpers_bit_for_bit():
    """add_noise (compiled) against the pose noise in plain Python with sitl.rotation's helpers."""
    from sitl.rotation import q_normalize
    from sitl.sensors.mocap import add_noise

    rng = np.random.default_rng(11)
    n, sp, sa = 40, 0.003, math.radians(0.7)
    q = rng.standard_normal((n, 4))
    truth = np.hstack((rng.uniform(-50.0, 50.0, (n, 3)), q / np.linalg.norm(q, axis=1, keepdims=True)))
    z = rng.standard_normal((n, 6))
    out = np.empty((n, 7))
    add_noise(truth, z, sp, sa, out)
    for k, (t, zk) in enumerate(zip(truth.tolist(), z.tolist())):
        dq = q_normalize((1.0, 0.5 * sa * zk[3], 0.5 * sa * zk[4], 0.5 * sa * zk[5]))
        expected = (t[0] + sp * zk[0], t[1] + sp * zk[1], t[2] + sp * zk[2], *q_normalize(q_mul(tuple(t[3:]), dq)))
        assert tuple(out[k].tolist()) == expected


def test_the_fleet_kernel_is_the_per_vehicle_classes_bit_for_bit():
    """sitl.sensors.fleet_step.sense_fleet against Imu.sample, EstimateErrorProcess.step/apply and
    the IMU kinematics in plain Python (the simulation's loop before it was compiled)."""
    from sitl.rotation import q_conj, q_log, q_mul, q_normalize, q_rotate_inv
    from sitl.sensors.fleet_step import ESTIMATE_ROW, sense_fleet

    rng = np.random.default_rng(3)
    n, dt, g = 4, 0.004, 9.80665
    q0 = rng.standard_normal((n, 4))
    q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
    q1 = q0 + 0.01 * rng.standard_normal((n, 4))
    q1 /= np.linalg.norm(q1, axis=1, keepdims=True)
    X = np.zeros((n, 17))
    X[:, 0:6] = rng.standard_normal((n, 6))
    X[:, 6:10] = q1
    v0 = X[:, 3:6] + 0.01 * rng.standard_normal((n, 3))
    origins = rng.standard_normal((n, 3))
    imus = [Imu(ImuNoise(), np.random.default_rng(10 + i)) for i in range(n)]
    errs = [EstimateErrorProcess(EstimateErrors(), np.random.default_rng(20 + i)) for i in range(n)]
    accel_bias, gyro_bias = np.array([m.accel_bias for m in imus]), np.array([m.gyro_bias for m in imus])
    est_e = np.array([p.e for p in errs])
    z_imu = np.zeros((n, 12))
    z_est = np.zeros((n, 12))
    for i in range(n):  # the kernel's draws come from generators in the same state as the classes'
        r_imu, r_est = np.random.default_rng(10 + i), np.random.default_rng(20 + i)
        r_imu.standard_normal(6)  # the initial biases
        r_est.standard_normal(12)  # the initial error
        r_imu.standard_normal(out=z_imu[i])
        r_est.standard_normal(out=z_est[i])
    noise, root = ImuNoise(), math.sqrt(dt)
    coeffs = np.array([noise.accel_noise_density / root, noise.gyro_noise_density / root,
                       noise.accel_bias_random_walk * root, noise.gyro_bias_random_walk * root])
    phi, gain = errs[0].coefficients(dt)
    force, imu_out, est_out = np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, ESTIMATE_ROW))
    sense_fleet(X, v0, q0, origins, dt, g, accel_bias, gyro_bias, z_imu, coeffs, est_e, z_est, phi, gain,
                force, imu_out, est_out)
    for i in range(n):
        a = (X[i, 3:6] - v0[i]) / dt
        qa, qb = tuple(q0[i].tolist()), tuple(q1[i].tolist())
        f = q_rotate_inv(q_normalize(tuple(c0 + c1 for c0, c1 in zip(qa, qb))), (a[0], a[1], a[2] - g))
        rotation = q_log(q_mul(q_conj(qa), qb))
        sample = imus[i].sample(0, f, tuple(r / dt for r in rotation), dt)
        b = imus[i].last_gyro_bias
        errs[i].step(dt)
        x = X[i].tolist()
        est = errs[i].apply(0, tuple(x[k] - origins[i, k] for k in range(3)), tuple(x[3:6]), tuple(x[6:10]),
                            tuple(sample.gyro_frd_rad_s[k] - b[k] for k in range(3)))
        assert tuple(force[i]) == f
        assert tuple(imu_out[i]) == sample.accel_frd_m_s2 + sample.gyro_frd_rad_s
        assert tuple(est_out[i]) == est.position_ned_m + est.velocity_ned_m_s + est.q + est.rates_frd_rad_s
        assert tuple(accel_bias[i]) == tuple(imus[i].accel_bias) and tuple(gyro_bias[i]) == tuple(imus[i].gyro_bias)
        assert tuple(est_e[i]) == tuple(errs[i].e)
