"""Every vehicle's IMU and autopilot estimate for one control period, in one compiled call.

The arithmetic of `sitl.sensors.imu.Imu.sample`, `sitl.sensors.estimate_error` (its `step`
and `apply`) and the simulation's IMU kinematics, operation for operation (the rotation
helpers are the same functions, compiled: `sitl.rotation`), so that a run is the same bit for
bit as with the per-vehicle Python classes, which remain the reference
(tests/unit/test_sensors.py). The random draws stay with each vehicle's generators, drawn by
the caller into z_imu and z_est: one call instead of ~40 small ones per vehicle and period.
"""

from __future__ import annotations

from numba import njit

from sitl.rotation import q_conj, q_from_euler, q_log, q_mul, q_normalize, q_rotate_inv

ESTIMATE_ROW = 13  # position (3), velocity (3), q (4), rates (3)


@njit(cache=True)
def sense_fleet(X, v_before, q_before, origins, dt_s, g, accel_bias, gyro_bias, z_imu, imu_coeffs, est_e, z_est,
                phi, gain, force_out, imu_out, estimate_out):
    """For each vehicle i (rows): the mean specific force over the period (v1 - v0) / T - g at
    the mid-period attitude and the mean rate Log(q0^-1 q1) / T (force_out[i], and imu_out[i]
    = accel, gyro with bias and white noise), the IMU biases' random walk, the estimate error's
    Gauss-Markov step e <- phi e + gain z, and the estimate (imu_out's gyro without its true
    bias, plus the error; position relative to origins[i]) in estimate_out[i].
    imu_coeffs: accel and gyro white-noise sigmas, accel and gyro bias-walk steps."""
    sa, sg, walk_a, walk_g = imu_coeffs[0], imu_coeffs[1], imu_coeffs[2], imu_coeffs[3]
    for i in range(X.shape[0]):
        a0 = (X[i, 3] - v_before[i, 0]) / dt_s
        a1 = (X[i, 4] - v_before[i, 1]) / dt_s
        a2 = (X[i, 5] - v_before[i, 2]) / dt_s
        q0 = (q_before[i, 0], q_before[i, 1], q_before[i, 2], q_before[i, 3])
        q1 = (X[i, 6], X[i, 7], X[i, 8], X[i, 9])
        q_mid = q_normalize((q0[0] + q1[0], q0[1] + q1[1], q0[2] + q1[2], q0[3] + q1[3]))
        f = q_rotate_inv(q_mid, (a0, a1, a2 - g))
        rotation = q_log(q_mul(q_conj(q0), q1))
        z = z_imu[i]
        for k in range(3):
            force_out[i, k] = f[k]
            imu_out[i, k] = f[k] + accel_bias[i, k] + sa * z[k]
            imu_out[i, 3 + k] = rotation[k] / dt_s + gyro_bias[i, k] + sg * z[3 + k]
            estimate_out[i, 10 + k] = imu_out[i, 3 + k] - gyro_bias[i, k]  # the gyro without its true bias
            accel_bias[i, k] = accel_bias[i, k] + walk_a * z[6 + k]
            gyro_bias[i, k] = gyro_bias[i, k] + walk_g * z[9 + k]
        e = est_e[i]
        for k in range(12):
            e[k] = phi[k] * e[k] + gain[k] * z_est[i, k]
        q = q_normalize(q_mul(q1, q_from_euler(e[6], e[7], e[8])))
        for k in range(3):
            estimate_out[i, k] = (X[i, k] - origins[i, k]) + e[k]
            estimate_out[i, 3 + k] = X[i, 3 + k] + e[3 + k]
            estimate_out[i, 10 + k] = estimate_out[i, 10 + k] + e[9 + k]
        for k in range(4):
            estimate_out[i, 6 + k] = q[k]
