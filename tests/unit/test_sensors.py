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
    body = (BodyId(1), (1.0, 2.0, -3.0), (1.0, 0.0, 0.0, 0.0))
    released = []
    for k in range(2500):  # 10 s at 250 Hz
        t_us = k * 4000
        for pose in mocap.update(t_us, [body]):
            released.append((t_us, pose))
    assert len(released) == pytest.approx(1000, abs=2)
    delays = {t - p.capture_us for t, p in released}
    assert delays <= {12_000, 16_000} and min(delays) >= 12_000  # delivered at the first tick after the latency
    pos = np.array([p.position_ned_m for _, p in released])
    assert pos.mean(axis=0) == pytest.approx([1.0, 2.0, -3.0], abs=3e-4)
    assert pos.std(axis=0) == pytest.approx([0.002] * 3, rel=0.1)
    angles = [2.0 * math.acos(min(1.0, abs(q_mul(q_conj((1.0, 0.0, 0.0, 0.0)), p.q)[0]))) for _, p in released]
    # a rotation with independent N(0, s^2) components has an angle with RMS s sqrt(3)
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(math.radians(0.5) * math.sqrt(3), rel=0.1)
    assert released[0][1].body.comp_id == 25
