"""Scenario files validate on load; the CLI refuses a bad one before opening any port."""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sitl.scenario import default_scenario, grid_positions, load_scenario, parse_scenario
from sitl.schema import ConfigError, load_scenario_file

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

ROOT = Path(__file__).resolve().parents[2]


PAYLOAD = "[[vehicles]]\n[payload]\nmass_kg = 0.5\nstart_ned_m = [0, 0, 0]\n"


def write(tmp_path, body: str) -> Path:
    (tmp_path / "scenarios").mkdir(exist_ok=True)
    p = tmp_path / "scenarios" / "s.toml"
    p.write_text(textwrap.dedent(body))
    return p


def test_every_shipped_scenario_reads_alike_for_both_processes(configs_dir):
    """The SITL and the companion accept every shipped scenario and agree on what they share:
    the name, the seed, the vehicles (distinct start points); a payload's system id follows the
    vehicles'; the physics divides into whole control periods."""
    from flightstack import config

    for path in sorted((configs_dir / "scenarios").glob("*.toml")):
        s, c = load_scenario(path), config.load(path)
        assert (s.name, s.sim.seed, len(s.vehicles)) == (c.name, c.seed, c.n_vehicles), path.name
        assert len({v.start_ned_m for v in s.vehicles}) == len(s.vehicles)
        if s.payload is not None and s.payload_sys_id == 0:
            assert s.payload_system == len(s.vehicles) + 1
        assert s.sim.physics_steps_per_tick * s.sim.physics_dt_us * s.sim.autopilot_rate_hz == 1_000_000


@pytest.mark.parametrize(
    "body, needle",
    [
        ('[sim]\nrate_hz = 7\n[[vehicles]]\n',
         'sim.rate_hz = 7: out of range (allowed 100 .. 10000)'),
        ('[sim]\nrate_hz = 1000\nautopilot_rate_hz = 300\n[[vehicles]]\n',
         'sim: rate_hz = 1000 must divide 1000000 and be a multiple of autopilot_rate_hz = 300'),
        ('[pace]\nmode = "fast"\n[[vehicles]]\n',
         "pace.mode = 'fast': must be one of 'realtime', 'speedup', 'lockstep' or 'unpaced'"),
        ('[pace]\nspeedup = 0\n[[vehicles]]\n',
         'pace.speedup = 0: out of range (allowed 0.01 .. 1000)'),
        ('[home]\nlat_deg = 95\n[[vehicles]]\n',
         'home.lat_deg = 95: out of range (allowed -89 .. 89 deg)'),
        ('[network]\ngcs_remote_port = 70000\n[[vehicles]]\n',
         'network.gcs_remote_port = 70000: out of range (allowed 1 .. 65535)'),
        ('[params]\nCOM_OF_LOSS_T = 99\n[[vehicles]]\n',
         'params.COM_OF_LOSS_T = 99.0: out of range (a number, allowed 0 .. 60 s)'),
        ('[params]\nNOT_A_PARAM = 1\n[[vehicles]]\n',
         'params.NOT_A_PARAM = 1.0: unknown parameter'),
        ('[[vehicles]]\nmodel = "nope"\n',
         "vehicles[0].model = 'nope': no such vehicle file"),
        ('[[vehicles]]\nstart_ned_m = [0, 0, -3]\n',
         'vehicles[0].start_ned_m[2] = -3: vehicles start on the ground (z = 0)'),
        ('[[vehicles]]\ncolor = 1\n',
         'vehicles[0].color = 1: unknown field'),
        ('[simulation]\n[[vehicles]]\n',
         'simulation = {}: unknown field'),
        ('name = "x"\n',
         'vehicles: missing (a list of 1 .. 250)'),
        ('[[vehicles]]\n[[cables]]\nvehicle = 0\nlength_m = 1\n',
         'cables: [[cables]] given without a [payload]'),
        (PAYLOAD + '',
         'cables: a [payload] needs at least one [[cables]]'),
        (PAYLOAD + '[[cables]]\nvehicle = 1\nlength_m = 1\n',
         'cables[0].vehicle = 1: out of range (allowed 0 .. 0: an index into [[vehicles]])'),
        (PAYLOAD + '[[cables]]\nvehicle = 0\nlength_m = 0.01\n',
         'cables[0].length_m = 0.01: out of range (allowed 0.05 .. 100 m)'),
        (PAYLOAD.replace("[0, 0, 0]", "[3, 0, 0]") + '[[cables]]\nvehicle = 0\nlength_m = 1.5\n',
         'cables[0].length_m = 1.5: the payload starts 3.000 m from vehicle 0, farther than the cable reaches'),
        (PAYLOAD.replace("[0, 0, 0]", "[0, 0, 1]") + '[[cables]]\nvehicle = 0\nlength_m = 1.5\n',
         'payload.start_ned_m[2] = 1: below the ground (z down; 0 rests on it)'),
        (PAYLOAD + 'sys_id = 1\n[[cables]]\nvehicle = 0\nlength_m = 1.5\n',
         "payload.sys_id = 1: a vehicle's (they are 1 .. 1); 0 (the default) gives 2"),
        (PAYLOAD + '[[cables]]\nvehicle = 0\nlength_m = 1.5\nstrength_n = 3\n',
         'cables[0].strength_n = 3: unknown field'),
        (PAYLOAD + '[[cables]]\nvehicle = 0\nlength_m = 1.5\n[sensors.cable]\nnoise_deg = 90\n',
         'sensors.cable.noise_deg = 90: out of range (allowed 0 .. 30 deg)'),
        ('[[vehicles]]\n[sensors.load_cell]\nenabled = 1\n',
         'sensors.load_cell.enabled = 1: not true or false'),
        ('[[vehicles]]\n[sensors.lidar]\n',
         'sensors.lidar = {}: unknown field'),
        ('[[vehicles]]\n[arm]\nmodel = "nope"\n',
         "arm.model = 'nope': no such arm file"),
        ('[[vehicles]]\n[arm]\nmodel = "paper003_arm"\ninitial_joints_rad = [0, 0]\n',
         'arm.initial_joints_rad = [0.0, 0.0]: must list 4 angles (one per joint of paper003_arm)'),
        ('[[vehicles]]\n[arm]\nmodel = "paper003_arm"\nservo_rate_max_rad_s = 0\n',
         'arm.servo_rate_max_rad_s = 0: out of range (allowed 0.01 .. 100 rad/s)'),
        ('[[vehicles]]\n[arm]\nmodel = "paper003_arm"\n[[arm.loads]]\nt_s = 5\nmass_kg = -1\n',
         'arm.loads[0].mass_kg = -1: out of range (allowed 0 .. 100 kg)'),
        ('[[vehicles]]\n[[disturbances]]\nt_s = 40\ntorque_frd_nm = [500, 0, 0]\n',
         'disturbances[0].torque_frd_nm[0] = 500: out of range (allowed -100 .. 100 N m)'),
        (PAYLOAD + '[[cables]]\nvehicle = 0\nlength_m = 1.5\n[arm]\nmodel = "paper003_arm"\n',
         'arm, payload: an [arm] and a [payload] together are not modelled (one or the other)'),
    ],
)
def test_bad_scenarios_name_the_field(tmp_path, body, needle):
    with pytest.raises(ConfigError) as err:
        load_scenario(write(tmp_path, body))
    assert needle in str(err.value)
    assert str(tmp_path) in str(err.value)


def test_cli_refuses_a_bad_file_and_starts_nothing(tmp_path):
    path = write(tmp_path, "[sim]\nduration_s = -1\n[[vehicles]]\n")
    out = subprocess.run([sys.executable, "-m", "sitl", "run", str(path)], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2
    assert "sim.duration_s = -1: out of range (allowed 0 .. 1e+07 s)" in out.stderr
    assert "sitl: running" not in out.stdout


def test_grid_and_vehicle_count():
    assert grid_positions(4) == [(0.0, 0.0, 0.0), (0.0, 2.0, 0.0), (2.0, 0.0, 0.0), (2.0, 2.0, 0.0)]
    s = default_scenario(1).with_vehicle_count(10)
    assert len(s.vehicles) == 10 and len({v.start_ned_m for v in s.vehicles}) == 10


def test_a_dual_arm_mission_without_arms_is_refused(tmp_path):
    """Paper 002's mission flies cable-driven arms: without [arms] nothing starts."""
    path = tmp_path / "no_arms.toml"
    path.write_text(f'extends = "{CONFIGS / "scenarios" / "dual_arm_step.toml"}"\n')
    table = load_scenario_file(path)
    table.pop("arms")
    with pytest.raises(ConfigError, match=r"needs \[arms\]"):
        parse_scenario(table, str(path), path.parent)
