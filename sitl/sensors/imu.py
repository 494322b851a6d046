"""IMU model: accelerometer and gyroscope with white noise and bias random walk.

The usual continuous-time model (as Kalibr, PX4's Gazebo IMU plugin and the
companion's filter assume), sampled every dt:

    a_meas = f_true + b_a + n_a,      n_a ~ N(0, sigma_a^2 / dt)
    w_meas = w_true + b_g + n_g,      n_g ~ N(0, sigma_g^2 / dt)
    b_a(k+1) = b_a(k) + sigma_ba sqrt(dt) N(0, I)
    b_g(k+1) = b_g(k) + sigma_bg sqrt(dt) N(0, I)

with sigma_a, sigma_g the noise densities and sigma_ba, sigma_bg the bias random
walks. f_true is the specific force in body FRD (the accelerometer reads
-g when resting), averaged over the sample period. Pure: the generator is an
explicit input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.rotation import Vec3
from sitl.schema import Real, Schema, real


class ImuNoise(Schema):
    """[sensors.imu]"""

    accel_noise_density: Real = real(2.0e-3, ge=0.0, le=1.0, unit="m/s^2/sqrt(Hz)")
    accel_bias_random_walk: Real = real(3.0e-4, ge=0.0, le=1.0, unit="m/s^3/sqrt(Hz)")
    accel_bias_initial: Real = real(0.02, ge=0.0, le=1.0, unit="m/s^2", doc="std of the bias at power-on")
    gyro_noise_density: Real = real(1.7e-4, ge=0.0, le=1.0, unit="rad/s/sqrt(Hz)")
    gyro_bias_random_walk: Real = real(2.0e-5, ge=0.0, le=1.0, unit="rad/s^2/sqrt(Hz)")
    gyro_bias_initial: Real = real(2.0e-3, ge=0.0, le=1.0, unit="rad/s", doc="std of the bias at power-on")


@dataclass(frozen=True)
class ImuSample:
    t_us: int
    accel_frd_m_s2: Vec3
    gyro_frd_rad_s: Vec3


class Imu:
    """Bias state and noise of one vehicle's IMU."""

    def __init__(self, noise: ImuNoise, rng: np.random.Generator):
        self.noise = noise
        self.rng = rng
        self.accel_bias = rng.standard_normal(3) * noise.accel_bias_initial
        self.gyro_bias = rng.standard_normal(3) * noise.gyro_bias_initial
        self.last_gyro_bias: Vec3 = tuple(self.gyro_bias)

    def sample(self, t_us: int, specific_force_frd: Vec3, rates_frd: Vec3, dt_s: float) -> ImuSample:
        n = self.noise
        z = self.rng.standard_normal(12)
        sa = n.accel_noise_density / math.sqrt(dt_s)
        sg = n.gyro_noise_density / math.sqrt(dt_s)
        accel = (
            specific_force_frd[0] + self.accel_bias[0] + sa * z[0],
            specific_force_frd[1] + self.accel_bias[1] + sa * z[1],
            specific_force_frd[2] + self.accel_bias[2] + sa * z[2],
        )
        gyro = (
            rates_frd[0] + self.gyro_bias[0] + sg * z[3],
            rates_frd[1] + self.gyro_bias[1] + sg * z[4],
            rates_frd[2] + self.gyro_bias[2] + sg * z[5],
        )
        self.last_gyro_bias = tuple(self.gyro_bias)  # the bias in this sample
        root = math.sqrt(dt_s)
        self.accel_bias = self.accel_bias + n.accel_bias_random_walk * root * z[6:9]
        self.gyro_bias = self.gyro_bias + n.gyro_bias_random_walk * root * z[9:12]
        return ImuSample(t_us, accel, gyro)


class HilImuSettings(Schema):
    """[sensors.hil]: the accelerometer as a real autopilot in the loop receives it (HIL_SENSOR)."""

    accel_lowpass_hz: Real = real(30.0, ge=1.0, le=1000.0, unit="Hz",
                                  doc="first-order low-pass of the specific force (the accelerometer's filter and mount)")
    accel_range_m_s2: Real = real(156.9, ge=10.0, le=2000.0, unit="m/s^2", doc="clipped beyond (16 g)")
