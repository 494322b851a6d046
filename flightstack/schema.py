"""The companion's configuration models: one pydantic v2 model per table, defaults written once.

pydantic (v2, its Rust core) validates nested models with exact error locations and
emits JSON Schema from the same declarations, so one definition gives the parser, the
defaults, the error messages (`flightstack run` refuses a bad file naming the field's
full path, the value, the allowed range and the unit) and `flightstack schema` (from
which docs/configuration.md is generated). msgspec was the other candidate; it is
faster, which configuration does not need, and its errors carry no range.

The same module is in `sitl` (sitl/schema.py), word for word but this paragraph: the two
processes never import each other, and their errors must read alike.

Conventions: unknown keys are refused; numbers are finite and never booleans or strings
(TOML gives native types: no coercion); ranges are closed; a field's unit is in its JSON
Schema as "unit".
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError as JsonSchemaError
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

REQUIRED: Any = ...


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


def load_scenario_file(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A scenario file with its overlay resolved: `extends = "other.toml"` (beside it) takes that
    file and replaces what this one gives (tables merged key by key, any other value replaced
    whole). No NaN or infinity anywhere."""
    doc = load_toml(path, "scenario")
    base = doc.pop("extends", None)
    if base is not None:
        if not isinstance(base, str):
            raise ConfigError(f"{path}: extends = {base!r}: not a file name")
        base_path = (path.parent / base).resolve()
        if base_path in _seen or base_path == path.resolve():
            raise ConfigError(f"{path}: extends = {base!r}: a cycle of overlays")
        doc = _merge(load_scenario_file(base_path, (*_seen, path.resolve())), doc)
    check_finite(doc, str(path))
    return doc


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


class Schema(BaseModel):
    """A configuration table: frozen, unknown keys refused, fields by name or by alias."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


def _extra(unit: str) -> dict | None:
    return {"unit": unit} if unit else None


def real(default: Any = REQUIRED, *, ge: float, le: float, unit: str = "", doc: str = "", alias: str | None = None):
    """A finite number in [ge, le]; annotate the field `Real`."""
    return Field(default, ge=ge, le=le, description=doc or None, json_schema_extra=_extra(unit), alias=alias)


def integer(default: Any = REQUIRED, *, ge: int, le: int, doc: str = ""):
    """An integer in [ge, le]; annotate the field `Int`."""
    return Field(default, ge=ge, le=le, description=doc or None)


def described(default: Any = REQUIRED, *, unit: str = "", doc: str = ""):
    """Any other field (vectors, strings, tables), with its unit and description."""
    return Field(default, description=doc or None, json_schema_extra=_extra(unit))


Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]


def bounded(ge: float, le: float) -> Any:
    """The type of one finite number in [ge, le] (vector elements)."""
    return Annotated[float, Strict(), Field(ge=ge, le=le, allow_inf_nan=False)]


def vec3(ge: float, le: float) -> Any:
    """Three finite numbers, each in [ge, le] (a TOML list of 3)."""
    x = bounded(ge, le)
    return tuple[x, x, x]


def vector(ge: float, le: float) -> Any:
    """Any number of finite numbers, each in [ge, le]."""
    return tuple[bounded(ge, le), ...]


# ------------------------------------------------------------------ error messages
def describe(exc: ValidationError, schema: dict, where: str, prefix: tuple = ()) -> str:
    """One line per error: `where: path = value: problem (allowed lo .. hi unit)`, with the
    range and unit read from the model's JSON Schema (what the `schema` command prints)."""
    lines = []
    for err in exc.errors(include_url=False):
        loc = err["loc"]
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):  # a list too short
            err, loc = {**err, "type": "too_short"}, loc[:-1]
        if err["type"] == "union_tag_invalid":  # name the tag's field and value
            tag = err["ctx"]["discriminator"].strip("'")
            err, loc = {**err, "input": err["ctx"]["tag"]}, (*loc, tag)
        node, path = _walk(schema, schema, loc)
        if err["type"] == "value_error" and node.get("type") == "object":  # a check across a table's fields
            table = f"{_path(prefix + path)}: " if prefix + path else ""
            lines.append(f"{where}: {table}{err['msg'].removeprefix('Value error, ')}")
            continue
        lines.append(f"{where}: {_path(prefix + path)}{_problem(err, node)}")
    return "\n".join(lines)


def _path(parts: tuple) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(the file)"


def _resolve(root: dict, node: dict) -> dict:
    while "$ref" in node:
        node = root["$defs"][node["$ref"].rsplit("/", 1)[-1]]
    if len(node.get("allOf", ())) == 1:
        return _resolve(root, node["allOf"][0])
    return node


def _walk(root: dict, node: dict, loc: tuple) -> tuple[dict, tuple]:
    """The JSON Schema of the field at loc, and loc without union tags."""
    path: list = []
    node = _resolve(root, node)
    for part in loc:
        variants = node.get("oneOf") or node.get("anyOf")
        if variants and isinstance(part, str):
            tagged = (node.get("discriminator") or {}).get("mapping", {})
            if part in tagged:  # a discriminated union names the variant in loc: skip the tag
                node = _resolve(root, {"$ref": tagged[part]})
                continue
            node = next((_resolve(root, v) for v in variants if part in _resolve(root, v).get("properties", {})),
                        node)
        if isinstance(part, int):
            items = node.get("prefixItems")
            unit = node.get("unit")
            node = _resolve(root, items[part] if items and part < len(items) else node.get("items", {}))
            if unit and "unit" not in node:
                node = {**node, "unit": unit}  # a vector's unit is its elements'

        elif part in node.get("properties", {}):
            node = _resolve(root, node["properties"][part])
        else:
            node = {}
        path.append(part)
    return node, tuple(path)


def _allowed(node: dict) -> str:
    """'allowed 0 .. 1000 kg', 'one of a, b', or 'a list of 3 numbers ...' from a field's schema."""
    unit = f" {node['unit']}" if node.get("unit") else ""
    if "minimum" in node or "maximum" in node:
        return f"allowed {node.get('minimum', '-inf'):g} .. {node.get('maximum', 'inf'):g}{unit}"
    if "enum" in node or "const" in node:
        return "one of " + ", ".join(repr(v) for v in node.get("enum", [node.get("const")]))
    items = node.get("prefixItems")
    if items:
        inner = _allowed({**items[0], "unit": node.get("unit", "")})
        return f"a list of {len(items)} numbers{', each ' + inner if inner else ''}"
    if node.get("type") == "array":
        size = (f" of {node.get('minItems', 0)} .. {node['maxItems']}" if "maxItems" in node else
                f" of at least {node['minItems']}" if node.get("minItems") else "")
        inner = _allowed({**node.get("items", {}), "unit": node.get("unit", "")})
        return f"a list{size}{', each ' + inner if inner else ''}"
    if node.get("type") in ("string", "boolean", "integer", "number"):
        return {"string": "a string", "boolean": "true or false", "integer": "an integer",
                "number": "a number"}[node["type"]] + unit
    return ""


_TYPE_ERRORS = {"float_type": "not a number", "int_type": "not an integer", "bool_type": "not true or false",
                "string_type": "not a string", "tuple_type": "not a list", "list_type": "not a list",
                "dict_type": "not a table", "model_type": "not a table", "model_attributes_type": "not a table",
                "int_from_float": "not an integer"}


def _problem(err: dict, node: dict) -> str:
    kind, value = err["type"], err.get("input")
    allowed = _allowed(node)
    tail = f" ({allowed})" if allowed else ""
    if kind == "missing":
        return f": missing{tail}"
    if kind == "extra_forbidden":
        return f" = {value!r}: unknown field"
    if kind in ("union_tag_invalid", "literal_error", "enum"):
        expected = err.get("ctx", {}).get("expected_tags") or err.get("ctx", {}).get("expected", "")
        return f" = {value!r}: must be one of {expected}" if expected else f" = {value!r}: not allowed{tail}"
    if kind in ("greater_than_equal", "less_than_equal", "greater_than", "less_than", "finite_number"):
        return f" = {value!r}: out of range{tail}"
    if kind in ("too_long", "too_short"):
        return f" = {value!r}: wrong length{tail}"
    if kind in _TYPE_ERRORS:
        return f" = {value!r}: {_TYPE_ERRORS[kind]}{tail if kind != 'bool_type' else ''}"
    if kind == "value_error":
        return f" = {value!r}: {err['msg'].removeprefix('Value error, ')}"
    return f" = {value!r}: {err['msg'].lower()}{tail}"


# ------------------------------------------------------------------ the other process's tables
def check_finite(doc: Any, where: str, path: tuple = ()) -> None:
    """No NaN or infinity anywhere in a file (TOML allows them; no field does)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            check_finite(v, where, (*path, k))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            check_finite(v, where, (*path, k))
    elif isinstance(doc, float) and not math.isfinite(doc):
        raise ConfigError(f"{where}: {_path(path)} = {doc!r}: not a finite number")


def check_against(doc: Any, schema: dict, where: str, prefix: tuple = ()) -> None:
    """Validate tables another process owns against the JSON Schema it publishes (configs/schema/),
    with errors worded as the owner's (path = value: problem (allowed ...))."""
    errors = sorted(Draft202012Validator(schema).iter_errors(doc), key=lambda e: [str(p) for p in e.absolute_path])
    if errors:
        raise ConfigError("\n".join(_json_error(e, schema, where, prefix) for e in errors[:10]))


def _json_error(e: JsonSchemaError, root: dict, where: str, prefix: tuple) -> str:
    path = (*prefix, *e.absolute_path)
    node = _resolve(root, e.schema) if isinstance(e.schema, dict) else {}
    if e.validator in ("oneOf", "anyOf"):  # a tagged union (by kind), or a table that may be absent
        branches = [(i, _resolve(root, b)) for i, b in enumerate(e.validator_value)]
        match = [i for i, b in branches if b.get("type") != "null"]
        if isinstance(e.instance, dict) and "kind" in e.instance:
            match = [i for i, b in branches if b.get("properties", {}).get("kind", {}).get("const") == e.instance["kind"]]
            if not match:
                kinds = ", ".join(repr(b["properties"]["kind"]["const"]) for _, b in branches
                                  if "kind" in b.get("properties", {}))
                return f"{where}: {_path((*path, 'kind'))} = {e.instance['kind']!r}: must be one of {kinds}"
        inner = [c for c in e.context if len(match) == 1 and c.schema_path and c.schema_path[0] == match[0]]
        if inner:
            return _json_error(min(inner, key=lambda c: len(c.absolute_path)), root, where, prefix)
    if e.validator == "additionalProperties":
        known = set(node.get("properties", {}))
        extra = next(k for k in e.instance if k not in known)
        return f"{where}: {_path((*path, extra))} = {e.instance[extra]!r}: unknown field"
    if e.validator == "required":
        missing = next(k for k in e.validator_value if k not in e.instance)
        field = _resolve(root, node.get("properties", {}).get(missing, {}))
        allowed = _allowed(field)
        return f"{where}: {_path((*path, missing))}: missing{f' ({allowed})' if allowed else ''}"
    kind = {"minimum": "greater_than_equal", "maximum": "less_than_equal", "exclusiveMinimum": "greater_than",
            "exclusiveMaximum": "less_than", "enum": "enum", "const": "literal_error", "minItems": "too_short",
            "maxItems": "too_long", "type": f"{node.get('type', '')}_type".replace("number_", "float_").replace(
                "integer_", "int_").replace("boolean_", "bool_").replace("array_", "list_").replace("object_", "dict_")
            }.get(e.validator)
    if e.validator == "uniqueItems":
        return f"{where}: {_path(path)}: two entries are the same (a duplicate)"
    if kind is None:
        return f"{where}: {_path(path)} = {e.instance!r}: {e.message}"
    expected = ", ".join(repr(v) for v in node.get("enum", [node.get("const")])) if kind in ("enum", "literal_error") else ""
    return f"{where}: {_path(path)}{_problem({'type': kind, 'input': e.instance, 'ctx': {'expected': expected}}, node)}"
