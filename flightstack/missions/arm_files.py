"""The arm files (`configs/arms/*.toml`) the arm missions read: where one is, and the check of a
mission's per-joint fields against it (paper 003's manipulator, paper 002's dual arms)."""

from __future__ import annotations

from pathlib import Path

from flightstack.estimation import cog

CONFIGS_DIR = Path(__file__).resolve().parents[2] / "configs"


def arm_path(name: str, scenario_dir: Path) -> Path:
    """configs/arms/<name>.toml beside the scenario's folder, else the project's."""
    beside = scenario_dir.parent / "arms" / f"{name}.toml"
    return beside if beside.exists() else CONFIGS_DIR / "arms" / f"{name}.toml"


def checked_arm_file(cfg, per_joint: tuple[str, ...], scenario_dir: Path) -> Path:
    """cfg.arm_model's file, which must exist, and every field named in per_joint listing one
    number per joint of that arm; a ValueError names what is wrong."""
    path = arm_path(cfg.arm_model, scenario_dir)
    if not path.exists():
        raise ValueError(f"arm_model = {cfg.arm_model!r}: no such arm file {path}")
    n = cog.load_arm(path).n_joints
    for name in per_joint:
        if len(getattr(cfg, name)) != n:
            raise ValueError(f"{name} must list {n} numbers (one per joint of {cfg.arm_model})")
    return path
