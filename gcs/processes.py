"""The SITL, the companion and PX4 as child processes of a ground tool: starting them so that
they never outlive it, waiting for the SITL to run, stopping them.

A SITL that is alive but has not said `running` yet is waited for (it may be compiling
its physics kernels on a cold cache), with a progress line; one that exits fails at once
with its log.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

from gcs.progress import StatusLine

#: How long a SITL that is alive may take to say "running": far longer than a cold compile of its
#: physics kernels (~50 s measured on 2 cores, more with the other core busy). A SITL that
#: exits fails the run at once.
STARTUP_TIMEOUT_S = 900.0


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def spawn(cmd: list[str], **popen_args) -> subprocess.Popen:
    """subprocess.Popen, with the child sent SIGTERM by the kernel if this process dies first
    (Linux's PR_SET_PDEATHSIG; elsewhere a plain Popen). A ground tool killed outright (SIGKILL,
    a crash) then leaves no SITL beaconing, no companion and no PX4 behind to hold its ports
    or talk to the next run's. Call it from the main thread: the signal follows the thread
    that started the child."""
    if not sys.platform.startswith("linux"):
        return subprocess.Popen(cmd, **popen_args)
    prctl, parent = ctypes.CDLL(None, use_errno=True).prctl, os.getpid()  # resolved before the fork

    def die_with_parent() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent died before the call
            os._exit(1)

    return subprocess.Popen(cmd, preexec_fn=die_with_parent, **popen_args)


def wait_exit(proc: subprocess.Popen, timeout_s: float) -> int | None:
    """proc's exit code as soon as it exits within timeout_s, else None. On Linux the wait is on
    a pidfd, which is readable the moment the child exits (Popen.wait(timeout) polls with
    sleeps growing to 50 ms: a flight's wall time, which ends there, would carry up to that)."""
    if (code := proc.poll()) is not None:
        return code
    try:
        fd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):  # not Linux >= 5.3, or the child is already reaped
        try:
            return proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None
    try:
        select.select([fd], [], [], timeout_s)
    finally:
        os.close(fd)
    return proc.poll()


class ConfigError(ValueError):
    """The scenario file is refused (by the processes' own checks): nothing was started."""


class Interrupted(Exception):
    """SIGTERM or SIGINT reached a ground tool: it stops its children, writes what it has, exits."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def raise_on_signals() -> None:
    """SIGTERM and SIGINT raise `Interrupted` once; later ones are ignored, so that the cleanup
    they started (stopping every child, writing the logs) is not cut short."""
    def handler(signum, _frame):
        for s in (signal.SIGTERM, signal.SIGINT):
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signum)

    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, handler)


PROGRESS_PERIOD_S = 0.25


def check_scenario(config: Path, status: StatusLine) -> dict:
    """The scenario as each process will read it, before anything starts: `sitl check` and
    `flightstack check` (each validates the whole file, its own tables by its own models,
    the other's against the schema that one publishes), run side by side; a ConfigError
    with what they said if either refuses it. Returns the file as read, its overlays
    (`extends`) resolved (what `sitl check --resolved` prints)."""
    status.show(f"checking {config.name}")
    checks = [subprocess.Popen([sys.executable, "-m", *args, str(config)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
              for args in (("sitl", "check", "--resolved"), ("flightstack", "check"))]
    said = [(*p.communicate(), p.returncode) for p in checks]
    errors = [err.strip() for _, err, code in said if code != 0]
    if errors:
        raise ConfigError("\n".join(dict.fromkeys(errors)))  # both say the same of a table they share
    return json.loads(said[0][0])


def stop(proc: subprocess.Popen, timeout_s: float = 10.0) -> int:
    """SIGTERM, then SIGKILL after timeout_s; the exit code (idempotent)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


#: the SITL's line when it starts running, with the instant on the machine's monotonic clock
RUNNING = re.compile(r"sitl: running \(monotonic clock ([0-9.]+) s\)")


def wait_until_running(sitl: subprocess.Popen, log: Path, status: StatusLine, label: str) -> float:
    """Until the SITL says "running", with a progress line; its log if it exits first. Returns
    the instant it began running, on the monotonic clock (`time.monotonic`: this process's too)."""
    t0 = time.monotonic()
    while (running := RUNNING.search(text := log.read_text())) is None:
        waited = time.monotonic() - t0
        if sitl.poll() is not None:
            raise RuntimeError(f"sitl exited with {sitl.returncode} before it ran:\n{text}")
        if waited > STARTUP_TIMEOUT_S:
            raise RuntimeError(f"sitl alive but not running after {waited:.0f} s:\n{text}")
        doing = "loading its physics kernels" if "loading the physics kernels" in text else "starting"
        if "kernels ready" in text:
            doing = "opening its links"
        status.show(f"{label}starting: sitl {doing} ({waited:.0f} s; a first run compiles for one to two minutes)")
        time.sleep(PROGRESS_PERIOD_S)
    return float(running.group(1))
