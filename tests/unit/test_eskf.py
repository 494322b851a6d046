"""The companion's error-state Kalman filter is consistent: NEES and NIS inside their chi-square bounds.

NEES is taken at the filter's delayed horizon (where its covariance is), the
accuracy of the output at the newest IMU sample.

Truth is integrated with the filter's own discrete kinematics from a smooth
input (specific force and body rates); the IMU is that input plus white noise
and random-walk biases with the densities the filter assumes; mocap poses come
at 100 Hz with noise and 10 ms latency. Monte Carlo over seeded runs.
"""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from flightstack.estimation.eskf import GRAVITY_ENU, Eskf, EskfNoise
from flightstack.geometry import quat_conj, quat_exp, quat_log, quat_mul, rotation
from flightstack.topics import ImuSample, PoseMeasurement

DT = 0.004
MOCAP_EVERY = 3  # ~83 Hz... see below: 100 Hz needs a 10 ms grid; use 12 ms
LATENCY_STEPS = 3  # 12 ms


def run(seed: int, seconds: float, noise: EskfNoise, loss: float = 0.0, jitter_steps: int = 0):
    """loss, jitter_steps: a link that loses each IMU sample and pose with probability loss and
    delays each by 0 .. jitter_steps periods (reordering them), as `[network.impairment]`."""
    rng = np.random.default_rng(seed)
    link = np.random.default_rng(seed + 1000)
    n = int(seconds / DT)
    p, v, q = np.array([0.0, 0.0, 1.0]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    ba = rng.standard_normal(3) * noise.accel_bias_initial
    bg = rng.standard_normal(3) * noise.gyro_bias_initial
    f = Eskf(noise, delay_s=LATENCY_STEPS * DT, imu_period_s=DT)
    pending = []  # (step it arrives, order, message)
    nees = []
    truth = {}
    for k in range(1, n + 1):
        t = k * DT
        # true input: a figure of eight with some rotation
        a_world = np.array([-2.0 * math.sin(t), -1.6 * math.sin(2 * t), 0.3 * math.cos(0.5 * t)])
        w = np.array([0.4 * math.sin(1.3 * t), 0.3 * math.cos(0.9 * t), 0.2])
        R = rotation(quat_mul(q, quat_exp(0.5 * w * DT)))  # the mid-step attitude, as the filter (and an IMU)
        f_true = R.T @ (a_world - GRAVITY_ENU)
        # truth, with the filter's own discrete model
        p = p + v * DT + 0.5 * a_world * DT * DT
        v = v + a_world * DT
        q = quat_mul(q, quat_exp(w * DT))
        q /= np.linalg.norm(q)
        imu = ImuSample(
            t,
            f_true + ba + rng.standard_normal(3) * noise.accel_noise_density / math.sqrt(DT),
            w + bg + rng.standard_normal(3) * noise.gyro_noise_density / math.sqrt(DT),
        )
        ba = ba + rng.standard_normal(3) * noise.accel_bias_random_walk * math.sqrt(DT)
        bg = bg + rng.standard_normal(3) * noise.gyro_bias_random_walk * math.sqrt(DT)
        truth[k] = (p.copy(), v.copy(), q.copy(), ba.copy(), bg.copy())
        sent = [(k, imu)]
        if k % MOCAP_EVERY == 0:
            dq = quat_exp(rng.standard_normal(3) * noise.mocap_attitude_rad)
            sent.append((k + LATENCY_STEPS, PoseMeasurement(
                t, 1, 0, p + rng.standard_normal(3) * noise.mocap_position_m, quat_mul(q, dq),
                noise.mocap_position_m**2, noise.mocap_attitude_rad**2)))
        for due, msg in sent:
            if loss and link.random() < loss:
                continue
            pending.append((due + (int(link.integers(0, jitter_steps + 1)) if jitter_steps else 0), len(pending), msg))
        pending.sort(key=lambda e: e[:2])
        while pending and pending[0][0] <= k:
            msg = pending.pop(0)[2]
            f.predict(msg) if isinstance(msg, ImuSample) else f.update(msg)
        if f.initialised and t > 1.0 and f.last_imu_t_s == t:
            fs = f.filter_state()
            tp, tv, tq, tba, tbg = truth[round(fs.t_s / DT)]
            e = np.concatenate([tp - fs.position_enu_m, tv - fs.velocity_enu_m_s,
                                quat_log(quat_mul(quat_conj(fs.q_enu_flu), tq)),
                                tba - fs.accel_bias_flu, tbg - fs.gyro_bias_flu])
            out = f.estimate()
            assert out.t_s == t
            nees.append((e @ np.linalg.solve(fs.P, e), p - out.position_enu_m))
    return nees, f.nis


@pytest.mark.parametrize("loss, jitter_steps, share_inside", [
    (0.0, 0, 0.9),
    # 20 % of the samples and poses lost, the rest delayed 0-20 ms and so reordered (issue 18's
    # link): lost samples interpolated, late ones put back in order, poses fused at their time.
    # Measured: 84 % of steps inside, mean NEES 17.5 for 15 (the gaps' noise is modelled to
    # first order); before, a lost sample moved the pose's fusion a period off: mean ~280
    (0.2, 5, 0.8),
])
def test_nees_and_nis_inside_chi_square_bounds(loss, jitter_steps, share_inside):
    noise = EskfNoise()
    runs = 8
    results = [run(seed, 8.0, noise, loss, jitter_steps) for seed in range(runs)]
    steps = min(len(r[0]) for r in results)
    avg_nees = np.mean([[r[0][i][0] for i in range(steps)] for r in results], axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 15 * runs) / runs
    inside = np.mean((avg_nees > lo) & (avg_nees < hi))
    assert inside > share_inside, (f"only {inside:.0%} of steps inside [{lo:.1f}, {hi:.1f}], "
                                   f"mean NEES {avg_nees.mean():.1f}")
    assert avg_nees.mean() < hi
    nis = np.concatenate([r[1][10:] for r in results])
    lo_n, hi_n = chi2.ppf([0.025, 0.975], 6 * len(nis)) / len(nis)
    assert lo_n < nis.mean() < hi_n, f"mean NIS {nis.mean():.2f} outside [{lo_n:.2f}, {hi_n:.2f}]"
    pos_rms = math.sqrt(np.mean([np.sum(e**2) for r in results for _, e in r[0]]))
    assert pos_rms < 2e-3  # with 1 mm mocap


def test_delayed_poses_are_fused_at_their_capture_time():
    """The same poses delivered late (within the horizon) or on time give the same accuracy."""
    noise = EskfNoise()
    global LATENCY_STEPS
    saved = LATENCY_STEPS
    try:
        LATENCY_STEPS = 0
        on_time, _ = run(3, 3.0, noise)
        LATENCY_STEPS = 3
        late, _ = run(3, 3.0, noise)
    finally:
        LATENCY_STEPS = saved
    # compare once both have fused the same measurements (latency only shifts when they arrive)
    a = np.array([e for _, e in on_time[-100:-10]])
    b = np.array([e for _, e in late[-100:-10]])
    assert np.abs(a).max() < 5e-3 and np.abs(b).max() < 5e-3
    assert np.sqrt(np.mean(b**2)) < 1.5 * np.sqrt(np.mean(a**2)) + 1e-4


def test_a_reordered_link_gives_the_samples_back_in_time_order():
    """A sample that arrives after newer ones is integrated at its time while the filter has not
    passed it, and refused (counted) once it has; a pose waits for the samples before it."""
    noise = EskfNoise()
    f = Eskf(noise, delay_s=0.012, imu_period_s=DT)
    level = np.array([0.0, 0.0, 9.80665])
    f.update(PoseMeasurement(0.0, 1, 0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 1e-6, 1e-6))
    for k in (1, 2, 4, 5, 3):  # 3 comes late, still ahead of the horizon
        f.predict(ImuSample(k * DT, level, np.zeros(3)))
    assert f.late["imu"] == 0
    assert f.update(PoseMeasurement(0.022, 1, 0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 1e-6, 1e-6)) is None  # waits
    for k in range(6, 12):
        f.predict(ImuSample(k * DT, level, np.zeros(3)))
    assert len(f.nis) == 1  # fused once the horizon passed 22 ms
    f.predict(ImuSample(1 * DT, level, np.zeros(3)))  # long behind the horizon
    assert f.late["imu"] == 1
    assert f.update(PoseMeasurement(0.001, 1, 0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 1e-6, 1e-6)) is None
    assert f.late["pose"] == 1
