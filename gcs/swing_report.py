"""Post-flight evaluation of paper 001's swing suppression, one run and the comparison.

Inputs: `truth.csv` (the vehicle, sysid 1, and its payload, world NED; the rotors' collective
thrust and body torques), `companion.csv` (sysid 1: the tracked reference ref_* (xi_D where
the correction acts), the uncorrected xi_r in xr_*, the swing estimate and its covariance)
and the run manifests (when the paper's t = 0 was, the mission's resolved configuration). The
window is the paper's t from 0 to duration_s (ERRATA: 20 s, over which the RMS is taken).

The swing angles from the truth, z-up ENU (paper 001 §1): with d = payload - vehicle,
theta_x = atan2(d_x, -d_z) (the cable's X-Z projection against -Z), theta_y = asin(d_y / |d|).
final_pos_error_m: |xi - xi_d| at the window's end, xi_d = start + A. swing_est_nees_mean:
the angles' NEES (2 dof) of the companion's estimate against the truth, at the logged rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.plotting import grid_and_legend, pyplot, save
from gcs.logs import columns, ned_to_enu, rows_by_sysid
from gcs.manifests import RunManifests

VEHICLE_SYSID = 1
METHODS = ("sliding_mode", "hierarchical", "correction")  # the order of the paper's tables


@dataclass(frozen=True)
class SwingRun:
    name: str
    t_s: np.ndarray  # paper's t, truth rows in the window
    position_enu: np.ndarray  # vehicle (K, 3)
    theta_deg: np.ndarray  # (K, 2) truth
    thrust_n: np.ndarray
    torque_frd_nm: np.ndarray  # (K, 3)
    log_t_s: np.ndarray  # paper's t, companion rows in the window
    reference: np.ndarray  # xi_r (L, 3)
    tracked: np.ndarray  # xi_D or xi_r (L, 3)
    theta_est_deg: np.ndarray  # (L, 2)
    nees: np.ndarray  # (L,)
    target: np.ndarray  # xi_d


def swing_angles_deg(d: np.ndarray) -> np.ndarray:
    n = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.degrees(np.column_stack([np.arctan2(n[:, 0], -n[:, 2]), np.arcsin(np.clip(n[:, 1], -1.0, 1.0))]))


def load_run(out_dir: Path, run: RunManifests) -> SwingRun:
    mission, payload, name = run.mission, run.payload_sysid, run.method
    t0, T = run.trajectory_t0_s, float(mission["duration_s"])
    truth = rows_by_sysid(out_dir / "truth.csv")
    v, p = (columns(truth[s], "t_s", "x_ned_m", "y_ned_m", "z_ned_m", "thrust_n", "tau_x_frd_nm", "tau_y_frd_nm",
                    "tau_z_frd_nm") for s in (VEHICLE_SYSID, payload))
    n = min(len(v), len(p))
    v, p = v[:n], p[:n]
    window = (v[:, 0] >= t0) & (v[:, 0] <= t0 + T)
    xi, payload = ned_to_enu(v[:, 1:4])[window], ned_to_enu(p[:, 1:4])[window]
    flown = [r for r in rows_by_sysid(out_dir / "companion.csv")[VEHICLE_SYSID] if r["phase"] == "mission"]
    log = columns(flown, "t_s", "xr_x_m", "xr_y_m", "xr_z_m", "ref_x_m", "ref_y_m", "ref_z_m", "theta_x_rad",
                  "theta_y_rad", "var_theta_x_rad2", "var_theta_y_rad2", "cov_theta_xy_rad2")
    log = log[(log[:, 0] >= t0) & (log[:, 0] <= t0 + T)]
    truth_theta = np.radians(swing_angles_deg(payload - xi))
    t_truth = v[window, 0]
    nees = []
    for row in log:
        k = min(int(np.searchsorted(t_truth, row[0])), len(t_truth) - 1)
        e = row[7:9] - truth_theta[k]
        P = np.array([[row[9], row[11]], [row[11], row[10]]])
        nees.append(float(e @ np.linalg.solve(P, e)))
    target = np.array(mission["start_m"]) + np.array(mission["amplitude_m"])
    return SwingRun(name, t_truth - t0, xi, np.degrees(truth_theta), v[window, 4], v[window, 5:8], log[:, 0] - t0,
                    log[:, 1:4], log[:, 4:7], np.degrees(log[:, 7:9]), np.array(nees), target)


def metrics(run: SwingRun) -> dict:
    th = run.theta_deg
    return {
        "theta_x_max_deg": round(float(np.abs(th[:, 0]).max()), 4),
        "theta_y_max_deg": round(float(np.abs(th[:, 1]).max()), 4),
        "theta_x_rms_deg": round(float(np.sqrt(np.mean(th[:, 0] ** 2))), 4),
        "theta_y_rms_deg": round(float(np.sqrt(np.mean(th[:, 1] ** 2))), 4),
        "final_pos_error_m": round(float(np.linalg.norm(run.position_enu[-1] - run.target)), 4),
        "swing_est_rms_error_deg": round(float(np.sqrt(np.mean(
            (run.theta_est_deg - th[np.minimum(np.searchsorted(run.t_s, run.log_t_s), len(th) - 1)]) ** 2))), 4),
        "swing_est_nees_mean": round(float(np.mean(run.nees)), 4),
        "window_s": round(float(run.t_s[-1] - run.t_s[0]), 3),
    }


def table(results: dict[str, dict]) -> str:
    """Tables 1-3 of the paper: max and RMS swing per method [deg]."""
    lines = ["| method | theta_x max | theta_y max | theta_x RMS | theta_y RMS | final position error |",
             "|---|---|---|---|---|---|"]
    for name, m in results.items():
        lines.append(f"| {name} | {m['theta_x_max_deg']:.3f} | {m['theta_y_max_deg']:.3f} | {m['theta_x_rms_deg']:.3f} "
                     f"| {m['theta_y_rms_deg']:.3f} | {m['final_pos_error_m'] * 100:.2f} cm |")
    return "\n".join(lines)


def plot(runs: list[SwingRun], out_dir: Path) -> None:
    """Figs. 2-4 (and 5-10): position and swing, control inputs, corrected vs reference."""
    plt = pyplot()

    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    for run in runs:
        for i, label in enumerate("xyz"):
            axes[i].plot(run.t_s, run.position_enu[:, i], lw=1, label=run.name)
        axes[3].plot(run.t_s, run.theta_deg[:, 0], lw=1, label=run.name)
        axes[4].plot(run.t_s, run.theta_deg[:, 1], lw=1, label=run.name)
    for i, label in enumerate("xyz"):
        axes[i].plot(runs[0].log_t_s, runs[0].reference[:, i], "k--", lw=0.8, label="xi_r")
        axes[i].set_ylabel(f"{label} [m]")
    axes[3].set_ylabel("theta_x [deg]")
    axes[4].set_ylabel("theta_y [deg]")
    axes[4].set_xlabel("t [s] (paper's)")
    grid_and_legend(axes)
    save(fig, out_dir / "swing_position_angles.png", 90)

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for run in runs:
        axes[0].plot(run.t_s, run.thrust_n, lw=1, label=run.name)
        for i in range(3):
            axes[i + 1].plot(run.t_s, run.torque_frd_nm[:, i], lw=0.8, label=run.name)
    for a, label in zip(axes, ("f [N]", "tau_1 [N m]", "tau_2 [N m]", "tau_3 [N m]")):
        a.set_ylabel(label)
        a.grid(True)
        a.legend(fontsize=7)
    axes[3].set_xlabel("t [s] (paper's); torques body FRD")
    save(fig, out_dir / "swing_inputs.png", 90)

    corrected = [r for r in runs if np.abs(r.tracked - r.reference).max() > 1e-9]
    if corrected:
        run = corrected[0]
        t = run.log_t_s
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        for order, (a, unit) in enumerate(zip(axes, ("m", "m/s", "m/s^2"))):
            r, d = run.reference, run.tracked
            for _ in range(order):
                r, d = np.gradient(r, t, axis=0), np.gradient(d, t, axis=0)
            for i, label in enumerate("xyz"):
                line = a.plot(t, d[:, i], lw=1, label=f"{label} corrected")[0]
                a.plot(t, r[:, i], "--", lw=0.8, color=line.get_color(), label=f"{label} reference")
            a.set_ylabel(f"{['position', 'velocity', 'acceleration'][order]} [{unit}]")
            a.grid(True)
            a.legend(fontsize=7, ncol=3)
        axes[2].set_xlabel("t [s] (paper's)")
        save(fig, out_dir / "swing_correction.png", 90)
