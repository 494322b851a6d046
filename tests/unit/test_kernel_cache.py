"""numba's cache kept true to the kernels' sources (`sitl.runtime.kernel_cache`): a change to a
jitable helper or a constant in another file than the kernel's is compiled in, not loaded stale.

The end-to-end case runs a small kernel package in fresh processes sharing one cache directory,
as `sitl compile` and the runs after it do; its control run (without the flush) shows the stale
load numba gives on its own, so that the case can fail."""

import json
import os
import subprocess
import sys
from pathlib import Path

from sitl.autopilot.cascade import cascade_fleet
from sitl.mavlink.compiled_streams import encode_frames
from sitl.runtime.kernel_cache import SITL_DIR, reach

ROOT = Path(__file__).resolve().parents[2]

PACKAGE = {
    "__init__.py": "",
    "kernel.py": ("from numba import njit\n\nfrom kpkg import helpers\nfrom kpkg.constants import SCALE\n\n\n"
                  "@njit(cache=True)\ndef kernel(x):\n    return helpers.shift(x) * SCALE\n"),
    "helpers.py": ("from numba.extending import register_jitable\n\n\n"
                   "@register_jitable\ndef shift(x):\n    return x + 1.0\n"),
    "constants.py": "SCALE = 2.0\n",
}
RUN = """
import json, sys
from pathlib import Path
from sitl.runtime.kernel_cache import flush_stale
from kpkg.kernel import kernel
stale = flush_stale([kernel], Path(sys.argv[1])) if sys.argv[2] == "flush" else []
print(json.dumps({"value": kernel(1.0), "stale": stale, "loaded": sum(kernel.stats.cache_hits.values())}))
"""


def run(tmp: Path, mode: str) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "cache"), "PYTHONPATH": os.pathsep.join([str(tmp), str(ROOT)])}
    out = subprocess.run([sys.executable, "-c", RUN, str(tmp / "kpkg"), mode], env=env, capture_output=True,
                         text=True, timeout=120, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_a_change_in_a_helper_or_constant_file_is_compiled_in(tmp_path):
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    for name, text in PACKAGE.items():
        (pkg / name).write_text(text)
    assert run(tmp_path, "flush") == {"value": 4.0, "stale": ["kpkg.kernel.kernel"], "loaded": 0}
    assert run(tmp_path, "flush") == {"value": 4.0, "stale": [], "loaded": 1}
    edit(pkg / "helpers.py", "x + 1.0", "x + 2.0")
    assert run(tmp_path, "plain")["value"] == 4.0  # numba alone: the stale machine code
    assert run(tmp_path, "flush") == {"value": 6.0, "stale": ["kpkg.kernel.kernel"], "loaded": 0}
    edit(pkg / "constants.py", "2.0", "3.0")
    assert run(tmp_path, "flush")["value"] == 9.0
    assert run(tmp_path, "flush") == {"value": 9.0, "stale": [], "loaded": 1}


def test_the_sitl_kernels_reach_the_files_they_compile_in():
    def files(kernel):
        return {str(p.relative_to(SITL_DIR)) for p in reach(kernel).files}

    assert {"autopilot/cascade.py", "autopilot/position_control.py", "autopilot/attitude_control.py",
            "autopilot/allocation.py", "rotation.py"} <= files(cascade_fleet)
    assert {"mavlink/compiled_streams.py", "mavlink/streams.py", "geo.py", "environment.py",
            "rotation.py"} <= files(encode_frames)
    assert {d.__name__ for d in reach(cascade_fleet).dispatchers} >= {"cascade_fleet", "_allocate", "_rate_setpoint"}
