"""Post-flight evaluation: tracking and estimation errors from the run's logs, and plots.

Inputs, both written during the run:
- `truth.csv` from the SITL (`sitl run --truth-log`): the true state, world NED,
  kept for evaluation only (the companion never sees it);
- `companion.csv` from the companion (`flightstack run --log`): its estimate
  and reference, world ENU (x east, y north, z up).

Truth is converted to ENU, p_enu = (y_ned, x_ned, -z_ned), and interpolated
at the companion's log times. Tracking error: truth minus reference while the
mission flies; estimation error: truth minus estimate whenever an estimate exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.logs import columns, ned_to_enu, rows_by_sysid
from gcs.plotting import grid_and_legend, pyplot, save

#: the chi-squared distribution's 2.5 % and 97.5 % points for 3 degrees of freedom: the NEES's 95 %
#: band (scipy.stats.chi2.ppf, written out: importing scipy.stats took a second of every `gcs run`'s
#: start, before the SITL was even started; tests/unit/test_report.py checks them against it)
CHI2_3_95 = (0.21579528262389785, 9.348403604496148)


@dataclass(frozen=True)
class VehicleTrack:
    sysid: int
    t_s: np.ndarray
    phase: np.ndarray
    truth_enu: np.ndarray  # (n, 3), interpolated at t_s
    estimate_enu: np.ndarray
    reference_enu: np.ndarray
    position_var_m2: np.ndarray  # (n, 3), diagonal of the estimate's covariance
    nis: np.ndarray  # mean NIS of the mocap updates since the previous row (NaN: none)
    setpoint_q_enu_flu: np.ndarray  # (n, 4) the attitude setpoint sent

    @property
    def in_mission(self) -> np.ndarray:
        return self.phase == "mission"


def load_truth(path: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """sysid -> (t_s, positions ENU)."""
    arrays = {s: columns(rows, "t_s", "x_ned_m", "y_ned_m", "z_ned_m") for s, rows in rows_by_sysid(path).items()}
    return {s: (a[:, 0], ned_to_enu(a[:, 1:4])) for s, a in arrays.items()}


def load_tracks(truth_path: Path, companion_path: Path) -> list[VehicleTrack]:
    truth = load_truth(truth_path)
    rows = rows_by_sysid(companion_path)
    tracks = []
    for sysid in sorted(rows):
        if sysid not in truth:
            continue
        rs = rows[sysid]
        t = columns(rs, "t_s")[:, 0]
        tt, tp = truth[sysid]
        tracks.append(VehicleTrack(
            sysid=sysid,
            t_s=t,
            phase=np.array([r["phase"] for r in rs]),
            truth_enu=np.column_stack([np.interp(t, tt, tp[:, k]) for k in range(3)]),
            estimate_enu=columns(rs, "est_x_m", "est_y_m", "est_z_m"),
            reference_enu=columns(rs, "ref_x_m", "ref_y_m", "ref_z_m"),
            position_var_m2=columns(rs, "var_x_m2", "var_y_m2", "var_z_m2"),
            nis=columns(rs, "nis")[:, 0],
            setpoint_q_enu_flu=columns(rs, "sp_qw", "sp_qx", "sp_qy", "sp_qz"),
        ))
    return tracks


def _rms(e: np.ndarray) -> float:
    return float(math.sqrt(np.mean(np.sum(e * e, axis=1)))) if len(e) else float("nan")


def vehicle_metrics(track: VehicleTrack) -> dict:
    m = track.in_mission
    track_err = track.truth_enu[m] - track.reference_enu[m]
    est_err = track.truth_enu - track.estimate_enu
    dist = np.sqrt(np.sum(track_err * track_err, axis=1))
    # position NEES of the estimate against truth (3 dof): for a consistent filter ~95 % of the
    # samples fall inside the two-sided 95 % interval of chi-square(3)
    nees = np.sum(est_err * est_err / track.position_var_m2, axis=1)
    lo, hi = CHI2_3_95
    return {
        "sysid": track.sysid,
        "pos_rms_error_m": round(_rms(track_err), 6),
        "pos_max_error_m": round(float(dist.max()) if len(dist) else float("nan"), 6),
        "est_pos_rms_error_m": round(_rms(est_err), 6),
        "est_pos_nees_mean": round(float(np.mean(nees)), 4),
        "est_pos_nees_in_95": round(float(np.mean((nees > lo) & (nees < hi))), 4),
        "est_nis_mean": round(float(np.nanmean(track.nis)), 4),
        "mission_samples": int(m.sum()),
    }


def plot(tracks: list[VehicleTrack], out_dir: Path) -> list[Path]:
    """trajectories.png (top view and altitude) and errors.png (tracking and estimation)."""
    plt = pyplot()

    paths = []
    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(12, 5))
    for tr in tracks:
        line, = ax_xy.plot(tr.truth_enu[:, 0], tr.truth_enu[:, 1], label=f"sysid {tr.sysid} truth")
        m = tr.in_mission
        ax_xy.plot(tr.reference_enu[m, 0], tr.reference_enu[m, 1], "--", color=line.get_color(), label=f"sysid {tr.sysid} reference")
        ax_z.plot(tr.t_s, tr.truth_enu[:, 2], color=line.get_color(), label=f"sysid {tr.sysid} truth")
        ax_z.plot(tr.t_s[m], tr.reference_enu[m, 2], "--", color=line.get_color())
    ax_xy.set(xlabel="east [m]", ylabel="north [m]", title="trajectories (top view)", aspect="equal")
    ax_z.set(xlabel="t [s]", ylabel="up [m]", title="altitude")
    ax_xy.legend(fontsize=7)
    ax_xy.grid(True)
    ax_z.grid(True)
    paths.append(save(fig, out_dir / "trajectories.png", 110))

    fig, (ax_t, ax_e) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for tr in tracks:
        m = tr.in_mission
        e = tr.truth_enu - tr.reference_enu
        ax_t.plot(tr.t_s[m], np.sqrt(np.sum(e[m] ** 2, axis=1)) * 100, label=f"sysid {tr.sysid}")
        ee = tr.truth_enu - tr.estimate_enu
        ax_e.plot(tr.t_s, np.sqrt(np.sum(ee**2, axis=1)) * 1000, label=f"sysid {tr.sysid}")
    ax_t.set(ylabel="tracking error [cm]", title="|truth - reference| during the mission")
    ax_e.set(xlabel="t [s]", ylabel="estimation error [mm]", title="|truth - estimate|")
    grid_and_legend((ax_t, ax_e))
    paths.append(save(fig, out_dir / "errors.png", 110))
    return paths
