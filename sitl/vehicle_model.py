"""The physical description of a quadrotor, read from `configs/vehicles/*.toml`.

Frames: body FRD (x forward, y right, z down). Rotor layout is the "+" layout of
paper 003 (fig. 2, eq. 5-6): rotor 1 on the left arm, 2 on the front arm, 3 on
the right arm, 4 on the rear arm; rotors 1 and 3 turn counter-clockwise seen
from above, 2 and 4 clockwise. See `sitl.dynamics.quadrotor` for the mixer.
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import ValidationError, model_validator

from sitl.schema import ConfigError, Int, Real, Schema, Text, described, describe, integer, load_toml, real, vec3

GRAVITY_M_S2 = 9.80665


class VehicleModel(Schema):
    """Truth parameters of one quadrotor (SI units, body FRD): a `configs/vehicles/*.toml` file."""

    name: Text = described()
    description: Text = described("")
    mass_kg: Real = real(ge=0.01, le=1000.0, unit="kg")
    inertia_kg_m2: vec3(1e-6, 100.0) = described(unit="kg m^2", doc="diagonal Ixx, Iyy, Izz about the CoM")
    arm_length_m: Real = real(ge=0.01, le=5.0, unit="m", doc="d: CoM to rotor axis")
    thrust_coef_n_s2: Real = real(ge=1e-10, le=1e-2, unit="N s^2/rad^2", doc="b in f_i = b w_i^2")
    torque_coef_n_m_s2: Real = real(ge=1e-12, le=1e-3, unit="N m s^2/rad^2", doc="k in g_i = k w_i^2")
    motor_time_constant_s: Real = real(ge=0.002, le=1.0, unit="s", doc="first-order rotor speed lag")
    rotor_speed_min_rad_s: Real = real(ge=0.0, le=1e4, unit="rad/s", doc="idle speed when armed")
    rotor_speed_max_rad_s: Real = real(ge=1.0, le=1e4, unit="rad/s")
    linear_drag_n_s_m: vec3(0.0, 100.0) = described(unit="N s/m", doc="body-frame drag per axis")
    angular_drag_n_m_s: Real = real(ge=0.0, le=10.0, unit="N m s/rad", doc="rotational damping")
    battery_cells: Int = integer(4, ge=1, le=14)
    battery_capacity_mah: Real = real(5000.0, ge=100.0, le=1e6, unit="mAh")
    hover_current_a: Real = real(10.0, ge=0.1, le=1000.0, unit="A")

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust with every rotor at its maximum speed."""
        return 4.0 * self.thrust_coef_n_s2 * self.rotor_speed_max_rad_s**2

    @property
    def hover_thrust(self) -> float:
        """Normalised collective thrust (0..1) that balances the weight."""
        return self.mass_kg * GRAVITY_M_S2 / self.max_thrust_n

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """Rotor speed at which four rotors carry the weight."""
        return math.sqrt(self.mass_kg * GRAVITY_M_S2 / (4.0 * self.thrust_coef_n_s2))

    @model_validator(mode="after")
    def _flyable(self) -> "VehicleModel":
        if self.rotor_speed_min_rad_s >= self.rotor_speed_max_rad_s:
            raise ValueError(f"rotor_speed_min_rad_s = {self.rotor_speed_min_rad_s:g} must be below "
                             f"rotor_speed_max_rad_s = {self.rotor_speed_max_rad_s:g}")
        if self.hover_thrust > 0.9:
            raise ValueError(f"thrust_coef_n_s2 and rotor_speed_max_rad_s give {self.max_thrust_n:.3g} N at full "
                             f"speed, which cannot lift mass_kg = {self.mass_kg:g} (hover thrust must stay below 90 %)")
        return self


def load_vehicle_model(path: Path) -> VehicleModel:
    """Read and validate `configs/vehicles/NAME.toml`; a `ConfigError` names the bad field."""
    table = load_toml(path, "vehicle")
    try:
        return VehicleModel.model_validate(table)
    except ValidationError as exc:
        raise ConfigError(describe(exc, VehicleModel.model_json_schema(), str(path))) from None
