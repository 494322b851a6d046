"""The companion's compiled kernels, made ready ahead of a run.

`flightstack compile` (the Makefile's install step) builds the estimator's kernels ahead of time
(`eskf_aot`: one extension module, so that a flight imports no numba). Where that build cannot
run (no C compiler), it fills numba's cache instead, and a run takes numba's functions from it.
The start of `flightstack run` calls `ready_kernels`: nothing to do for the module; numba's
functions are called once, so that no flight stalls in its first estimator step (numba
compiles a kernel in ~5 s on the project's 2-core machine on a cold cache, well under a
second from the cache).
"""

from __future__ import annotations

import time

import numpy as np

from flightstack.estimation import eskf_aot
from flightstack.estimation.eskf import KERNELS
from flightstack.estimation.eskf_layout import IMU_ROW, STATE_SIZE


def compile_kernels() -> str:
    """Build the module for the current sources unless it exists; numba's cache if it fails."""
    path = eskf_aot.module_path()
    if path.exists():
        return f"kernels up to date ({path})"
    t0 = time.perf_counter()
    try:
        eskf_aot.build()
    except Exception as exc:  # noqa: BLE001 - any failure of the C toolchain: numba's JIT still serves
        from flightstack.estimation import eskf_kernels

        return (f"could not build the kernels ahead of time ({type(exc).__name__}: {exc}); flights will use "
                f"numba: {_call_once(eskf_kernels)}")
    return f"kernels built ahead of time in {time.perf_counter() - t0:.1f} s ({path})"


def ready_kernels() -> str:
    """Make the kernels this process flies with ready; say which they are."""
    if not KERNELS.origin.startswith("numba"):
        return f"kernels {KERNELS.origin}"
    return f"kernels: {KERNELS.origin}; {_call_once(KERNELS)}"


def call_every_kernel(kernels) -> None:
    """Call every kernel once with the types a flight calls it with (numba's: compiled or loaded
    now, not in the first estimator step)."""
    x, P, work = np.zeros(STATE_SIZE), np.eye(15), np.zeros((15, 15))
    x[6] = 1.0
    kernels.propagate(x, P, 0.0, 0.0, 9.8, 0.0, 0.0, 0.0, 0.004, -9.8, np.zeros(15), work, work.copy())
    kernels.correct(x, P, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 1e-6, 1e-6, work)
    kernels.predict_through(x, 0.0, np.zeros((1, IMU_ROW)), 0, 1, -9.8)


def _call_once(kernels) -> str:
    """`call_every_kernel` on numba's functions; say what numba did."""
    t0 = time.perf_counter()
    call_every_kernel(kernels)
    functions = (kernels.propagate, kernels.correct, kernels.predict_through)
    compiled = sum(sum(k.stats.cache_misses.values()) for k in functions)
    loaded = sum(sum(k.stats.cache_hits.values()) for k in functions)
    return f"ready in {time.perf_counter() - t0:.1f} s ({compiled} compiled, {loaded} loaded)"
