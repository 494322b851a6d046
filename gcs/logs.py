"""The run's CSV logs (truth.csv from the SITL, companion.csv from the companion) as arrays, and
the frames the reports convert between: truth is NED/FRD as the SITL logs it, the
companion's log and every plot ENU/FLU as the papers draw them."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def rows_by_sysid(path: Path) -> dict[int, list[dict[str, str]]]:
    """Every row of a log, grouped by its sysid column, in file order."""
    rows: dict[int, list[dict[str, str]]] = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            rows.setdefault(int(r["sysid"]), []).append(r)
    return rows


def columns(rows: list[dict[str, str]], *names: str) -> np.ndarray:
    """(K, len(names)) floats of the named columns (an empty cell is NaN)."""
    return np.array([[float(r[k] or "nan") for k in names] for r in rows]).reshape(-1, len(names))


def ned_to_enu(p: np.ndarray) -> np.ndarray:
    """(K, 3) NED positions or velocities as ENU."""
    return np.column_stack([p[:, 1], p[:, 0], -p[:, 2]])


def euler_zyx(q: np.ndarray) -> np.ndarray:
    """(K, 3) roll, pitch, yaw [rad] (ZYX) of (K, 4) quaternions (w, x, y, z)."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.column_stack([roll, pitch, yaw])


def enu_flu_to_ned_frd(q: np.ndarray) -> np.ndarray:
    """q_ned_frd = q_ned_enu (x) q_enu_flu (x) q_flu_frd, for (K, 4) arrays."""
    def mul(a, b):
        aw, ax, ay, az = a.T
        bw, bx, by, bz = b.T
        return np.column_stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                                aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])
    s = math.sqrt(0.5)
    q_ned_enu = np.tile([0.0, s, s, 0.0], (len(q), 1))  # NED <- ENU: swap x, y; flip z
    q_flu_frd = np.tile([0.0, 1.0, 0.0, 0.0], (len(q), 1))  # 180 deg about x
    return mul(mul(q_ned_enu, q), q_flu_frd)
