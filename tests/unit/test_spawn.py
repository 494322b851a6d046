"""A child started by a ground tool (`gcs.processes.spawn`) does not outlive the tool, however
the tool dies; a plain Popen's child does (the control)."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.polling import wait_until

ROOT = Path(__file__).resolve().parents[2]
TOOL = textwrap.dedent("""
    import subprocess, sys, time
    from gcs.processes import spawn
    start = spawn if sys.argv[1] == "spawn" else subprocess.Popen
    child = start([sys.executable, "-c", "import time; time.sleep(60)"])
    print(child.pid, flush=True)
    time.sleep(60)
""")


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("how", ["spawn", "popen"])
def test_a_killed_tool_takes_its_child_with_it(how):
    tool = subprocess.Popen([sys.executable, "-c", TOOL, how], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    child = int(tool.stdout.readline())
    try:
        assert alive(child)
        tool.send_signal(signal.SIGKILL)
        tool.wait()
        gone = wait_until(lambda: not alive(child), timeout_s=3.0)
        assert gone == (how == "spawn")
    finally:
        if alive(child):
            os.kill(child, signal.SIGKILL)


def test_wait_exit_gives_the_code_of_a_child_that_exits_and_none_for_one_that_runs():
    from gcs.processes import wait_exit

    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    quitting = subprocess.Popen([sys.executable, "-c", "import sys, time; time.sleep(0.3); sys.exit(7)"])
    try:
        assert wait_exit(running, 0.1) is None
        assert wait_exit(quitting, 30.0) == 7
        assert wait_exit(quitting, 0.0) == 7  # reaped already: its code again
    finally:
        running.kill()
        running.wait()
