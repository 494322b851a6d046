"""Paper 003 end to end: manipulator_stiff (ERRATA's beta = 10) flown compensated and not, in
lockstep; §5.2's beta = 0.5 flown compensated, the uncompensated vehicle reported as diverged
rather than crashing the tools."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from gcs.logs import columns, rows_by_sysid
from gcs.runner import run_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def shortened(tmp_path: Path, name: str, seconds: float) -> Path:
    """The scenario with its mission (eq. 29-30) cut to `seconds` of the paper's time: an overlay."""
    path = tmp_path / f"{name}_{int(seconds)}.toml"
    path.write_text(f'extends = "{ROOT / "configs" / "scenarios" / f"{name}.toml"}"\n'
                    f"[companion.mission]\nduration_s = {seconds}\n")
    return path


@pytest.fixture(scope="module")
def compensated(tmp_path_factory) -> Path:
    """manipulator_stiff flown compensated for 62 s: the run folder (shared by the tests of one
    xdist group, so that it is flown once)."""
    tmp = tmp_path_factory.mktemp("compensated")
    run = run_scenario(shortened(tmp, "manipulator_stiff", 62.0), tmp / "compensated", "lockstep", 300,
                       controller="compensated")
    assert run.companion_exit_code == 0 and run.sitl_exit_code == 0, (tmp / "compensated" / "companion.log").read_text()
    return tmp / "compensated"


@pytest.mark.xdist_group("manipulator_stiff")
def test_compensation_holds_the_attitude_the_uncompensated_loop_cannot(compensated, tmp_path):
    """62 s of eq. 29-30 with the roll impulse at the paper's 40 s. Measured (100 s, beta = 10):
    attitude error amplitude 0.050 rad compensated against 0.29 uncompensated, position RMS
    0.34 m against 6.2 m (the uncompensated vehicle leans on the thrust's moment about its
    centre of gravity and the soft position loop, K_p = 0.25, lets it drift), the CoG estimate
    within 0.5 mm RMS of the truth. Bounds: compensated below a third of uncompensated on
    attitude amplitude and on position RMS; CoG estimate under 2 mm RMS; neither run diverges.
    (The settling times after the 10 ms impulse are not compared: at beta = 10 it moves the
    attitude less than the noise floor, docs/manipulator.md.)"""
    run = run_scenario(shortened(tmp_path, "manipulator_stiff", 62.0), tmp_path / "uncompensated", "lockstep", 300,
                       controller="uncompensated")
    assert run.companion_exit_code == 0 and run.sitl_exit_code == 0, \
        (tmp_path / "uncompensated" / "companion.log").read_text()
    c = json.loads((compensated / "summary.json").read_text())["manipulator"]
    u = run.summary["manipulator"]
    assert not c["diverged"] and not u["diverged"]
    assert c["attitude_amplitude_rad"] < u["attitude_amplitude_rad"] / 3
    assert c["pos_rms_error_m"] < u["pos_rms_error_m"] / 3
    assert c["cog_est_rms_error_m"] < 0.002 and u["cog_est_rms_error_m"] < 0.002
    for name in ("cog_body.png", "manipulator_tracking.png", "manipulator_attitude.png", "manipulator_torques.png",
                 "manipulator_compensation.png"):
        assert (compensated / name).stat().st_size > 1000
    # the estimates reached the ground station: forwarded by the autopilot into the flight's tlog
    log = mavutil.mavlink_connection(str(compensated / "flight.tlog"))
    seen = set()
    while (m := log.recv_match(type=["DEBUG_VECT", "NAMED_VALUE_FLOAT"])) is not None:
        if m.get_srcSystem() == 245:
            seen.add(m.name)
    assert {"COG", "COG_SIG", "MD_KG", "MD_SIG_KG"} <= seen


@pytest.mark.xdist_group("manipulator_stiff")
def test_the_compensation_goes_through_q_of_s_only_when_asked(compensated, tmp_path):
    """compensated and compensated_unfiltered are two flights: the autopilot applies r_G x (0, 0,
    -T) through Q(s) in the first (BST_COMP 1: the applied torque lags the raw one where r_G
    steps, when its estimate first arrives and at 50 Hz after), unchanged in the second (BST_COMP
    2). On eq. 29's slow joints they fly almost alike (docs/manipulator.md); this checks the
    paths, in the truth log the SITL keeps of the autopilot's compensation."""
    run = run_scenario(shortened(tmp_path, "manipulator_stiff", 10.0), tmp_path / "compensated_unfiltered",
                       "lockstep", 300, controller="compensated_unfiltered")
    assert run.companion_exit_code == 0, (tmp_path / "compensated_unfiltered" / "companion.log").read_text()
    applied_minus_raw = {}
    for name, folder in (("compensated", compensated), ("compensated_unfiltered", tmp_path / "compensated_unfiltered")):
        a = columns(rows_by_sysid(folder / "truth.csv")[1], "comp_raw_x_nm", "comp_raw_y_nm", "comp_x_nm",
                    "comp_y_nm")
        assert np.abs(a[:, 0:2]).max() > 0.1  # the compensation acts (the arm stretched out)
        applied_minus_raw[name] = np.abs(a[:, 2:4] - a[:, 0:2]).max()
    assert applied_minus_raw["compensated_unfiltered"] == 0.0
    assert applied_minus_raw["compensated"] > 0.01
    # and they are two flights: alike to the bit until the compensation starts, then apart
    # (measured over the first 30 s: up to 0.9 mrad of attitude)
    q = {name: {r[0]: r[1:] for r in columns(rows_by_sysid(folder / "truth.csv")[1], "t_s", "qw", "qx", "qy", "qz")}
         for name, folder in (("filtered", compensated), ("unfiltered", tmp_path / "compensated_unfiltered"))}
    common = sorted(set(q["filtered"]) & set(q["unfiltered"]))
    apart = [2.0 * np.arccos(min(1.0, abs(float(np.dot(q["filtered"][t], q["unfiltered"][t]))))) for t in common]
    assert apart[0] == 0.0 and max(apart) > 1e-4


def test_the_papers_soft_gains_fly_compensated_and_lose_the_uncompensated_vehicle(tmp_path):
    """§5.2's beta = 0.5, 15 s of the paper's time: compensated, the vehicle flies (tilt within
    5 deg); uncompensated, the thrust's moment about the centre of gravity tips it over as soon
    as the paper's loops take over (measured: at 0.2 s), and the summary says so (diverged, and
    when) instead of failing. Before the fix (docs/manipulator.md, "beta = 0.5") both were lost."""
    soft = shortened(tmp_path, "manipulator", 15.0)
    flown = {name: run_scenario(soft, tmp_path / name, "lockstep", 300, controller=name).summary["manipulator"]
             for name in ("compensated", "uncompensated")}
    c, u = flown["compensated"], flown["uncompensated"]
    assert not c["diverged"] and c["attitude_max_tilt_deg"] < 5.0 and c["cog_est_rms_error_m"] < 0.002
    assert u["diverged"] and u["diverged_t_s"] < 5.0 and u["attitude_max_tilt_deg"] > 60.0
