"""Validation helpers for TOML configuration tables.

Every reader takes the table, the key and a `where` prefix (file and table
path) so that an error names the bad field and the allowed range, e.g.::

    configs/vehicles/x.toml: mass_kg = -1.0 is out of range (allowed 0.01 .. 1000 kg)
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

_MISSING = object()


class ConfigError(ValueError):
    """A configuration file is invalid; the message names the field."""


def load_toml(path: Path, what: str) -> dict[str, Any]:
    """Read a TOML file; a missing or unparsable file is a ConfigError naming it."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what} file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def reject_unknown(table: dict[str, Any], allowed: set[str], where: str) -> None:
    """Refuse keys the schema does not know (typos must not pass silently)."""
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown field(s) {', '.join(unknown)} "
            f"(allowed: {', '.join(sorted(allowed))})"
        )


def _range_text(lo: float, hi: float, unit: str) -> str:
    suffix = f" {unit}" if unit else ""
    return f"allowed {lo:g} .. {hi:g}{suffix}"


def number(
    table: dict[str, Any],
    key: str,
    where: str,
    lo: float,
    hi: float,
    unit: str = "",
    default: Any = _MISSING,
) -> float:
    """A finite real number in [lo, hi]."""
    if key not in table:
        if default is _MISSING:
            raise ConfigError(f"{where}: missing field {key} ({_range_text(lo, hi, unit)})")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {key} = {value!r} is not a number ({_range_text(lo, hi, unit)})")
    value = float(value)
    if not math.isfinite(value) or not lo <= value <= hi:
        raise ConfigError(f"{where}: {key} = {value:g} is out of range ({_range_text(lo, hi, unit)})")
    return value


def integer(
    table: dict[str, Any],
    key: str,
    where: str,
    lo: int,
    hi: int,
    default: Any = _MISSING,
) -> int:
    """An integer in [lo, hi]."""
    if key not in table:
        if default is _MISSING:
            raise ConfigError(f"{where}: missing field {key} (allowed {lo} .. {hi})")
        return int(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{where}: {key} = {value!r} must be an integer in {lo} .. {hi}")
    return value


def vector(
    table: dict[str, Any],
    key: str,
    where: str,
    size: int,
    lo: float,
    hi: float,
    unit: str = "",
    default: Any = _MISSING,
) -> tuple[float, ...]:
    """A list of `size` finite numbers, each in [lo, hi]."""
    if key not in table:
        if default is _MISSING:
            raise ConfigError(f"{where}: missing field {key} (a list of {size} numbers)")
        return tuple(float(v) for v in default)
    value = table[key]
    if not isinstance(value, list) or len(value) != size:
        raise ConfigError(f"{where}: {key} = {value!r} must be a list of {size} numbers")
    items = {f"{key}[{i}]": v for i, v in enumerate(value)}
    return tuple(number(items, k, where, lo, hi, unit) for k in items)


def text(
    table: dict[str, Any],
    key: str,
    where: str,
    choices: tuple[str, ...] | None = None,
    default: Any = _MISSING,
) -> str:
    """A string, optionally one of `choices`."""
    if key not in table:
        if default is _MISSING:
            raise ConfigError(f"{where}: missing field {key}")
        return str(default)
    value = table[key]
    if not isinstance(value, str):
        raise ConfigError(f"{where}: {key} = {value!r} must be a string")
    if choices is not None and value not in choices:
        raise ConfigError(f"{where}: {key} = {value!r} must be one of {', '.join(choices)}")
    return value


def boolean(table: dict[str, Any], key: str, where: str, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: {key} = {value!r} must be true or false")
    return value


def subtable(table: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    """A nested table (empty if absent)."""
    value = table.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    return value
