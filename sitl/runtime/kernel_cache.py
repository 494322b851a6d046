"""Keeping numba's on-disk cache of the SITL's kernels true to their sources.

numba keys a cached kernel on its own source file only (its modification time and size). A
kernel whose jitable helpers or constants live in other modules (the cascade's loops, the
rotations, the geodesy, the telemetry's field counts) would load stale machine code after a
change to them. `flush_stale` digests, for each kernel, every `sitl` source file it reaches
and the versions of the libraries those files import, and empties the cache indexes of the
kernel and of every cached function it calls when that digest is not the one the cache was
built from: the next call compiles them again.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import types
from dataclasses import dataclass
from pathlib import Path

import numba
from numba.core.registry import CPUDispatcher

SITL_DIR = Path(__file__).resolve().parents[1]
STAMP_NAME = "sitl-kernel-sources"
PACKAGES = ("numpy", "numba", "pymavlink", "scipy")  # (each module named as its distribution)


@dataclass(frozen=True)
class Reach:
    files: frozenset[Path]  # the sitl sources whose code or constants the kernel compiles in
    packages: frozenset[str]  # the libraries those sources import
    dispatchers: tuple[CPUDispatcher, ...]  # the kernel and the compiled functions it calls


def _inside(root: Path, path: str | None) -> bool:
    return path is not None and root in Path(path).resolve().parents


@functools.cache
def _imports(path: Path) -> tuple[dict[str, str], frozenset[str]]:
    """A source file's `from M import name` as {name: M}, and the top-level modules it imports."""
    names: dict[str, str] = {}
    tops: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            tops.add(node.module.split(".")[0])
            names.update({alias.asname or alias.name: node.module for alias in node.names})
        elif isinstance(node, ast.Import):
            tops.update(alias.name.split(".")[0] for alias in node.names)
    return names, frozenset(tops)


def _global_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def reach(kernel: CPUDispatcher, root: Path = SITL_DIR) -> Reach:
    """Walk the global names each function's code reads (through a module, the names read
    after it), from the kernel down through every function under `root` it calls."""
    files: set[Path] = set()
    packages: set[str] = set()
    dispatchers: dict[int, CPUDispatcher] = {}
    seen: set[int] = set()
    stack: list[object] = [kernel]
    while stack:
        fn = stack.pop()
        if isinstance(fn, CPUDispatcher):
            dispatchers.setdefault(id(fn), fn)
            fn = fn.py_func
        if not isinstance(fn, types.FunctionType) or id(fn) in seen or not _inside(root, fn.__code__.co_filename):
            continue
        seen.add(id(fn))
        source = Path(fn.__code__.co_filename).resolve()
        files.add(source)
        imported, tops = _imports(source)
        packages.update(tops.intersection(PACKAGES))
        names = _global_names(fn.__code__)
        for name in names:
            value = fn.__globals__.get(name)
            if isinstance(value, types.ModuleType):
                if _inside(root, getattr(value, "__file__", None)):
                    files.add(Path(value.__file__).resolve())
                    stack.extend(getattr(value, n) for n in names if hasattr(value, n))
            elif isinstance(value, (types.FunctionType, CPUDispatcher)):
                stack.append(value)
            elif name in imported:  # a constant imported from another module
                origin = importlib.util.find_spec(imported[name])
                if origin is not None and _inside(root, origin.origin):
                    files.add(Path(origin.origin).resolve())
    return Reach(frozenset(files), frozenset(packages), tuple(dispatchers.values()))


def digest(r: Reach, root: Path = SITL_DIR) -> str:
    h = hashlib.sha256()
    for path in sorted(r.files):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    for module in sorted(r.packages):
        h.update(f"{module}=={importlib.metadata.version(module)}\0".encode())
    return h.hexdigest()


def flush_stale(kernels, root: Path = SITL_DIR) -> list[str]:
    """Empty the cache indexes of the kernels whose reached sources changed since the cache was
    built (numba's `Cache.flush`); return their names. Call before any kernel runs."""
    # one record per source tree: checkouts sharing a NUMBA_CACHE_DIR (numba keeps theirs apart
    # by their paths too) do not flush each other's kernels
    tree = hashlib.sha256(str(root).encode()).hexdigest()[:12]
    path = Path(numba.config.CACHE_DIR or root / "__pycache__") / f"{STAMP_NAME}-{tree}.json"
    try:
        recorded = json.loads(path.read_text())
    except (OSError, ValueError):
        recorded = {}
    current, stale = {}, []
    for kernel in kernels:
        r = reach(kernel, root)
        key = f"{kernel.py_func.__module__}.{kernel.__name__}"
        current[key] = digest(r, root)
        if recorded.get(key) != current[key]:
            stale.append(key)
            for dispatcher in r.dispatchers:
                dispatcher._cache.flush()
    if current != recorded:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(current, indent=1, sort_keys=True))
    return stale
