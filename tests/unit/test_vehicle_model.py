"""Vehicle files: the shipped ones describe flyable vehicles; bad values are named with their range."""

import tomllib

import pytest

from sitl.schema import ConfigError
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model


@pytest.mark.parametrize("name", ["paper000_quad", "paper001_quad", "paper003_quad"])
def test_shipped_vehicles_hover_within_their_thrust(configs_dir, name):
    """Hover thrust (normalised) times the thrust at full speed is the weight, with margin left,
    and four rotors at the hover speed carry it."""
    m = load_vehicle_model(configs_dir / "vehicles" / f"{name}.toml")
    assert m.name == name and 0.1 < m.hover_thrust < 0.9
    assert m.hover_thrust * m.max_thrust_n == pytest.approx(m.mass_kg * GRAVITY_M_S2)
    assert 4 * m.thrust_coef_n_s2 * m.hover_rotor_speed_rad_s**2 == pytest.approx(m.mass_kg * GRAVITY_M_S2)
    assert m.rotor_speed_min_rad_s < m.hover_rotor_speed_rad_s < m.rotor_speed_max_rad_s


@pytest.mark.parametrize(
    "field, value, needle",
    [
        ("mass_kg", -1.0, "mass_kg = -1.0: out of range (allowed 0.01 .. 1000 kg)"),
        ("motor_time_constant_s", 0.0, "motor_time_constant_s = 0.0: out of range (allowed 0.002 .. 1 s)"),
        ("inertia_kg_m2", [0.1, 0.1], "inertia_kg_m2 = [0.1, 0.1]: wrong length (a list of 3 numbers"),
        ("inertia_kg_m2", [0.1, 0.1, -2.0], "inertia_kg_m2[2] = -2.0: out of range (allowed 1e-06 .. 100 kg m^2)"),
        ("rotor_speed_min_rad_s", 2000.0, "must be below rotor_speed_max_rad_s"),
        ("mass_kg", 5.0, "cannot lift mass_kg = 5"),
        ("arm_length_m", "long", "arm_length_m = 'long': not a number (allowed 0.01 .. 5 m)"),
        ("colour", "red", "colour = 'red': unknown field"),
        ("mass_kg", float("nan"), "mass_kg = nan: out of range"),
    ],
)
def test_bad_values_name_the_field(configs_dir, tmp_path, field, value, needle):
    with open(configs_dir / "vehicles" / "paper000_quad.toml", "rb") as f:
        table = tomllib.load(f)
    table[field] = value
    path = tmp_path / "x.toml"
    path.write_text("\n".join(f"{k} = {v!r}".replace("'", '"').replace("nan", "nan") for k, v in table.items()))
    with pytest.raises(ConfigError) as err:
        load_vehicle_model(path)
    assert needle in str(err.value).replace('"', "'")
    assert str(err.value).startswith(f"{path}: ")
