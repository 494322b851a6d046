"""A simple battery: charge drawn by the rotors' aerodynamic power, voltage from charge.

Current: avionics draw plus `hover_current_a` scaled by rotor power, which goes
with the cube of rotor speed (P ~ k w^3 per rotor): I = I_0 + I_h sum(w^3) / (4 w_h^3).
Open-circuit voltage falls linearly from 4.2 V to 3.5 V per cell with the charge
used; the internal resistance drops it further under load. `battery_fleet` steps every
vehicle's battery and ESC currents in one compiled call with the same arithmetic as
`battery_step` and `esc_currents_a` (the same functions, compiled), which remain the
reference (tests/unit/test_battery.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit
from numba.extending import register_jitable

AVIONICS_CURRENT_A = 0.3
CELL_FULL_V, CELL_EMPTY_V = 4.2, 3.5
INTERNAL_RESISTANCE_OHM_PER_CELL = 0.005
#: a battery's row in `battery_fleet`: consumed [mAh], current [A], voltage [V], remaining (0..1)
BATTERY_ROW = 4


@dataclass(frozen=True)
class BatteryState:
    consumed_mah: float = 0.0
    current_a: float = AVIONICS_CURRENT_A
    voltage_v: float = 0.0
    remaining: float = 1.0  # 0..1


@register_jitable
def esc_current_a(w: float, hover_speed: float, hover_current_a: float) -> float:
    """One ESC's current: its rotor's share of the hover current, with the cube of its speed."""
    return 0.25 * hover_current_a * (w / hover_speed) ** 3.0


def esc_currents_a(rotor_speeds, hover_speed: float, hover_current_a: float) -> tuple[float, ...]:
    """Each ESC's current (`esc_current_a`)."""
    return tuple(esc_current_a(w, hover_speed, hover_current_a) for w in rotor_speeds)


@register_jitable
def battery_update(consumed_mah: float, power_ratio: float, hover_current_a: float, cells: int, capacity_mah: float,
                   dt_s: float, extra_current_a: float) -> tuple[float, float, float, float]:
    """The battery after dt_s at power_ratio = sum(w^3) / (4 w_h^3): consumed [mAh], current [A],
    voltage [V], remaining; extra_current_a: a fault's drain ([[faults]] kind "battery")."""
    current = AVIONICS_CURRENT_A + hover_current_a * power_ratio + extra_current_a
    consumed = consumed_mah + current * dt_s / 3.6
    remaining = max(0.0, 1.0 - consumed / capacity_mah)
    voltage = max(0.0, cells * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining
                                - INTERNAL_RESISTANCE_OHM_PER_CELL * current))
    return consumed, current, voltage, remaining


def battery_step(
    s: BatteryState, rotor_speeds, hover_speed: float, hover_current_a: float, cells: int, capacity_mah: float, dt_s: float,
    extra_current_a: float = 0.0,
) -> BatteryState:
    """The battery after dt_s (`battery_update`)."""
    power_ratio = sum(w * w * w for w in rotor_speeds) / (4.0 * hover_speed**3)
    return BatteryState(*battery_update(s.consumed_mah, power_ratio, hover_current_a, cells, capacity_mah, dt_s,
                                        extra_current_a))


@njit(cache=True)
def battery_fleet(W, hover_speed, hover_speed_cubed, hover_current_a, cells, capacity_mah, dt_s, extra_current_a,
                  battery, esc_out):
    """For each vehicle i (rows): battery[i] (`BATTERY_ROW`) after dt_s at rotor speeds W[i],
    and each ESC's current in esc_out[i]. hover_speed_cubed[i] is hover_speed[i] ** 3 as Python
    computes it (`battery_step`'s, to the bit)."""
    for i in range(W.shape[0]):
        w0, w1, w2, w3 = W[i, 0], W[i, 1], W[i, 2], W[i, 3]
        power_ratio = (w0 * w0 * w0 + w1 * w1 * w1 + w2 * w2 * w2 + w3 * w3 * w3) / (4.0 * hover_speed_cubed[i])
        b = battery_update(battery[i, 0], power_ratio, hover_current_a[i], cells[i], capacity_mah[i], dt_s,
                           extra_current_a[i])
        for k in range(BATTERY_ROW):
            battery[i, k] = b[k]
        for k in range(4):
            esc_out[i, k] = esc_current_a(W[i, k], hover_speed[i], hover_current_a[i])
