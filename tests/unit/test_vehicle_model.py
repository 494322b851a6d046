"""Vehicle files: the shipped ones load; bad values are named with their range."""

import tomllib

import pytest

from sitl.validate import ConfigError
from sitl.vehicle_model import load_vehicle_model, parse_vehicle_model


@pytest.mark.parametrize("name", ["paper000_quad", "paper003_quad"])
def test_shipped_vehicles_load(configs_dir, name):
    model = load_vehicle_model(configs_dir / "vehicles" / f"{name}.toml")
    assert model.name == name
    assert 0.1 < model.hover_thrust < 0.9


def test_paper_values(configs_dir):
    m000 = load_vehicle_model(configs_dir / "vehicles" / "paper000_quad.toml")
    assert m000.mass_kg == 1.0 and m000.arm_length_m == 0.15
    assert m000.max_thrust_n == pytest.approx(18.0)
    m003 = load_vehicle_model(configs_dir / "vehicles" / "paper003_quad.toml")
    assert (m003.thrust_coef_n_s2, m003.torque_coef_n_m_s2, m003.arm_length_m) == (1.32e-5, 1.07e-7, 0.3778)


def base_table(configs_dir):
    with open(configs_dir / "vehicles" / "paper000_quad.toml", "rb") as f:
        return tomllib.load(f)


@pytest.mark.parametrize(
    "field, value, needle",
    [
        ("mass_kg", -1.0, "mass_kg = -1 is out of range (allowed 0.01 .. 1000 kg)"),
        ("motor_time_constant_s", 0.0, "motor_time_constant_s = 0 is out of range"),
        ("inertia_kg_m2", [0.1, 0.1], "inertia_kg_m2"),
        ("inertia_kg_m2", [0.1, 0.1, -2.0], "inertia_kg_m2[2] = -2 is out of range"),
        ("rotor_speed_min_rad_s", 2000.0, "must be below rotor_speed_max_rad_s"),
        ("mass_kg", 5.0, "cannot lift mass_kg = 5"),
        ("arm_length_m", "long", "arm_length_m = 'long' is not a number"),
        ("colour", "red", "unknown field(s) colour"),
    ],
)
def test_bad_values_name_the_field(configs_dir, field, value, needle):
    table = base_table(configs_dir)
    table[field] = value
    with pytest.raises(ConfigError) as err:
        parse_vehicle_model(table, "x.toml")
    assert needle in str(err.value)
    assert str(err.value).startswith("x.toml: ")
