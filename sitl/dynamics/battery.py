"""A simple battery: charge drawn by the rotors' aerodynamic power, voltage from charge.

Current: avionics draw plus `hover_current_a` scaled by rotor power, which goes
with the cube of rotor speed (P ~ k w^3 per rotor): I = I_0 + I_h sum(w^3) / (4 w_h^3).
Open-circuit voltage falls linearly from 4.2 V to 3.5 V per cell with the charge
used; the internal resistance drops it further under load.
"""

from __future__ import annotations

from dataclasses import dataclass

AVIONICS_CURRENT_A = 0.3
CELL_FULL_V, CELL_EMPTY_V = 4.2, 3.5
INTERNAL_RESISTANCE_OHM_PER_CELL = 0.005


@dataclass(frozen=True)
class BatteryState:
    consumed_mah: float = 0.0
    current_a: float = AVIONICS_CURRENT_A
    voltage_v: float = 0.0
    remaining: float = 1.0  # 0..1


def esc_currents_a(rotor_speeds, hover_speed: float, hover_current_a: float) -> tuple[float, ...]:
    """Each ESC's current: its rotor's share of the hover current, with the cube of its speed."""
    return tuple(0.25 * hover_current_a * (w / hover_speed) ** 3 for w in rotor_speeds)


def battery_step(
    s: BatteryState, rotor_speeds, hover_speed: float, hover_current_a: float, cells: int, capacity_mah: float, dt_s: float,
    extra_current_a: float = 0.0,
) -> BatteryState:
    """The battery after dt_s; extra_current_a: a fault's drain ([[faults]] kind "battery")."""
    power_ratio = sum(w * w * w for w in rotor_speeds) / (4.0 * hover_speed**3)
    current = AVIONICS_CURRENT_A + hover_current_a * power_ratio + extra_current_a
    consumed = s.consumed_mah + current * dt_s / 3.6
    remaining = max(0.0, 1.0 - consumed / capacity_mah)
    voltage = max(0.0, cells * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining
                                - INTERNAL_RESISTANCE_OHM_PER_CELL * current))
    return BatteryState(consumed, current, voltage, remaining)
