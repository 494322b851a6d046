"""Real processes on 127.0.0.1 with free ports, always stopped at teardown."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from gcs.ports import sitl_port_bases
from gcs.processes import spawn

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session", autouse=True)
def physics_kernels_compiled():
    """Compile the numba kernels here (or load them from their cache), once, as `make` does
    before the tests: a SITL process that a test starts then loads them from the cache
    within its start-up deadline instead of compiling them (~50 s on a cold cache)."""
    from sitl.runtime.kernels import compile_kernels

    compile_kernels()


@dataclass
class SitlPorts:
    onboard_bind: int  # vehicle i's offboard link binds onboard_bind + i
    onboard_remote: int  # ... and sends to onboard_remote + i (where MAVSDK listens)
    gcs_bind: int
    gcs_remote: int  # every GCS link sends here (where the ground station listens)
    mocap_bind: int
    mocap_remote: int  # where the motion-capture stream goes

    @classmethod
    def allocate(cls, n: int) -> "SitlPorts":
        return cls(*sitl_port_bases(n))

    def args(self) -> list[str]:
        return [
            "--onboard-bind-base", str(self.onboard_bind),
            "--onboard-remote-base", str(self.onboard_remote),
            "--gcs-bind-base", str(self.gcs_bind),
            "--gcs-remote-port", str(self.gcs_remote),
            "--mocap-bind-port", str(self.mocap_bind),
            "--mocap-remote-port", str(self.mocap_remote),
        ]


class SitlProcess:
    def __init__(self, args: list[str], n: int, tmp_path: Path):
        self.ports = SitlPorts.allocate(n)
        self.log_path = tmp_path / f"sitl-{self.ports.onboard_bind}.log"
        self._log = open(self.log_path, "w")
        self.proc = spawn(
            [sys.executable, "-m", "sitl", "run", *args, *self.ports.args()],
            stdout=self._log, stderr=subprocess.STDOUT, cwd=ROOT,
        )
        deadline = time.monotonic() + 300.0  # alive but not running: compiling on a cold cache
        while "sitl: running" not in self.output():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"sitl did not start:\n{self.output()}")
            time.sleep(0.05)

    def output(self) -> str:
        return self.log_path.read_text()

    def stop(self) -> int:
        """SIGTERM, wait; returns the exit code (idempotent)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def sitl(tmp_path):
    """Factory: sitl(*cli_args, n=vehicles) starts a SITL process; all are stopped at teardown."""
    started: list[SitlProcess] = []

    def start(*args: str, n: int = 1) -> SitlProcess:
        p = SitlProcess(list(args), n, tmp_path)
        started.append(p)
        return p

    yield start
    for p in started:
        code = p.stop()
        assert code == 0, f"sitl exited with {code}:\n{p.output()}"
