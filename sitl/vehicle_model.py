"""The physical description of a quadrotor, read from `configs/vehicles/*.toml`.

Frames: body FRD (x forward, y right, z down). Rotor layout is the "+" layout of
paper 003 (fig. 2, eq. 5-6): rotor 1 on the left arm, 2 on the front arm, 3 on
the right arm, 4 on the rear arm; rotors 1 and 3 turn counter-clockwise seen
from above, 2 and 4 clockwise. See `sitl.dynamics.quadrotor` for the mixer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from sitl import validate as v

GRAVITY_M_S2 = 9.80665

_FIELDS = {
    "name",
    "description",
    "mass_kg",
    "inertia_kg_m2",
    "arm_length_m",
    "thrust_coef_n_s2",
    "torque_coef_n_m_s2",
    "motor_time_constant_s",
    "rotor_speed_min_rad_s",
    "rotor_speed_max_rad_s",
    "linear_drag_n_s_m",
    "angular_drag_n_m_s",
    "battery_cells",
    "battery_capacity_mah",
    "hover_current_a",
}


@dataclass(frozen=True)
class VehicleModel:
    """Truth parameters of one quadrotor (SI units, body FRD)."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]  # diagonal Ixx, Iyy, Izz about the CoM
    arm_length_m: float  # d: CoM to rotor axis
    thrust_coef_n_s2: float  # b in f_i = b w_i^2  [N s^2/rad^2]
    torque_coef_n_m_s2: float  # k in g_i = k w_i^2  [N m s^2/rad^2]
    motor_time_constant_s: float  # first-order rotor speed lag
    rotor_speed_min_rad_s: float  # idle speed when armed
    rotor_speed_max_rad_s: float
    linear_drag_n_s_m: tuple[float, float, float]  # body-frame drag per axis
    angular_drag_n_m_s: float  # rotational damping
    battery_cells: int = 4
    battery_capacity_mah: float = 5000.0
    hover_current_a: float = 10.0
    description: str = ""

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


def parse_vehicle_model(table: dict, where: str) -> VehicleModel:
    """Validate a vehicle table; raise `ConfigError` naming the bad field."""
    v.reject_unknown(table, _FIELDS, where)
    model = VehicleModel(
        name=v.text(table, "name", where),
        description=v.text(table, "description", where, default=""),
        mass_kg=v.number(table, "mass_kg", where, 0.01, 1000.0, "kg"),
        inertia_kg_m2=v.vector(table, "inertia_kg_m2", where, 3, 1e-6, 100.0, "kg m^2"),
        arm_length_m=v.number(table, "arm_length_m", where, 0.01, 5.0, "m"),
        thrust_coef_n_s2=v.number(table, "thrust_coef_n_s2", where, 1e-10, 1e-2, "N s^2/rad^2"),
        torque_coef_n_m_s2=v.number(table, "torque_coef_n_m_s2", where, 1e-12, 1e-3, "N m s^2/rad^2"),
        motor_time_constant_s=v.number(table, "motor_time_constant_s", where, 0.002, 1.0, "s"),
        rotor_speed_min_rad_s=v.number(table, "rotor_speed_min_rad_s", where, 0.0, 1e4, "rad/s"),
        rotor_speed_max_rad_s=v.number(table, "rotor_speed_max_rad_s", where, 1.0, 1e4, "rad/s"),
        linear_drag_n_s_m=v.vector(table, "linear_drag_n_s_m", where, 3, 0.0, 100.0, "N s/m"),
        angular_drag_n_m_s=v.number(table, "angular_drag_n_m_s", where, 0.0, 10.0, "N m s/rad"),
        battery_cells=v.integer(table, "battery_cells", where, 1, 14, default=4),
        battery_capacity_mah=v.number(table, "battery_capacity_mah", where, 100.0, 1e6, "mAh", default=5000.0),
        hover_current_a=v.number(table, "hover_current_a", where, 0.1, 1000.0, "A", default=10.0),
    )
    if model.rotor_speed_min_rad_s >= model.rotor_speed_max_rad_s:
        raise v.ConfigError(
            f"{where}: rotor_speed_min_rad_s = {model.rotor_speed_min_rad_s:g} must be below "
            f"rotor_speed_max_rad_s = {model.rotor_speed_max_rad_s:g}"
        )
    if model.hover_thrust > 0.9:
        raise v.ConfigError(
            f"{where}: thrust_coef_n_s2 and rotor_speed_max_rad_s give {model.max_thrust_n:.3g} N at full "
            f"speed, which cannot lift mass_kg = {model.mass_kg:g} (hover thrust must stay below 90 %)"
        )
    return model


def load_vehicle_model(path: Path) -> VehicleModel:
    """Read and validate `configs/vehicles/NAME.toml`."""
    return parse_vehicle_model(v.load_toml(path, "vehicle"), str(path))
