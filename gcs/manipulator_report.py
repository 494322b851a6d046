"""Post-flight evaluation of paper 003's flight, one run and the comparison (table 3, figs. 4-7).

Inputs: `truth.csv` (the vehicle, sysid 1: pose, the rotors' torques, the system's centre of
gravity in the body frame FRD and the external roll torque), `companion.csv` (the reference
and the companion's centre-of-gravity estimate, body z-up) and the run manifests (when the
paper's t = 0 was, the mission's resolved configuration, the disturbance's time). The
window is the paper's t = 0 .. duration_s.

Definitions (docs/manipulator.md), for three signals: the position error |xi - xi_d| [m], the
attitude error (the angle between the vehicle's attitude and the companion's setpoint)
[rad], the rotors' roll and pitch torque |(tau_x, tau_y)| [N m]. Amplitude: over the whole
window, the signal's largest value (the torque's: its largest departure from its mean over
the last 5 s). Settling time: after the disturbance (§5.3, the scenario's first
[[disturbances]]; the window's start if it has none), over RESPONSE_S, the last instant the
signal is farther than SETTLE_SHARE of its excursion there (and than its noise floor) from
its mean over the response's last 5 s, measured from the disturbance; RESPONSE_S means it
did not settle. pos_rms_error_m: RMS of the position error. cog_est_rms_error_m: RMS of
|r_G estimated - r_G true|. A run has diverged when the vehicle tilts past
DIVERGED_TILT_DEG: diverged and diverged_t_s (paper's t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.logs import columns, enu_flu_to_ned_frd, euler_zyx, ned_to_enu, rows_by_sysid
from gcs.manifests import RunManifests
from gcs.plotting import pyplot, save

VEHICLE_SYSID = 1
METHODS = ("uncompensated", "compensated", "compensated_unfiltered")
SETTLE_SHARE = 0.1
RESPONSE_S = 20.0
FLOORS = {"attitude": 0.005, "torque": 0.005, "position": 0.05}  # rad, N m, m
DIVERGED_TILT_DEG = 60.0


@dataclass(frozen=True)
class ManipulatorRun:
    name: str
    t_s: np.ndarray  # paper's t
    position_enu: np.ndarray  # (K, 3)
    euler_rad: np.ndarray  # (K, 3) roll, pitch, yaw (FRD in NED)
    torque_frd_nm: np.ndarray  # (K, 3)
    cog_true_frd_m: np.ndarray  # (K, 3)
    reference_enu: np.ndarray  # (K, 3), the companion's, at the truth's times
    cog_est_frd_m: np.ndarray  # (K, 3)
    attitude_error_rad: np.ndarray  # (K,)
    t_disturbance_s: float  # paper's t (0 without a disturbance)
    compensation_nm: np.ndarray  # (K, 4): roll, pitch before Q(s), then as applied


def load_run(out_dir: Path, run: RunManifests) -> ManipulatorRun:
    name, t0, T = run.method, run.trajectory_t0_s, float(run.mission["duration_s"])
    keys = ("t_s", "x_ned_m", "y_ned_m", "z_ned_m", "qw", "qx", "qy", "qz", "tau_x_frd_nm", "tau_y_frd_nm",
            "tau_z_frd_nm", "cog_x_frd_m", "cog_y_frd_m", "cog_z_frd_m", "comp_raw_x_nm", "comp_raw_y_nm",
            "comp_x_nm", "comp_y_nm")
    v = columns(rows_by_sysid(out_dir / "truth.csv")[VEHICLE_SYSID], *keys)
    keep = (v[:, 0] >= t0) & (v[:, 0] <= t0 + T)
    v = v[keep]
    flown = [r for r in rows_by_sysid(out_dir / "companion.csv")[VEHICLE_SYSID] if r["phase"] == "mission"]
    c = columns(flown, "t_s", "ref_x_m", "ref_y_m", "ref_z_m", "cog_x_flu_m", "cog_y_flu_m", "cog_z_flu_m",
                "sp_qw", "sp_qx", "sp_qy", "sp_qz")
    interp = lambda col: np.interp(v[:, 0], c[:, 0], c[:, col])  # noqa: E731
    reference = np.column_stack([interp(1), interp(2), interp(3)])
    cog_est = np.column_stack([interp(4), -interp(5), -interp(6)])  # FLU -> FRD
    # the setpoint held since the last logged row, in NED/FRD: the angle to the truth's attitude
    k = np.clip(np.searchsorted(c[:, 0], v[:, 0], side="right") - 1, 0, len(c) - 1)
    q_sp = enu_flu_to_ned_frd(c[k, 7:11])
    dot = np.abs(np.sum(q_sp * v[:, 4:8], axis=1)) / np.linalg.norm(q_sp, axis=1)
    attitude_error = 2.0 * np.arccos(np.clip(dot, -1.0, 1.0))
    dist = [t - t0 for t in run.disturbance_starts_s]
    t_d = dist[0] if dist and 0.0 <= dist[0] <= T else 0.0
    return ManipulatorRun(name, v[:, 0] - t0, ned_to_enu(v[:, 1:4]), euler_zyx(v[:, 4:8]),
                          v[:, 8:11], v[:, 11:14], reference, cog_est, attitude_error, t_d, v[:, 14:18])


def _settling(t: np.ndarray, s: np.ndarray, t_d: float, floor: float) -> float:
    w = (t >= t_d) & (t <= t_d + RESPONSE_S)
    tw, sw = t[w], s[w]
    final = sw[tw >= tw[-1] - 5.0].mean()
    excursion = float(np.abs(sw - final).max())
    outside = np.abs(sw - final) > max(SETTLE_SHARE * excursion, floor)
    return float(tw[outside][-1] - t_d) if outside.any() else 0.0


def metrics(run: ManipulatorRun) -> dict:
    tilt = np.degrees(np.hypot(run.euler_rad[:, 0], run.euler_rad[:, 1]))
    lost = np.flatnonzero(tilt > DIVERGED_TILT_DEG)
    e = np.linalg.norm(run.position_enu - run.reference_enu, axis=1)
    out = {
        "diverged": bool(len(lost)),
        "diverged_t_s": round(float(run.t_s[lost[0]]), 3) if len(lost) else None,
        "pos_rms_error_m": round(float(np.sqrt(np.mean(e**2))), 4),
        "attitude_max_tilt_deg": round(float(tilt.max()), 3),
        "cog_est_rms_error_m": round(float(np.sqrt(np.mean(np.sum((run.cog_est_frd_m - run.cog_true_frd_m) ** 2,
                                                                    axis=1)))), 5),
    }
    if not len(lost):
        t = run.t_s
        torque = np.hypot(run.torque_frd_nm[:, 0], run.torque_frd_nm[:, 1])
        torque_amplitude = float(np.abs(torque - torque[t >= t[-1] - 5.0].mean()).max())
        attitude_amplitude = float(run.attitude_error_rad.max())
        t_d = run.t_disturbance_s
        out["position_settling_time_s"] = round(_settling(t, e, t_d, FLOORS["position"]), 3)
        out["attitude_amplitude_rad"] = round(attitude_amplitude, 5)
        out["attitude_settling_time_s"] = round(_settling(t, run.attitude_error_rad, t_d, FLOORS["attitude"]), 3)
        out["torque_amplitude_nm"] = round(torque_amplitude, 5)
        out["torque_settling_time_s"] = round(_settling(t, torque, t_d, FLOORS["torque"]), 3)
    return out


def table(results: dict[str, dict]) -> str:
    """Table 3: the disturbance response per method."""
    lines = ["| method | position settling | attitude amplitude | attitude settling | torque amplitude | torque settling "
             "| position RMS | CoG estimate RMS |", "|---|---|---|---|---|---|---|---|"]
    for name, m in results.items():
        if m["diverged"]:
            lines.append(f"| {name} | diverged at t = {m['diverged_t_s']} s | | | | | | |")
            continue
        lines.append(f"| {name} | {m.get('position_settling_time_s', math.nan):.2f} s "
                     f"| {m.get('attitude_amplitude_rad', math.nan):.4f} rad | {m.get('attitude_settling_time_s', math.nan):.2f} s "
                     f"| {m.get('torque_amplitude_nm', math.nan):.4f} N m | {m.get('torque_settling_time_s', math.nan):.2f} s "
                     f"| {m['pos_rms_error_m']:.3f} m | {m['cog_est_rms_error_m'] * 1000:.2f} mm |")
    return "\n".join(lines)


def plot(runs: list[ManipulatorRun], out_dir: Path) -> None:
    """Fig. 4 (the centre of gravity in the body frame), figs. 5-7 (tracking, attitude, torques),
    fig. 8 (the compensation before and after Q(s)); fig. 9 is the attitude plot of a comparison
    (compensated against compensated_unfiltered)."""
    plt = pyplot()

    def figure(name, rows, series, labels, title):
        fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True)
        for run in runs:
            for i, a in enumerate(axes):
                a.plot(run.t_s, series(run)[:, i], lw=1, label=run.name)
        for a, label in zip(axes, labels):
            a.set_ylabel(label)
            a.grid(True)
            a.legend(fontsize=7)
        axes[0].set_title(title)
        axes[-1].set_xlabel("t [s] (paper's)")
        save(fig, out_dir / name, 90)

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.8), sharex=True)
    run = runs[0]
    for i, (a, label) in enumerate(zip(axes, ("x_G", "y_G", "z_G"))):
        a.plot(run.t_s, 100 * run.cog_true_frd_m[:, i], "k", lw=1.5, label="truth")
        for r in runs:
            a.plot(r.t_s, 100 * r.cog_est_frd_m[:, i], "--", lw=1, label=f"estimate ({r.name})")
        a.set_ylabel(f"{label} [cm] (body FRD)")
        a.grid(True)
        a.legend(fontsize=7)
    axes[-1].set_xlabel("t [s] (paper's)")
    save(fig, out_dir / "cog_body.png", 90)
    figure("manipulator_tracking.png", 3, lambda r: r.position_enu - r.reference_enu, ("e_x [m]", "e_y [m]", "e_z [m]"),
           "tracking error (truth - reference, ENU)")
    figure("manipulator_attitude.png", 3, lambda r: np.degrees(r.euler_rad), ("roll [deg]", "pitch [deg]", "yaw [deg]"),
           "attitude")
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True)
    for run in runs:
        for i, (a, axis) in enumerate(zip(axes, ("roll", "pitch"))):
            line = a.plot(run.t_s, run.compensation_nm[:, i], ":", lw=1, label=f"{run.name}: before Q(s)")[0]
            a.plot(run.t_s, run.compensation_nm[:, 2 + i], lw=1, color=line.get_color(), label=f"{run.name}: applied")
            a.set_ylabel(f"{axis} compensation [N m]")
            a.grid(True)
            a.legend(fontsize=7)
    axes[-1].set_xlabel("t [s] (paper's)")
    save(fig, out_dir / "manipulator_compensation.png", 90)
    figure("manipulator_torques.png", 3, lambda r: r.torque_frd_nm, ("tau_x [N m]", "tau_y [N m]", "tau_z [N m]"),
           "rotor torques (body FRD)")
