"""The estimator's kernels built ahead of time (`eskf_aot`) are numba's kernels bit for bit, a
changed source never loads an old module, and a flight's process imports no numba."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightstack.estimation import eskf_aot, eskf_kernels
from tests.unit.test_eskf_kernels import G, random_case

HERE = Path(eskf_aot.__file__).parent


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """The directory of the module `make` built, else one built here (~10 s)."""
    if eskf_aot.module_path().exists():
        return eskf_aot.default_directory()
    if shutil.which("cc") is None:
        pytest.skip("no C compiler: the kernels cannot be built ahead of time here (flights use numba's)")
    directory = tmp_path_factory.mktemp("aot")
    eskf_aot.build(directory)
    return directory


def test_the_built_module_is_numbas_kernels_bit_for_bit(built):
    aot = eskf_aot.load(built)
    assert aot.origin.startswith("built ahead of time")
    rng = np.random.default_rng(17)
    for _ in range(50):
        x, P = random_case(rng)
        f, w = rng.standard_normal(3) * 5 + [0, 0, 9.8], rng.standard_normal(3)
        q_density, dt = rng.uniform(0, 1e-3, 15), rng.uniform(0.001, 0.02)
        p_m = x[0:3] + rng.standard_normal(3) * 0.05
        q_m = rng.standard_normal(4)
        q_m /= np.linalg.norm(q_m)
        var_p, var_a = rng.uniform(1e-6, 1e-2, 2)
        samples = np.column_stack([np.cumsum(rng.uniform(0.002, 0.006, 6)), rng.standard_normal((6, 6))])
        results = []
        for k in (aot, eskf_kernels):
            xk, Pk = x.copy(), P.copy()
            k.propagate(xk, Pk, *f, *w, dt, G, q_density, np.zeros((15, 15)), np.zeros((15, 15)))
            nis = k.correct(xk, Pk, p_m, q_m, var_p, var_a, np.zeros((15, 15)))
            t = k.predict_through(xk, 0.0, samples, 1, 6, G)
            results.append((xk, Pk, nis, t))
        (xa, Pa, nisa, ta), (xj, Pj, nisj, tj) = results
        assert xa.tobytes() == xj.tobytes() and Pa.tobytes() == Pj.tobytes()
        assert (nisa, ta) == (nisj, tj)


def test_a_changed_source_has_another_module(tmp_path):
    for name in eskf_aot.SOURCES:
        shutil.copy(HERE / name, tmp_path / name)
    assert eskf_aot.digest(tmp_path) == eskf_aot.digest()
    kernels = tmp_path / "eskf_kernels.py"
    kernels.write_text(kernels.read_text().replace("dw, s = 1.0, 0.5", "dw, s = 1.0, 0.50"))
    assert eskf_aot.digest(tmp_path) != eskf_aot.digest()  # so another file name: the old one is not loaded


def test_a_flight_with_the_module_imports_no_numba(built):
    """The companion's whole import path and a filter step, in a fresh process."""
    code = ("import sys; from pathlib import Path; from flightstack.estimation import eskf_aot; "
            f"k = eskf_aot.load(Path({str(built)!r})); "
            "import flightstack.cli, flightstack.node; from flightstack.kernels import call_every_kernel; "
            "call_every_kernel(k); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'scipy', 'llvmlite')))")
    env = {"NUMBA_CACHE_DIR": str(built), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env,
                         cwd=Path(__file__).parents[2])
    assert out.stdout.strip() == "[]", out.stdout
