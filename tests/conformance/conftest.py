"""Real PX4 v1.16 SITL (SIH) and the project's SITL side by side, each behind a ground station.

PX4 comes from `$PX4_DIR` or `../shared/px4/`; without it every test here is skipped with
that reason. PX4's ports are fixed by its instance number, so these tests run on one xdist
worker (group "px4"; PX4 in the loop, on instances of its own, on another: "px4_hil") and
every test gets fresh processes (PX4 keeps the first client of a link for its lifetime);
every process is stopped at teardown.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Callable, TypeVar

import pytest

from gcs.px4 import Px4Instance, find_px4
from tests.conformance.ground_station import GroundStation
from tests.system.conftest import SitlProcess

PX4_DIR = find_px4()
#: PX4 instance numbers (ports 18570+i, 14580+i, ...) away from a PX4 a user may be running
#: (0, 1, ...), one per fixture or test module so that none waits for another's ports.
PX4_INSTANCE = {"mavproxy": 5, "mavsdk": 6, "grounded": 7, "flying": 8}

pytestmark = pytest.mark.xdist_group("px4")
#: PX4's own SIH sensors timing out, in its log: a PX4 starved of CPU ("MAG #0 failed: TIMEOUT!",
#: "Preflight Fail: No valid data from Baro 0", then its failsafes; seen in fresh clones' make test,
#: three workers on two cores). The reference itself failed, not the SITL.
PX4_STARVED = re.compile(r"failed:\s+TIMEOUT|No valid data from")
T = TypeVar("T")


def once_more_if_px4_starved(tmp_path: Path, fly: Callable[[Path], T]) -> T:
    """fly(folder), its PX4 instances logging into folder; if it fails and a PX4 log there shows
    PX4's own sensors timing out, flown once more on fresh processes in a folder of its own (a PX4
    starved twice fails the test)."""
    first = tmp_path / "first"
    first.mkdir()
    try:
        return fly(first)
    except AssertionError:
        if not any(PX4_STARVED.search(log.read_text(errors="replace")) for log in first.glob("px4-*.log")):
            raise
    again = tmp_path / "again"
    again.mkdir()
    return fly(again)


def pytest_collection_modifyitems(items):
    for item in items:
        if "conformance" in str(item.fspath):
            # PX4 in the loop (test_px4_hil.py: instances 1-3 and 9, in lockstep with the SITL,
            # so indifferent to load) beside the real-time comparisons (instances 4-8)
            group = "px4_hil" if item.fspath.basename == "test_px4_hil.py" else "px4"
            item.add_marker(pytest.mark.xdist_group(group))
            if PX4_DIR is None:
                item.add_marker(pytest.mark.skip(reason="real PX4 not found: neither $PX4_DIR nor ../shared/px4/ "
                                                        "holds run-sih.sh"))


def _start_both(folder: Path, instance: int):
    """PX4 and the SITL, started side by side, each behind a connected ground station."""
    px4 = Px4Instance(PX4_DIR, instance, log_dir=folder)
    sitl = None
    stations = {}
    try:
        sitl = SitlProcess(["--preflight", "1.0"], 1, folder)
        px4.wait_ready()
        stations["px4"] = GroundStation(px4.ports.gcs, px4.ports.sys_id)
        stations["sitl"] = GroundStation(("127.0.0.1", sitl.ports.gcs_bind), 1)
        for gs in stations.values():
            gs.connect()
            assert gs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.system_status == 3, 20.0), \
                "not ready to arm"
        yield stations
    finally:
        for gs in stations.values():
            gs.close()
        px4.stop()
        if sitl is not None:
            sitl.stop()


@pytest.fixture
def vehicles(tmp_path):
    """{"px4": GroundStation, "sitl": GroundStation}, both connected and ready to arm: fresh
    processes for a test that flies."""
    yield from _start_both(tmp_path, PX4_INSTANCE["flying"])


@pytest.fixture(scope="module")
def grounded(tmp_path_factory):
    """The same, shared by the tests of a module that stay on the ground; each leaves the
    vehicles disarmed in AUTO.LOITER."""
    yield from _start_both(tmp_path_factory.mktemp("grounded"), PX4_INSTANCE["grounded"])
