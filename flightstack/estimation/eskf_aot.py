"""The estimator's kernels built ahead of time: one extension module, and no numba in a flight.

`eskf_kernels` holds the filter's algebra as numba functions. Imported, numba costs a companion
~0.7 s of its start-up on the project's 2-core machine (numba's own import, its compile target,
and scipy.linalg, which numba's target loads for BLAS): a third of the wall time of a
one-vehicle lockstep flight. `build` compiles the same functions with `numba.pycc` into an
extension module whose file is named for a digest of the kernels' sources and of the versions
and machine that compiled them (`flightstack compile`, the Makefile's install step, runs it).
`load` imports that module when the file for the current digest exists; otherwise it returns
numba's functions, compiled (or loaded from numba's cache) at their first call. A changed
source has another digest, so a stale module is never loaded.

Both are the same kernels compiled by LLVM for this machine's CPU, without fast-math:
`tests/unit/test_eskf_aot.py` checks that they agree bit for bit. The kernels use no BLAS or
LAPACK (the one solve is a Cholesky factor in a loop), so the module needs numpy alone.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.metadata
import importlib.util
import os
import platform
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

MODULE = "eskf_aot"
SOURCES = ("eskf_kernels.py",)  # every function the kernels call is in it, and every constant they read
#: the kernels a flight calls, with the types it calls them with (C-contiguous float64 arrays)
SIGNATURES = {
    "propagate": "void(f8[::1], f8[:, ::1], f8, f8, f8, f8, f8, f8, f8, f8, f8[::1], f8[:, ::1], f8[:, ::1])",
    "correct": "f8(f8[::1], f8[:, ::1], f8[::1], f8[::1], f8, f8, f8[:, ::1])",
    "predict_through": "f8(f8[::1], f8, f8[:, ::1], i8, i8, f8)",
}


@dataclass(frozen=True)
class EskfKernels:
    """The filter's kernels (`eskf_kernels` for what each computes) and where they came from."""

    propagate: Callable[..., None]
    correct: Callable[..., float]
    predict_through: Callable[..., float]
    origin: str


def digest(here: Path = Path(__file__).parent) -> str:
    """What the module's machine code depends on: the kernels' sources (in here), their
    signatures, the numba and numpy that compiled them, the Python ABI and the machine."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((here / name).read_bytes())
    versions = (repr(SIGNATURES), importlib.metadata.version("numba"), np.__version__,
                sys.implementation.cache_tag, sysconfig.get_config_var("EXT_SUFFIX"), platform.machine())
    h.update("\n".join(versions).encode())
    return h.hexdigest()[:16]


def default_directory() -> Path:
    """Beside numba's cache: NUMBA_CACHE_DIR when it is set, else this package's __pycache__."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    return Path(cache) if cache else Path(__file__).parent / "__pycache__"


def module_path(directory: Path | None = None) -> Path:
    directory = default_directory() if directory is None else directory
    return directory / f"eskf-{digest()}{sysconfig.get_config_var('EXT_SUFFIX')}"


def build(directory: Path | None = None) -> Path:
    """Compile the kernels into the module for the current digest (numba.pycc and the system's C
    compiler); written whole or not at all, so that a run never loads half a file."""
    from numba.pycc import CC

    from flightstack.estimation import eskf_kernels

    path = module_path(directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        cc = CC(MODULE)
        cc.output_dir = tmp
        cc.output_file = path.name
        cc.target_cpu = "host"  # as numba's JIT compiles: the same machine code
        cc.verbose = False
        for name, signature in SIGNATURES.items():
            cc.export(name, signature)(getattr(eskf_kernels, name).py_func)
        cc.compile()
        os.replace(Path(tmp) / path.name, path)
    return path


def load(directory: Path | None = None) -> EskfKernels:
    """The module built ahead of time for the current sources, else numba's functions."""
    path = module_path(directory)
    if path.exists():
        loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
        spec = importlib.util.spec_from_file_location(MODULE, path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        return EskfKernels(module.propagate, module.correct, module.predict_through,
                           origin=f"built ahead of time ({path})")
    from flightstack.estimation import eskf_kernels

    return EskfKernels(eskf_kernels.propagate, eskf_kernels.correct, eskf_kernels.predict_through,
                       origin="numba (no module built ahead of time for these sources: `flightstack compile`)")
