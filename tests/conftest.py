"""Shared fixtures: paths to the shipped configuration."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def configs_dir() -> Path:
    return ROOT / "configs"
