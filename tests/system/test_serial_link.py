"""The SITL and the companion on a serial line: a pseudo-terminal pair on this machine (no
hardware here), as a flight controller's TELEM port would be (serial:///dev/...:921600)."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import threading
import tty

import pytest

from tests.system.conftest import ROOT, SitlProcess

pytestmark = pytest.mark.slow
# without motion capture: a pose on its own UDP socket and telemetry on a serial line arrive
# in no fixed order, so a flight on them can differ run to run (docs/px4.md, "Serial links and clocks")
SQUARE1 = ROOT / "configs" / "scenarios" / "square1_no_mocap.toml"


@pytest.fixture
def serial_line():
    """Two pseudo-terminals joined back to back by a relay thread: (one end's path, the other's),
    as a cable between a flight controller and a companion computer."""
    ends = [os.openpty() for _ in range(2)]
    for _, slave in ends:
        tty.setraw(slave)
    masters = [m for m, _ in ends]
    stop = threading.Event()

    def relay():
        while not stop.is_set():
            ready, _, _ = select.select(masters, [], [], 0.1)
            for m in ready:
                try:
                    data = os.read(m, 65536)
                except OSError:  # no process has the other end open yet
                    continue
                os.write(masters[1 - masters.index(m)], data)

    thread = threading.Thread(target=relay, daemon=True)
    thread.start()
    yield tuple(os.ttyname(slave) for _, slave in ends)
    stop.set()
    thread.join(2.0)
    for m, s in ends:
        os.close(m)
        os.close(s)


def fly(tmp_path, name: str, sitl_args: list[str], connect: str | None) -> dict:
    """square1 in lockstep; the companion's manifest, its log kept in tmp_path/name.csv."""
    sitl = SitlProcess([str(SQUARE1), "--lockstep", *sitl_args], 1, tmp_path)
    try:
        connect = connect or f"udpin://127.0.0.1:{sitl.ports.onboard_remote}"
        manifest = tmp_path / f"{name}.json"
        done = subprocess.run([sys.executable, "-m", "flightstack", "run", str(SQUARE1), "--connect", connect,
                               "--mocap", f"udpin://127.0.0.1:{sitl.ports.mocap_remote}", "--timeout", "120",
                               "--log", str(tmp_path / f"{name}.csv"), "--manifest", str(manifest)],
                              capture_output=True, text=True, timeout=180, cwd=ROOT)
        assert done.returncode == 0, done.stdout + done.stderr
        return json.loads(manifest.read_text())
    finally:
        sitl.stop()


def test_a_flight_over_a_serial_line_is_the_flight_over_udp(tmp_path, serial_line):
    """Lockstep over a byte stream (frames split across reads, several per read) gives the same
    flight as over UDP datagrams, bit for bit; TIMESYNC measures the line."""
    sitl_end, companion_end = serial_line
    over_serial = fly(tmp_path, "serial", ["--onboard-serial", f"serial://{sitl_end}:921600"],
                      f"serial://{companion_end}:921600")
    fly(tmp_path, "udp", [], None)
    assert (tmp_path / "serial.csv").read_bytes() == (tmp_path / "udp.csv").read_bytes()
    link = over_serial["link"]
    assert not any("malformed" in k or "rejected" in k for k in link), link
    sync = over_serial["vehicles"][0]["timesync"]
    assert sync["exchanges"] >= 5 and sync["round_trip_ms"]["min"] < 50.0, sync
