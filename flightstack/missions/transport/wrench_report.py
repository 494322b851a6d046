"""`flightstack wrench CONFIG.toml`: paper 000 §1.2-1.3 for a transport scenario.

Prints the tension margin gamma (the distance of the payload's gravity wrench from the
boundary of the effective wrench space, eq. 10-11, negative when outside) for the
configured cable directions, vehicles and tension bounds, and the carriable payload mass
range; then, as figs. 2-3 do, the heaviest payload against the cables' out-of-plane angle
(N cables evenly spread in azimuth) and against the formation's acceleration (horizontal
and vertical), as tables and, with --out, as plots (wrench_elevation.png,
wrench_acceleration.png) and wrench.json.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightstack.missions.transport.config import TransportConfig
from flightstack.planning import wrench

ELEVATIONS_DEG = np.arange(10.0, 85.0 + 1e-9, 5.0)  # at 90 the cables are parallel: a flat hull
ACCELERATIONS_M_S2 = np.arange(0.0, 6.0 + 1e-9, 0.5)


@dataclass(frozen=True)
class WrenchAnalysis:
    n_cables: int
    payload_mass_kg: float
    elevation_deg: float  # the configured cables' mean out-of-plane angle
    margin_n: float  # gamma at rest
    mass_range_kg: tuple[float, float]
    heaviest_by_elevation_kg: np.ndarray  # over ELEVATIONS_DEG
    heaviest_by_horizontal_acc_kg: np.ndarray  # over ACCELERATIONS_M_S2, along x
    heaviest_by_vertical_acc_kg: np.ndarray  # over ACCELERATIONS_M_S2, upwards


def analyse(m: TransportConfig) -> WrenchAnalysis:
    Q = np.asarray(m.initial_directions, float)
    n = len(Q)
    bounds = (m.vehicle_mass_kg, m.thrust_max_n, m.tension_min_n)
    space = wrench.configuration_space(Q, *bounds, T_cap_n=m.tension_max_n)
    gravity = wrench.GRAVITY_M_S2 * wrench.E3
    azimuths = np.arctan2(Q[:, 1], Q[:, 0])

    def spread(theta_rad):
        return np.array([wrench.cable_direction(g, theta_rad) for g in azimuths])

    def heaviest(Qs, acc):
        return wrench.heaviest_payload_kg(Qs, *bounds, acc, T_cap_n=m.tension_max_n)

    return WrenchAnalysis(
        n_cables=n,
        payload_mass_kg=m.payload_mass_kg,
        elevation_deg=float(np.degrees(np.mean(np.arcsin(np.clip(Q[:, 2], -1.0, 1.0))))),
        margin_n=space.margin(m.payload_mass_kg * gravity),
        mass_range_kg=space.mass_range_kg(gravity),
        heaviest_by_elevation_kg=np.array([heaviest(spread(math.radians(e)), None) for e in ELEVATIONS_DEG]),
        heaviest_by_horizontal_acc_kg=np.array([heaviest(Q, np.array([a, 0.0, 0.0])) for a in ACCELERATIONS_M_S2]),
        heaviest_by_vertical_acc_kg=np.array([heaviest(Q, np.array([0.0, 0.0, a])) for a in ACCELERATIONS_M_S2]),
    )


def _kg(mass: float) -> str:
    return f"{mass:7.3f}" if math.isfinite(mass) else "   none"  # no payload keeps every cable taut


def print_analysis(name: str, a: WrenchAnalysis) -> None:
    lo, hi = a.mass_range_kg
    print(f"{name}: {a.n_cables} cables at {a.elevation_deg:.1f} deg elevation, payload {a.payload_mass_kg:g} kg")
    print(f"tension margin gamma at rest: {a.margin_n:.3f} N ({'inside' if a.margin_n >= 0 else 'OUTSIDE'}"
          f" the effective wrench space)")
    print(f"carriable payload at rest: {lo:.3f} .. {hi:.3f} kg (below: a cable cannot keep T_min; above: "
          "a vehicle runs out of thrust)")
    print("heaviest payload [kg] by out-of-plane angle (cables evenly spread, at rest):")
    for e, mass in zip(ELEVATIONS_DEG, a.heaviest_by_elevation_kg):
        print(f"  {e:5.1f} deg  {_kg(mass)}")
    print("heaviest payload [kg] by acceleration [m/s^2]:   horizontal   vertical")
    for acc, h, v in zip(ACCELERATIONS_M_S2, a.heaviest_by_horizontal_acc_kg, a.heaviest_by_vertical_acc_kg):
        print(f"  {acc:4.1f}                                   {_kg(h)}    {_kg(v)}")


def write_outputs(out: Path, name: str, a: WrenchAnalysis) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)

    def figure(file, x, curves, xlabel, title, configured=None):
        fig, ax = plt.subplots(figsize=(6, 4))
        for y, style, label in curves:
            ax.plot(x, y, style, label=label)
        if configured is not None:
            ax.axvline(configured, color="grey", ls="--", label="configured")
        ax.axhline(a.payload_mass_kg, color="tab:red", ls=":", label="payload")
        ax.set(xlabel=xlabel, ylabel="heaviest payload [kg]", title=f"{name}: {title}")
        ax.grid(True)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / file, dpi=100)
        plt.close(fig)

    figure("wrench_elevation.png", ELEVATIONS_DEG, [(a.heaviest_by_elevation_kg, "o-", None)],
           "cable out-of-plane angle [deg]", "carriable mass vs cable angle (fig. 2)", a.elevation_deg)
    figure("wrench_acceleration.png", ACCELERATIONS_M_S2,
           [(a.heaviest_by_horizontal_acc_kg, "o-", "horizontal"), (a.heaviest_by_vertical_acc_kg, "s-", "vertical")],
           "formation acceleration [m/s^2]", "carriable mass vs acceleration (fig. 3)")
    summary = {
        "scenario": name, "n_cables": a.n_cables, "payload_mass_kg": a.payload_mass_kg,
        "elevation_deg": round(a.elevation_deg, 3), "margin_n": round(a.margin_n, 6),
        "mass_range_kg": [round(float(x), 6) for x in a.mass_range_kg],
        "elevations_deg": ELEVATIONS_DEG.tolist(), "heaviest_by_elevation_kg": np.round(a.heaviest_by_elevation_kg, 6).tolist(),
        "accelerations_m_s2": ACCELERATIONS_M_S2.tolist(),
        "heaviest_by_horizontal_acc_kg": np.round(a.heaviest_by_horizontal_acc_kg, 6).tolist(),
        "heaviest_by_vertical_acc_kg": np.round(a.heaviest_by_vertical_acc_kg, 6).tolist(),
    }
    (out / "wrench.json").write_text(json.dumps(summary, indent=2) + "\n")
