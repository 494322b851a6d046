"""The companion, unchanged, flying real PX4 v1.16 SIH (issue: real PX4 in the loop, part 1).

PX4 runs at PX4_SIM_SPEED_FACTOR 2 here (the companion keeps every wait on the vehicle's clock,
so the flight is the one it flies at 1x; `gcs run --autopilot px4` measured the same tracking at
1x and 3x). Instance 4: away from the side-by-side tests' instances and a user's 0.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from gcs.logs import columns, rows_by_sysid
from gcs.px4 import Px4Instance
from gcs.px4_run import ONBOARD_REMOTE_BASE, run_on_px4, write_overlay
from tests.conformance.conftest import PX4_DIR, once_more_if_px4_starved
from tests.conformance.ground_station import GroundStation
from tests.system.conftest import ROOT

INSTANCE = 4
SPEED = 2.0
SQUARE1 = ROOT / "configs" / "scenarios" / "square1.toml"
AUTO, LOITER, OFFBOARD = 4, 3, 6


def flown_rms_m(companion_csv: Path) -> float:
    """RMS of the companion's estimate from its reference during the mission."""
    rows = [r for r in rows_by_sysid(companion_csv)[INSTANCE + 1] if r["phase"] == "mission"]
    e = columns(rows, "est_x_m", "est_y_m", "est_z_m") - columns(rows, "ref_x_m", "ref_y_m", "ref_z_m")
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def px4_processes(instance: int) -> list[str]:
    out = subprocess.run(["pgrep", "-af", f"bin/px4 -i {instance} "], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line]


@pytest.mark.slow
@pytest.mark.parametrize("estimate", ["mocap", "autopilot"])
def test_the_companion_flies_the_square_on_real_px4(tmp_path, estimate):
    """Takeoff, the offboard square and landing, from PX4 SIH's ground truth as motion capture or
    from PX4's own estimate (ODOMETRY); every process stopped afterwards."""
    before = set(Path(tempfile.gettempdir()).glob(f"px4-{INSTANCE}-*"))  # a killed run's are not this test's
    result = run_on_px4(SQUARE1, tmp_path, timeout_s=120.0, speed=SPEED, instance_base=INSTANCE, estimate=estimate)
    s = result.summary
    assert result.companion_exit_code == 0 and s["px4_exit_codes"] == [0], (tmp_path / "companion.log").read_text()
    vehicle = s["vehicles"][0]
    assert vehicle["mission_samples"] > 500
    flown = flown_rms_m(tmp_path / "companion.csv")
    if estimate == "mocap":
        # 0.22-0.24 m at 1x and 3x (the project's SITL flies the same square within 0.04 m); the
        # estimate 0.015-0.020 m from the truth on a quiet machine, 0.030 with the PX4-in-the-loop
        # tests flying beside it (the bridge stamps PX4's truth late under load: docs/px4.md)
        assert flown < 0.35 and vehicle["pos_rms_error_m"] < 0.35 and vehicle["est_pos_rms_error_m"] < 0.045
    else:
        # PX4 SIH's own estimate (GPS, baro) wanders 0.7-0.9 m RMS from its truth, and its
        # corrections shake the flight: 0.36-0.53 m from the reference, 1.0-1.4 m from the truth
        assert flown < 0.8 and vehicle["est_pos_rms_error_m"] < 1.5 and vehicle["pos_rms_error_m"] < 2.0
    assert s["real_time_factor"] > 1.2
    assert not px4_processes(INSTANCE) and set(Path(tempfile.gettempdir()).glob(f"px4-{INSTANCE}-*")) <= before


@pytest.mark.slow
def test_a_stopped_companion_leaves_px4_holding(tmp_path):
    """The companion flies from PX4's own estimate; killed mid-mission, PX4's offboard-loss
    failsafe takes over with the action the companion set (COM_OBL_RC_ACT 5: Hold): the vehicle
    holds its altitude; a ground station then lands it."""
    once_more_if_px4_starved(tmp_path, stopped_companion_leaves_px4_holding)


def stopped_companion_leaves_px4_holding(folder: Path) -> None:
    px4 = Px4Instance(PX4_DIR, INSTANCE, SPEED, log_dir=folder)
    try:
        px4.wait_ready()
        overlay = write_overlay(SQUARE1, folder, 1.0, 20.0, "autopilot")
        log = open(folder / "companion.log", "w")
        companion = subprocess.Popen([sys.executable, "-m", "flightstack", "run", str(overlay), "--timeout", "120",
                                      "--connect", f"udpin://127.0.0.1:{ONBOARD_REMOTE_BASE + INSTANCE}"],
                                     stdout=log, stderr=subprocess.STDOUT)
        gs = GroundStation(px4.ports.gcs, px4.ports.sys_id)
        try:
            gs.connect()
            deadline = time.monotonic() + 60.0
            while "mission started" not in (folder / "companion.log").read_text():
                assert time.monotonic() < deadline and companion.poll() is None, (folder / "companion.log").read_text()
                gs.collect(0.2)
            gs.collect(1.0)
            assert gs.beat().main_mode == OFFBOARD
            # killed in level flight: PX4's Hold keeps the altitude where it engages, so a kill during
            # a climb would be followed by a return to that altitude (a 0.4 m move in the check below)
            while abs(gs.position().vz) > 0.1:
                assert time.monotonic() < deadline + 20.0, "never in level flight"
            companion.send_signal(signal.SIGKILL)
            companion.wait()
            to_hold_s = gs.wait_mode(AUTO, LOITER, 5.0)
            assert to_hold_s is not None, gs.texts
            # timed by PX4's own clock (a PX4 starved of CPU runs slow): braked 3 s after Hold
            # engaged, then 4 s of holding. PX4's own estimate wanders with its barometer: it moved
            # 0.03-0.15 m in those 4 s on a quiet machine, 0.20-0.33 m beside CPU burners and in CI;
            # the Land failsafe would have descended ~2.8 m (MPC_LAND_SPEED 0.7 m/s)
            hold_ms = gs.position().time_boot_ms
            z0 = gs.position_at(hold_ms + 3000, timeout_s=15.0).z
            z1 = gs.position_at(hold_ms + 7000, timeout_s=15.0).z
            # holding, and in the air by PX4's own land detector (its height above home wanders a metre
            # with the barometer: 1.24 m and 1.42 m of a 2.5 m flight seen in make test runs)
            state = gs.wait_type("EXTENDED_SYS_STATE", 3.0)
            assert abs(z1 - z0) < 0.5 and state is not None and state.landed_state == M.MAV_LANDED_STATE_IN_AIR
            # COM_OF_LOSS_T (1 s, times the speed factor in PX4's start script: 2 s of its clock) and a
            # heartbeat (1 Hz by its clock): 2.57 s measured
            assert to_hold_s < 3.5
            assert gs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
            assert gs.wait_disarmed(40.0) is not None
        finally:
            if companion.poll() is None:
                companion.kill()
                companion.wait()
            log.close()
            gs.close()
    finally:
        px4.stop()
