"""Post-flight evaluation of paper 002's flights, one run and the comparison (tables 2-3, figs.
2-3 and 5-9).

Inputs: `truth_arms.csv` (per vehicle: the joints' link and motor angles, the motors'
torques, the rod's contact force on the pad, the pad's and the rod's positions, NED),
`truth.csv` (the vehicles), `companion.csv` (the references, the pads' measured push and
desired pose) and the manifests (the paper's t = 0, the mission's configuration).

The step (§3.1), per joint, from the physics' joint angles with t from the step: the step
size A = q_target - q(0); mp_percent the overshoot beyond the target in % of |A|; ts_s the
last instant the angle is outside +-SETTLE_BAND of |A| around the target (the run's length:
it did not settle); after t = 3 s (the paper's window), rmse_deg and me_deg (the largest
|q - q_target|).

The transport (§3.2), per arm: contact_force_mean_n and contact_force_rms_error_n, the mean
of |F_n| and the RMS of |F_n| - F_d over the paper's 15 s (F_n the rod's contact force on the
pad along the rod's axis, MuJoCo's);
contact_force_settling_s, from the start of the grip, the last instant |F_n - F_d| exceeds
FORCE_BAND of F_d (the window's length: it never settled there); ee_rms_error_m, the RMS of the pad's (x, z) from its desired pose
(body frame, the companion's); position_me_m, each vehicle's largest distance from its
reference; rod_dropped (and rod_dropped_t_s, paper's t) when the rod's centre is more than
DROP_M from the midpoint of the pads (held, it is there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.logs import columns, ned_to_enu, rows_by_sysid
from gcs.manifests import RunManifests
from gcs.plotting import grid_and_legend, pyplot, save

METHODS = ("nftsm", "pid", "smc")
SETTLE_BAND = 0.02
METRIC_AFTER_S = 3.0
FORCE_BAND = 0.1
DROP_M = 0.05


@dataclass(frozen=True)
class ArmTrack:
    sysid: int
    t_s: np.ndarray  # paper's t
    q_rad: np.ndarray  # (K, n)
    tau_n_m: np.ndarray  # (K, n)
    contact_n: np.ndarray  # (K, 3) the rod's force on the pad, NED
    tool_ned_m: np.ndarray  # (K, 3)
    rod_ned_m: np.ndarray  # (K, 3), nan without a rod
    vehicle_enu_m: np.ndarray  # (K, 3)
    reference_enu_m: np.ndarray  # (K, 3), the companion's, at the truth's times
    ee_m: np.ndarray  # (K, 2) the pad's (x, z) in the body, measured
    ee_d_m: np.ndarray  # (K, 2) its desired


@dataclass(frozen=True)
class DualArmRun:
    name: str
    task: str
    target_rad: np.ndarray
    contact_force_n: float
    arms: list[ArmTrack]


def load_run(out_dir: Path, run: RunManifests) -> DualArmRun:
    mission, t0 = run.mission, run.trajectory_t0_s
    flown = run.companion["mission"]  # the mission's times, as the companion recorded them
    window = (float(flown.get("grip_t0_s", t0)), float(flown["end_s"]))
    arms_rows, truth_rows = rows_by_sysid(out_dir / "truth_arms.csv"), rows_by_sysid(out_dir / "truth.csv")
    companion = rows_by_sysid(out_dir / "companion.csv")
    tracks = []
    for sysid, rows in sorted(arms_rows.items()):
        n = sum(1 for k in rows[0] if k.startswith("q_rad_"))
        a = columns(rows, "t_s", *(f"q_rad_{j + 1}" for j in range(n)), *(f"tau_n_m_{j + 1}" for j in range(n)),
                    "fc_x_ned_n", "fc_y_ned_n", "fc_z_ned_n", "tool_x_ned_m", "tool_y_ned_m", "tool_z_ned_m",
                    "rod_x_ned_m", "rod_y_ned_m", "rod_z_ned_m")
        a = a[(a[:, 0] >= window[0]) & (a[:, 0] <= window[1])]
        v = columns(truth_rows[sysid], "t_s", "x_ned_m", "y_ned_m", "z_ned_m")
        c = columns([r for r in companion[sysid] if r["phase"] == "mission"], "t_s", "ref_x_m", "ref_y_m", "ref_z_m",
                    "ee_x_m", "ee_z_m", "ee_xd_m", "ee_zd_m")
        at = lambda table, col: np.interp(a[:, 0], table[:, 0], table[:, col])  # noqa: E731
        k = 1 + 2 * n
        tracks.append(ArmTrack(sysid, a[:, 0] - t0, a[:, 1:1 + n], a[:, 1 + n:k], a[:, k:k + 3], a[:, k + 3:k + 6],
                               a[:, k + 6:k + 9], ned_to_enu(np.column_stack([at(v, 1), at(v, 2), at(v, 3)])),
                               np.column_stack([at(c, 1), at(c, 2), at(c, 3)]),
                               np.column_stack([at(c, 4), at(c, 5)]), np.column_stack([at(c, 6), at(c, 7)])))
    return DualArmRun(run.method, mission["task"], np.array(mission["step_target_rad"], float),
                      float(mission["contact_force_n"]), tracks)


def step_metrics(t: np.ndarray, q: np.ndarray, target: float) -> dict:
    """Table 2 (mp_percent, ts_s) and table 3 (rmse_deg, me_deg) for one joint's step."""
    A = target - q[0]
    y = (q - q[0]) / A
    outside = np.abs(q - target) > SETTLE_BAND * abs(A)
    e = np.degrees(q[t >= METRIC_AFTER_S] - target)
    return {"mp_percent": round(float(max(0.0, y.max() - 1.0) * 100.0), 3),
            "ts_s": round(float(t[outside][-1]) if outside.any() else 0.0, 3),
            "rmse_deg": round(float(np.sqrt(np.mean(e**2))), 4) if len(e) else None,
            "me_deg": round(float(np.abs(e).max()), 4) if len(e) else None}


def _force_metrics(arm: ArmTrack, F_d: float) -> dict:
    F = np.abs(arm.contact_n[:, 0])  # along the rod's axis (north): the pad's normal force
    paper = arm.t_s >= 0.0
    outside = np.abs(F - F_d) > FORCE_BAND * F_d
    start = arm.t_s[0]
    ee = np.linalg.norm(arm.ee_m[paper] - arm.ee_d_m[paper], axis=1)
    return {"contact_force_mean_n": round(float(np.mean(F[paper])), 3),
            "contact_force_rms_error_n": round(float(np.sqrt(np.mean((F[paper] - F_d) ** 2))), 4),
            "contact_force_settling_s": round(float(arm.t_s[outside][-1] - start) if outside.any() else 0.0, 3),
            "ee_rms_error_m": round(float(np.sqrt(np.nanmean(ee**2))), 5),
            "position_me_m": round(float(np.linalg.norm(arm.vehicle_enu_m - arm.reference_enu_m, axis=1).max()), 4)}


def metrics(run: DualArmRun) -> dict:
    if run.task == "step":
        arm = run.arms[0]
        return {"joints": [step_metrics(arm.t_s, arm.q_rad[:, j], float(run.target_rad[j]))
                           for j in range(arm.q_rad.shape[1])]}
    between = np.mean([a.tool_ned_m for a in run.arms], axis=0)
    rod = run.arms[0]
    below = np.linalg.norm(rod.rod_ned_m - between, axis=1) > DROP_M
    return {"rod_dropped": bool(below.any()),
            "rod_dropped_t_s": round(float(rod.t_s[below][0]), 3) if below.any() else None,
            "arms": {str(a.sysid): _force_metrics(a, run.contact_force_n) for a in run.arms}}


def table(results: dict[str, dict]) -> str:
    """Tables 2-3 (the step) or the transport's table, one row per controller."""
    first = next(iter(results.values()))
    if "joints" in first:
        n = len(first["joints"])
        head = " | ".join(f"q{j + 1} Mp | q{j + 1} ts | e{j + 1} RMSE | e{j + 1} ME" for j in range(n))
        lines = [f"| controller | {head} |", "|---" * (1 + 4 * n) + "|"]
        for name, m in results.items():
            cells = " | ".join(f"{j['mp_percent']:.2f} % | {j['ts_s']:.2f} s | {j['rmse_deg']:.3f} deg | {j['me_deg']:.3f} deg"
                               for j in m["joints"])
            lines.append(f"| {name} | {cells} |")
        return "\n".join(lines)
    lines = ["| controller | arm | mean force | force RMS error | force settling | pad RMS error | vehicle ME | rod |",
             "|---|---|---|---|---|---|---|---|"]
    for name, m in results.items():
        rod = f"dropped at t = {m['rod_dropped_t_s']} s" if m["rod_dropped"] else "held"
        for sysid, a in m["arms"].items():
            lines.append(f"| {name} | {sysid} | {a['contact_force_mean_n']:.2f} N | {a['contact_force_rms_error_n']:.3f} N "
                         f"| {a['contact_force_settling_s']:.2f} s "
                         f"| {1000 * a['ee_rms_error_m']:.2f} mm | {a['position_me_m']:.3f} m | {rod} |")
    return "\n".join(lines)


def plot(runs: list[DualArmRun], out_dir: Path) -> None:
    """The step: fig. 2 (joint angles) and fig. 3 (torques), the controllers overlaid. The
    transport: fig. 5 (the rod's and the vehicles' paths), 6 (contact forces), 7 (the pads'
    x and z against their desired), 8 (joint angles), 9 (torques) per arm."""
    plt = pyplot()

    def per_joint(name: str, series, unit: str, title: str, arm_index: int = 0):
        n = runs[0].arms[arm_index].q_rad.shape[1]
        fig, axes = plt.subplots(n, 1, figsize=(9, 2.4 * n), sharex=True)
        for run in runs:
            arm = run.arms[arm_index]
            for j, a in enumerate(axes):
                a.plot(arm.t_s, series(arm)[:, j], lw=1, label=run.name)
        for j, a in enumerate(axes):
            a.set_ylabel(f"joint {j + 1} [{unit}]")
        grid_and_legend(axes)
        axes[0].set_title(title)
        axes[-1].set_xlabel("t [s] (paper's)")
        save(fig, out_dir / name, 90)

    if runs[0].task == "step":
        per_joint("dual_arm_joints.png", lambda a: np.degrees(a.q_rad), "deg", "fig. 2: joint angles")
        per_joint("dual_arm_torques.png", lambda a: a.tau_n_m, "N m", "fig. 3: motor torques")
        return
    for k in range(len(runs[0].arms)):
        per_joint(f"dual_arm_joints_{k + 1}.png", lambda a: np.degrees(a.q_rad), "deg", f"fig. 8: arm {k + 1}'s joints", k)
        per_joint(f"dual_arm_torques_{k + 1}.png", lambda a: a.tau_n_m, "N m", f"fig. 9: arm {k + 1}'s torques", k)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6))
    for run in runs:
        rod = ned_to_enu(run.arms[0].rod_ned_m)
        axes[0].plot(rod[:, 1], rod[:, 2], lw=1, label=f"rod ({run.name})")
        for arm in run.arms:
            axes[1].plot(arm.vehicle_enu_m[:, 1], arm.vehicle_enu_m[:, 2], lw=1, label=f"{arm.sysid} ({run.name})")
            axes[1].plot(arm.reference_enu_m[:, 1], arm.reference_enu_m[:, 2], "k:", lw=0.8)
    axes[0].set_title("fig. 5: the rod's centre (a) and the vehicles (b), north-up plane")
    for a in axes:
        a.set_xlabel("north [m]")
        a.set_ylabel("up [m]")
    grid_and_legend(axes)
    save(fig, out_dir / "dual_arm_paths.png", 90)
    fig, axes = plt.subplots(len(runs[0].arms), 1, figsize=(9, 5), sharex=True)
    for run in runs:
        for a, arm in zip(axes, run.arms):
            a.plot(arm.t_s, np.abs(arm.contact_n[:, 0]), lw=1, label=f"{arm.sysid} ({run.name})")
    for a in axes:
        a.axhline(runs[0].contact_force_n, color="k", ls=":", lw=0.8)
        a.set_ylabel("contact force [N]")
    grid_and_legend(axes)
    axes[0].set_title("fig. 6: the rod's normal force on each pad (MuJoCo's), F_d dotted")
    axes[-1].set_xlabel("t [s] (paper's)")
    save(fig, out_dir / "dual_arm_contact.png", 90)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for run in runs:
        for arm in run.arms:
            for i, a in enumerate((axes[1], axes[0])):  # (a) z, (b) x
                line = a.plot(arm.t_s, arm.ee_m[:, i], lw=1, label=f"{arm.sysid} ({run.name})")[0]
                a.plot(arm.t_s, arm.ee_d_m[:, i], ":", lw=0.8, color=line.get_color())
    axes[0].set_ylabel("pad z in the body [m]")
    axes[1].set_ylabel("pad x in the body [m]")
    grid_and_legend(axes)
    axes[0].set_title("fig. 7: the pads' (x, z), desired dotted")
    axes[-1].set_xlabel("t [s] (paper's)")
    save(fig, out_dir / "dual_arm_pads.png", 90)
