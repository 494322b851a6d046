"""Post-flight evaluation of a cable-suspended transport (paper 000 §4): the payload's tracking,
the cable tensions and angles, the vehicles' attitudes, and the plots of figs. 4-10.

Inputs: `truth.csv` (the SITL's truth: every vehicle's and the payload's state, world NED,
per vehicle the tension of its cables in `tension_n`, for the payload the ground's normal
force) and `companion.csv`, whose sysid-0 rows carry the payload's reference (ENU) while
it is carried (the plan and the hold after it, not the put-down). Tracking, tensions and
cable angles are evaluated over that window: after the lift-off, before the put-down. The
"settled" figures leave out its first `SETTLE_S`: the paper's initial payload position is
1.4 m from the first waypoint (ERRATA), which dominates a whole-run RMS. lift_off_t_s and
put_down_t_s are when the payload left and touched the ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.logs import columns, enu_flu_to_ned_frd, euler_zyx, ned_to_enu, rows_by_sysid
from gcs.plotting import grid_and_legend, pyplot, save

SETTLE_S = 2.0
PAYLOAD_REFERENCE_SYSID = 0


@dataclass(frozen=True)
class Truth:
    t_s: np.ndarray  # (K,)
    position_enu: dict[int, np.ndarray]  # sysid -> (K, 3)
    q_ned_frd: dict[int, np.ndarray]  # sysid -> (K, 4)
    tension_n: dict[int, np.ndarray]  # sysid -> (K,)


def load_truth_table(path: Path) -> Truth:
    arrays = {s: columns(rows, "t_s", "x_ned_m", "y_ned_m", "z_ned_m", "qw", "qx", "qy", "qz", "tension_n")
              for s, rows in rows_by_sysid(path).items()}
    t = next(iter(arrays.values()))[:, 0]
    n = min(len(a) for a in arrays.values())
    return Truth(t[:n], {s: ned_to_enu(a[:n, 1:4]) for s, a in arrays.items()},
                 {s: a[:n, 4:8] for s, a in arrays.items()}, {s: a[:n, 8] for s, a in arrays.items()})


def load_payload_reference(path: Path) -> tuple[np.ndarray, np.ndarray]:
    a = columns(rows_by_sysid(path).get(PAYLOAD_REFERENCE_SYSID, []), "t_s", "ref_x_m", "ref_y_m", "ref_z_m")
    return a[:, 0], a[:, 1:4]


def roll_pitch_deg(q: np.ndarray) -> np.ndarray:
    """(K, 2) roll and pitch (ZYX) of quaternions (K, 4) of body FRD in NED."""
    return np.degrees(euler_zyx(q)[:, 0:2])


def transport_metrics(truth: Truth, payload_sysid: int, vehicle_sysids: list[int], ref_t: np.ndarray,
                      ref_enu: np.ndarray) -> dict:
    p = truth.position_enu[payload_sysid]
    airborne = (truth.tension_n[payload_sysid] <= 0.0) & (p[:, 2] > 0.01)
    idx = np.nonzero(airborne)[0]
    out: dict = {"payload_sysid": payload_sysid}
    if len(ref_t):
        truth_at_ref = np.column_stack([np.interp(ref_t, truth.t_s, p[:, k]) for k in range(3)])
        err = np.linalg.norm(truth_at_ref - ref_enu, axis=1)
        settled = ref_t >= ref_t[0] + SETTLE_S
        out.update({
            "pos_rms_error_m": round(float(np.sqrt(np.mean(err**2))), 6),
            "pos_max_error_m": round(float(err.max()), 6),
            "pos_rms_error_settled_m": round(float(np.sqrt(np.mean(err[settled] ** 2))), 6),
            "pos_max_error_settled_m": round(float(err[settled].max()), 6),
        })
    if len(idx):
        out.update({"lift_off_t_s": round(float(truth.t_s[idx[0]]), 3),
                    "put_down_t_s": round(float(truth.t_s[idx[-1]]), 3)})
    carried = (truth.t_s >= ref_t[0]) & (truth.t_s <= ref_t[-1]) if len(ref_t) else np.zeros(len(truth.t_s), bool)
    if carried.any():
        window = carried
        T = np.column_stack([truth.tension_n[s][window] for s in vehicle_sysids])
        q = np.stack([truth.position_enu[s][window] - p[window] for s in vehicle_sysids], axis=1)
        q /= np.linalg.norm(q, axis=2, keepdims=True)
        iu = np.triu_indices(len(vehicle_sysids), 1)
        angle = np.degrees(np.arccos(np.clip(np.einsum("kid,kjd->kij", q, q)[:, iu[0], iu[1]].max(axis=1), -1, 1)))
        settled = truth.t_s[window] >= ref_t[0] + SETTLE_S
        out.update({
            "airborne_while_carried": bool(airborne[window].all()),
            "tension_min_n": round(float(T.min()), 4),
            "tension_max_n": round(float(T.max()), 4),
            "min_cable_angle_deg": round(float(angle.min()), 3),
            "min_cable_angle_settled_deg": round(float(angle[settled].min()), 3),
        })
    return out


def plot_transport(truth: Truth, payload_sysid: int, vehicle_sysids: list[int], ref_t: np.ndarray,
                   ref_enu: np.ndarray, vehicle_refs: dict[int, tuple[np.ndarray, np.ndarray]],
                   setpoints: dict[int, tuple[np.ndarray, np.ndarray]], out_dir: Path) -> list[Path]:
    """transport_3d.png, transport_errors.png, attitudes.png, tensions.png (paper 000 figs. 4-10)."""
    plt = pyplot()

    paths = []
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    p = truth.position_enu[payload_sysid]
    ax.plot(*p.T, "k", lw=2, label="payload")
    if len(ref_t):
        ax.plot(*ref_enu.T, "k--", lw=1, label="payload reference")
    for s in vehicle_sysids:
        ax.plot(*truth.position_enu[s].T, lw=1, label=f"sysid {s}")
    k = len(truth.t_s) // 2  # the cables at mid-run
    for s in vehicle_sysids:
        ax.plot(*np.column_stack([p[k], truth.position_enu[s][k]]), color="0.5", lw=0.8)
    ax.set(xlabel="east [m]", ylabel="north [m]", zlabel="up [m]", title="cooperative transport")
    ax.legend(fontsize=7)
    paths.append(out_dir / "transport_3d.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, (ax_p, ax_v) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    if len(ref_t):
        e = np.column_stack([np.interp(ref_t, truth.t_s, p[:, k]) for k in range(3)]) - ref_enu
        for k, name in enumerate("xyz"):
            ax_p.plot(ref_t, e[:, k] * 100, label=name)
    for s, (t, ref) in vehicle_refs.items():
        tp = truth.position_enu[s]
        e = np.column_stack([np.interp(t, truth.t_s, tp[:, k]) for k in range(3)]) - ref
        ax_v.plot(t, np.linalg.norm(e, axis=1) * 100, label=f"sysid {s}")
    ax_p.set(ylabel="payload error [cm]", title="payload tracking error (truth - reference)")
    ax_v.set(xlabel="t [s]", ylabel="|vehicle error| [cm]", title="vehicle tracking errors")
    grid_and_legend((ax_p, ax_v))
    paths.append(save(fig, out_dir / "transport_errors.png", 110))

    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for s in vehicle_sysids:
        rp = roll_pitch_deg(truth.q_ned_frd[s])
        line, = axes[0].plot(truth.t_s, rp[:, 0], lw=1, label=f"sysid {s}")
        axes[1].plot(truth.t_s, rp[:, 1], lw=1, color=line.get_color())
        if s in setpoints:
            t, q = setpoints[s]
            rp_d = roll_pitch_deg(enu_flu_to_ned_frd(q))
            axes[0].plot(t, rp_d[:, 0], "--", lw=0.8, color=line.get_color())
            axes[1].plot(t, rp_d[:, 1], "--", lw=0.8, color=line.get_color())
    axes[0].set(ylabel="roll [deg]", title="attitudes (solid) and setpoints (dashed), body FRD in NED")
    axes[1].set(xlabel="t [s]", ylabel="pitch [deg]")
    axes[0].legend(fontsize=7)
    for a in axes:
        a.grid(True)
    paths.append(save(fig, out_dir / "attitudes.png", 110))

    fig, ax = plt.subplots(figsize=(10, 4))
    for s in vehicle_sysids:
        ax.plot(truth.t_s, truth.tension_n[s], lw=1, label=f"cable of sysid {s}")
    ax.set(xlabel="t [s]", ylabel="tension [N]", title="cable tensions (truth)")
    ax.grid(True)
    ax.legend(fontsize=7)
    paths.append(save(fig, out_dir / "tensions.png", 110))
    return paths
