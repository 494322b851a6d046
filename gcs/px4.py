"""Real PX4 SITL instances (PX4 v1.16.0, SIH physics) as child processes of a ground tool.

Where PX4 is: `$PX4_DIR`, else `../shared/px4/` beside the project root (`find_px4`). Each
instance runs `run-sih.sh INSTANCE WORKDIR [SPEED]` in a fresh work folder of its own (PX4's
rootfs: parameters, dataman, logs), which `stop()` removes. PX4's ports are fixed by the
instance number (PX4 multi-instance SITL, `px4-rc.mavlink`): GCS link 18570+i, onboard/API
link 14580+i, system id i+1. A client binds any port and sends to those: PX4 answers to
the address it first heard from.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from gcs.processes import spawn

ROOT = Path(__file__).resolve().parents[1]
GCS_PORT_BASE = 18570
ONBOARD_PORT_BASE = 14580
#: PX4 SIH says "Ready for takeoff!" ~15 s after start at speed 1 (README of ../shared/px4);
#: allow for a loaded 2-core machine.
READY_TIMEOUT_S = 90.0


def find_px4() -> Path | None:
    """The folder holding PX4's `run-sih.sh`, or None when PX4 is not on this machine."""
    for candidate in (os.environ.get("PX4_DIR"), ROOT.parent / "shared" / "px4"):
        if candidate and (Path(candidate) / "run-sih.sh").is_file():
            return Path(candidate)
    return None


@dataclass(frozen=True)
class Px4Ports:
    instance: int

    @property
    def sys_id(self) -> int:
        return self.instance + 1

    @property
    def gcs(self) -> tuple[str, int]:
        return ("127.0.0.1", GCS_PORT_BASE + self.instance)

    @property
    def onboard(self) -> tuple[str, int]:
        return ("127.0.0.1", ONBOARD_PORT_BASE + self.instance)


class Px4Instance:
    """One PX4 SIH process in a work folder of its own; its output goes to `log_path` (in
    the work folder unless `log_dir` is given)."""

    def __init__(self, px4_dir: Path, instance: int, speed: float = 1.0, env: dict | None = None,
                 log_dir: Path | None = None):
        self.ports = Px4Ports(instance)
        self.workdir = Path(tempfile.mkdtemp(prefix=f"px4-{instance}-"))
        self.log_path = (log_dir or self.workdir) / f"px4-{instance}.log"
        self._log = open(self.log_path, "w")
        child_env = {**os.environ, **(env or {})}
        self.proc = spawn(
            ["sh", str(px4_dir / "run-sih.sh"), str(instance), str(self.workdir), f"{speed:g}"],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=child_env,
            start_new_session=True,
        )

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        """Until PX4 prints "Ready for takeoff!" (its estimator has converged); its log if it
        exits first."""
        t0 = time.monotonic()
        while "Ready for takeoff" not in self.output():
            if self.proc.poll() is not None:
                raise RuntimeError(f"PX4 instance {self.ports.instance} exited with {self.proc.returncode}:\n"
                                   f"{self.output()[-3000:]}")
            if time.monotonic() - t0 > timeout_s:
                raise RuntimeError(f"PX4 instance {self.ports.instance} not ready after {timeout_s:.0f} s:\n"
                                   f"{self.output()[-3000:]}")
            time.sleep(0.1)

    def stop(self) -> int:
        """SIGTERM to its process group, SIGKILL after 10 s; removes its work folder."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                try:
                    self.proc.wait(10.0)
                except subprocess.TimeoutExpired:  # not reaped yet: said, never waited on forever
                    print(f"gcs: PX4 instance {self.ports.instance} (pid {self.proc.pid}) did not exit on SIGKILL",
                          file=sys.stderr)
            except ProcessLookupError:
                pass
        if not self._log.closed:
            self._log.close()
        shutil.rmtree(self.workdir, ignore_errors=True)
        return self.proc.returncode
