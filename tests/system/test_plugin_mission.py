"""A mission from outside the package: declared here, registered with the companion's mission
registry, configured from a scenario file, flown by the companion against a real SITL."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from flightstack import config
from flightstack.control.base import Reference
from flightstack.missions import MissionBase, builtin_missions
from flightstack.reference import min_jerk
from flightstack.schema import ConfigError, Real, Schema, real
from gcs.report import load_tracks

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


class HopConfig(Schema):
    kind: Literal["hop"] = "hop"
    height_m: Real = real(1.0, ge=0.1, le=5.0, unit="m", doc="how far each vehicle climbs above its hold")
    move_s: Real = real(2.0, ge=0.5, le=20.0, unit="s")


class HopMission(MissionBase):
    """Every vehicle climbs height_m above where it holds and comes back down (min-jerk), then lands."""

    kind = "hop"
    Config = HopConfig

    def __init__(self, cfg: HopConfig, fleet, say):
        self.cfg = cfg
        self.holds: dict[int, Reference] = {}
        self.t0 = 0.0

    def start(self, vehicles, t0: float) -> float:
        self.holds = {v.index: v.hold for v in vehicles}
        self.t0 = t0
        self.end_s = t0 + 2.0 * self.cfg.move_s + 1.0
        return self.end_s

    def reference(self, i: int, t: float) -> Reference:
        hold, T = self.holds[i], self.cfg.move_s
        top = hold.position_enu_m + np.array([0.0, 0.0, self.cfg.height_m])
        tau = t - self.t0
        p, v, a = min_jerk(hold.position_enu_m, top, T, tau) if tau < T else min_jerk(top, hold.position_enu_m, T, tau - T)
        return Reference(p, v, a, hold.yaw_rad)


def test_a_mission_from_outside_flies_through_the_registry(sitl, tmp_path):
    from flightstack.node import Companion

    registry = builtin_missions().with_mission(HopMission)
    text = (ROOT / "configs" / "scenarios" / "formation3.toml").read_text()
    (tmp_path / "world.toml").write_text(text[: text.index("[companion]")])  # the SITL gets the world only
    doc = tomllib.loads(text)
    sim = sitl(str(tmp_path / "world.toml"), "--lockstep", "--truth-log", str(tmp_path / "truth.csv"), n=3)
    doc["companion"]["mission"] = {"kind": "hop", "height_m": 1.5}
    urls = [f"udpin://127.0.0.1:{sim.ports.onboard_remote + i}" for i in range(3)]
    cfg = config.parse(doc, "hop.toml", urls, f"udpin://127.0.0.1:{sim.ports.mocap_remote}", registry)
    assert isinstance(cfg.mission, HopConfig) and cfg.mission.height_m == 1.5
    with pytest.raises(ConfigError, match=r"companion\.mission\.kind = 'hop': must be one of"):
        config.parse(doc, "hop.toml", urls, None)  # without the plug-in the kind is unknown
    companion = Companion(cfg, tmp_path / "companion.csv", say=lambda text: None, registry=registry)
    try:
        assert companion.run(timeout_s=180) == 0, [a.failure for a in companion.agents]
    finally:
        companion.close()
    for track in load_tracks(tmp_path / "truth.csv", tmp_path / "companion.csv"):
        z = track.truth_enu[track.in_mission, 2]
        start = z[0]
        assert z.max() - start == pytest.approx(1.5, abs=0.15)  # climbed the hop and came back
        assert abs(z[-1] - start) < 0.15
