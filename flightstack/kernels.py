"""The companion's compiled kernels, loaded (or compiled) ahead of a run.

numba compiles a kernel on its first call and caches it on disk (in `NUMBA_CACHE_DIR` if it is
set, else beside its source): ~5 s on the project's 2-core machine on a cold cache, well under
a second from the cache. `flightstack compile` (the Makefile's install step) and the start of
`flightstack run` call `compile_kernels`, so that no flight stalls in its first estimator step.
"""

from __future__ import annotations

import time

import numpy as np

from flightstack.estimation import eskf_kernels

KERNELS = (eskf_kernels.propagate, eskf_kernels.correct, eskf_kernels.predict_through)


def compile_kernels() -> str:
    """Call every kernel once with the types a flight calls it with; say what it cost."""
    t0 = time.perf_counter()
    x, P, work = np.zeros(eskf_kernels.STATE_SIZE), np.eye(15), np.zeros((15, 15))
    x[6] = 1.0
    eskf_kernels.propagate(x, P, 0.0, 0.0, 9.8, 0.0, 0.0, 0.0, 0.004, -9.8, np.zeros(15), work, work.copy())
    eskf_kernels.correct(x, P, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 1e-6, 1e-6, work)
    eskf_kernels.predict_through(x, 0.0, np.zeros((1, eskf_kernels.IMU_ROW)), 0, 1, -9.8)
    compiled = sum(sum(k.stats.cache_misses.values()) for k in KERNELS)
    loaded = sum(sum(k.stats.cache_hits.values()) for k in KERNELS)
    return f"kernels ready in {time.perf_counter() - t0:.1f} s ({compiled} compiled, {loaded} loaded)"
