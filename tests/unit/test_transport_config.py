"""The transport mission and fixed-time controller tables: parsed, validated, analysed."""

import json
from pathlib import Path

import numpy as np
import pytest

from flightstack import cli, config
from flightstack.planning import wrench

SCENARIOS = Path(__file__).resolve().parents[2] / "configs" / "scenarios"
MISSION = """[[vehicles]]
start_ned_m = [0.0, 0.0, 0.0]
[[vehicles]]
start_ned_m = [0.0, 2.0, 0.0]
[[vehicles]]
start_ned_m = [2.0, 0.0, 0.0]
[companion.controller]
kind = "fixed_time_smc"
{controller}
[companion.mission]
kind = "transport"
payload_mass_kg = 0.5
cable_lengths_m = {lengths}
initial_directions = {directions}
waypoints_m = [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0]]
waypoint_times_s = {times}
"""
GOOD = dict(controller="", lengths="[1.5, 1.5, 1.5]", times="[0.0, 5.0]",
            directions="[[0.5774, 0.0, 0.8165], [-0.2887, 0.5, 0.8165], [-0.2887, -0.5, 0.8165]]")


def load(tmp_path, **changes):
    p = tmp_path / "t.toml"
    p.write_text(MISSION.format(**{**GOOD, **changes}))
    return config.load(p)


def test_the_shipped_transport_controllers_meet_eq39():
    """Eq. 39's gain condition holds for every shipped transport scenario's controller (with the
    0.4 bound on the disturbance the docs derive), printed gains and tether10's alike."""
    for name in ("tether3", "tether10_printed", "tether10"):
        cfg = config.load(SCENARIOS / f"{name}.toml")
        assert cfg.mission.kind == "transport" and cfg.controller.meets_eq39(0.4), name


@pytest.mark.parametrize("changes, message", [
    (dict(lengths="[1.5, 1.5]"), r"companion.mission.cable_lengths_m = \[1.5, 1.5\]: must list one per vehicle \(3"),
    (dict(lengths="[1.5, 1.5, 0.0]"), r"cable_lengths_m\[2\] = 0.0: out of range \(allowed 0.05 .. 100 m\)"),
    (dict(directions="[[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]"), r"initial_directions = .*: must list one per vehicle \(3"),
    (dict(directions="[[0.0, 0.0, 1.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]"), "must be a unit vector pointing up"),
    (dict(directions="[[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]"), "must be a unit vector pointing up"),
    (dict(times="[0.0]"), "waypoint_times_s must give one time per waypoint"),
    (dict(times="[5.0, 5.0]"), "waypoint_times_s must increase"),
    (dict(controller="alpha1 = 1.5"), r"companion.controller.alpha1 = 1.5: out of range \(allowed 0.01 .. 0.99\)"),
    (dict(controller="gain = 3"), "companion.controller.gain = 3: unknown field"),
    (dict(times="[0.0, 5.0]\ndamping_gamma_theta = -1.0"), r"damping_gamma_theta = -1.0: out of range \(allowed 0 .. 100\)"),
])
def test_bad_transport_tables_name_the_field(tmp_path, changes, message):
    with pytest.raises(config.ConfigError, match=message):
        load(tmp_path, **changes)


def test_a_bad_mission_kind_is_named(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text("[[vehicles]]\n[companion.mission]\nkind = \"carry\"\n")
    with pytest.raises(config.ConfigError, match="companion.mission.kind = 'carry': must be one of 'square', 'transport'"):
        config.load(p)


def test_wrench_command_prints_and_writes_the_margin(tmp_path, capsys):
    assert cli.main(["wrench", str(SCENARIOS / "tether3.toml"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "wrench.json").read_text())
    m = config.load(SCENARIOS / "tether3.toml").mission
    gamma = wrench.tension_margin(np.array(m.initial_directions), 1.0, 18.0, 0.1, 0.5, T_cap_n=10.0)
    assert summary["margin_n"] == pytest.approx(gamma, abs=1e-6) and gamma > 0.0
    assert f"{gamma:.3f} N" in out
    lo, hi = summary["mass_range_kg"]
    assert lo < 0.5 < hi  # the payload is carriable, as the margin says
    by_angle = summary["heaviest_by_elevation_kg"]
    assert all(a < b for a, b in zip(by_angle, by_angle[1:]))  # fig. 2: steeper cables carry more
    assert (tmp_path / "wrench_elevation.png").stat().st_size > 0 and (tmp_path / "wrench_acceleration.png").exists()


def test_wrench_command_refuses_a_scenario_without_transport(capsys):
    assert cli.main(["wrench", str(SCENARIOS / "formation3.toml")]) == 2
    assert "not \"transport\"" in capsys.readouterr().err


def test_swing_scenarios_load_and_the_controller_can_be_chosen():
    from flightstack.control.hierarchical import HierarchicalGains, SlidingModeGains

    for name, m, l in (("swing1", 0.075, 0.535), ("swing2", 0.075, 0.535), ("swing3", 0.060, 0.4)):
        cfg = config.load(SCENARIOS / f"{name}.toml")
        assert (cfg.mission.kind, cfg.mission.payload_mass_kg, cfg.mission.cable_length_m) == ("swing", m, l)
        assert cfg.mission.correction and isinstance(cfg.controller, HierarchicalGains)
        assert config.method_of(cfg) == "correction"
        smc = config.with_method(cfg, "sliding_mode")
        assert isinstance(smc.controller, SlidingModeGains) and not smc.mission.correction
        assert config.method_of(smc) == "sliding_mode"
        assert not config.with_method(cfg, "hierarchical").mission.correction
        assert config.with_method(cfg, "correction").mission.correction
    with pytest.raises(config.ConfigError, match="the transport mission has no methods"):
        config.with_method(config.load(SCENARIOS / "tether3.toml"), "correction")


SWING = """[[vehicles]]
{second}
[companion.mission]
kind = "swing"
payload_mass_kg = 0.075
cable_length_m = 0.535
start_m = [-0.5, 1.3, 1.0]
amplitude_m = [0.5, 0.6, 0.3]
rate_per_s2 = [0.4, 0.4, 0.4]
{extra}
"""


@pytest.mark.parametrize("second, extra, message", [
    ("[[vehicles]]\nstart_ned_m = [0.0, 2.0, 0.0]", "", r"flies one vehicle \(\[\[vehicles\]\] lists 2\)"),
    ("", "correction = 1", "companion.mission.correction = 1: not true or false"),
    ("", "rate_per_s2 = [0.4, 0.4]", "rate_per_s2"),
    ("", "gamma_x = 0.0", r"gamma_x = 0.0: out of range \(allowed 0.01 .. 100\)"),
    ("", "cable_length_m = 50.0", r"cable_length_m = 50.0: out of range \(allowed 0.05 .. 20 m\)"),
])
def test_bad_swing_tables_name_the_field(tmp_path, second, extra, message):
    p = tmp_path / "s.toml"
    text = SWING.format(second=second, extra=extra)
    if "rate_per_s2 = [0.4, 0.4]" in extra:
        text = text.replace("rate_per_s2 = [0.4, 0.4, 0.4]\n", "")
    if "cable_length_m = 50.0" in extra:
        text = text.replace("cable_length_m = 0.535\n", "")
    p.write_text(text)
    with pytest.raises(config.ConfigError, match=message):
        config.load(p)


def test_prepare_changes_no_reference_bit_for_bit():
    """`TransportMission.prepare` (the companion's work for the next period while it waits) only
    warms the plan's cache: every vehicle's reference at every time is the same float with or
    without it, whether it guessed the time asked for or another."""
    from types import SimpleNamespace

    from flightstack.control.base import Reference
    from flightstack.missions import FleetSettings
    from flightstack.missions.transport.mission import TransportMission

    cfg = config.load(SCENARIOS / "tether3.toml")
    fleet = FleetSettings(cfg.n_vehicles, cfg.companion.control_rate_hz, SCENARIOS)

    def started() -> TransportMission:
        mission = TransportMission(cfg.mission, fleet, lambda text: None)
        vehicles = [SimpleNamespace(index=i, vehicle=SimpleNamespace(mass_kg=cfg.mission.vehicle_mass_kg,
                                                                     thrust_max_n=cfg.mission.thrust_max_n),
                                    hold=Reference(np.array([2.0 * i, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0),
                                    log=lambda text: None) for i in range(cfg.n_vehicles)]
        mission.start(vehicles, 10.0)
        return mission

    def bits(r: Reference) -> list:
        return [np.asarray(v, float).tobytes() for v in (r.position_enu_m, r.velocity_enu_m_s, r.acceleration_enu_m_s2)]

    plain, prepared = started(), started()
    times = [10.0 + k * 0.004 for k in range(0, int((plain.end_s - 10.0) / 0.004), 37)]
    assert len(times) > 100 and any(0.0 <= t - 10.0 - cfg.mission.approach_s <= plain.plan.end_s for t in times)
    for k, t in enumerate(times):
        prepared.prepare(t if k % 3 else t + 0.004)  # right, or a wrong guess
        for i in range(cfg.n_vehicles):
            assert bits(prepared.reference(i, t)) == bits(plain.reference(i, t)), (i, t)
