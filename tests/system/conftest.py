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

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session", autouse=True)
def physics_kernels_compiled():
    """Compile the numba kernels here (or load them from their cache), once: a SITL process
    that a test starts then loads them from the cache instead of compiling them (the payload
    kernel takes ~40 s on a cold cache) within its start-up deadline."""
    import numpy as np

    from sitl.dynamics import cables
    from sitl.dynamics import quadrotor as quad
    from sitl.vehicle_model import load_vehicle_model

    P = quad.pack_params(load_vehicle_model(ROOT / "configs" / "vehicles" / "paper000_quad.toml"))[None]
    X, W, F = quad.initial_state()[None], np.zeros((1, 4)), np.zeros((1, 3))
    quad.step_fleet(X, W, P, F, np.zeros((1, 3)), 1e-3, 1)
    cables.step_coupled(X, W, P, np.zeros(cables.PAYLOAD_STATE_SIZE), cables.pack_payload_params(0.5, 0, 0, 9.8, 10, 10),
                        np.zeros(1, dtype=np.int64), np.ones(1), np.zeros((1, 3)), np.zeros(1, dtype=np.bool_),
                        np.array([True]), F, 1e-3, 1, np.zeros(2))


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
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl", "run", *args, *self.ports.args()],
            stdout=self._log, stderr=subprocess.STDOUT, cwd=ROOT,
        )
        deadline = time.monotonic() + 30.0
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
