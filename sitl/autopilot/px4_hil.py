"""A vehicle whose autopilot is a real PX4 (hardware or SITL in the loop): what PX4's outputs
mean to the physics, and the parameters that make PX4's model of the airframe this one's.

PX4's simulator interface (module `simulator_mavlink`; docs/px4.md) sends HIL_ACTUATOR_CONTROLS:
`controls[j]` is output j+1, armed or not in `mode` (bit MAV_MODE_FLAG_SAFETY_ARMED). With
PWM_MAIN_FUNC{j+1} = 101 + j (motor j+1) and PX4's simulation output driver, a motor's control
is its normalised signal u in [0, 1] (PWM 1000-2000 mapped to 0-1; 0 whenever disarmed).

The rotor model ties u to this airframe's physics (`sitl.dynamics.quadrotor`, f = b w^2):
the rotor speed command is w = u w_max, so a rotor's thrust is b w_max^2 u^2 — PX4's thrust
model with THR_MDL_FAC = 1 (rel_thrust = u^2), which PX4 inverts before output. PX4's
normalised collective thrust t then means t times `VehicleModel.max_thrust_n`, as this
project's companion assumes. Armed, the command never goes below the idle speed w_min.

Geometry: PX4's rotor j is this airframe's rotor j+1 ("+" layout, body FRD, `sitl.vehicle_model`):

    rotor  position (CA_ROTORj_PX, _PY)  spin seen from above  CA_ROTORj_KM
    1      (0, -d)  left                 counter-clockwise     +k/b
    2      (+d, 0)  front                clockwise             -k/b
    3      (0, +d)  right                counter-clockwise     +k/b
    4      (-d, 0)  rear                 clockwise             -k/b

(PX4: KM > 0 is a counter-clockwise rotor, whose drag yaws the body nose right, +z in FRD:
the sign of this airframe's tau_z = k (w1^2 - w2^2 + w3^2 - w4^2).) CA_ROTORj_CT = b w_max^2,
the rotor's thrust at u = 1 [N]. The coordinates that are 0 are given as AXIS_OFFSET_M (the
layout turned by 1 mm / d about z): measured on PX4 v1.16, a rotor exactly on a body axis
makes PX4's allocation output 0 to every motor at any thrust (armed, thrust setpoint 0.93,
outputs 0.00-0.01); 1 mm off the axis it flies.

Rate gains: this project's MC_*RATE_P/I/D and MC_RR_INT_LIM are inertia-normalised (angular
acceleration per rate error, `sitl.autopilot.params`); PX4's output a normalised torque, which
PX4's allocation turns into rotor thrust (`px4_mix`: the pseudo-inverse of the effectiveness
built from CA_ROTOR*, roll and pitch columns scaled by sqrt(|col|^2 / (n / 2)) with n the
entries above 1e-3, yaw by its largest entry, thrust by the mean). `torque_authority` is the
angular acceleration one unit of it gives this airframe per axis (2 d T_r / I_xx for roll with
T_r = b w_max^2: the 1 mm offset makes every entry count), and PX4's gain is this project's
gain / authority.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.autopilot.inputs import Estimate
from sitl.vehicle_model import VehicleModel

ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED in HIL_ACTUATOR_CONTROLS.mode
N_ROTORS = 4
MOTOR_FUNCTION_BASE = 101  # PX4 output function "Motor 1"
PX4_SIM_PORT = 4560  # instance 0's simulator port
AXIS_OFFSET_M = 1e-3  # see the module docstring: PX4 cannot allocate to a rotor exactly on a body axis

#: rate-loop parameters whose units differ (inertia-normalised here, normalised torque in PX4)
_RATE_AXES = {"MC_ROLLRATE_": "roll", "MC_PITCHRATE_": "pitch", "MC_YAWRATE_": "yaw"}
#: this project's parameters that PX4 does not have: not given to PX4
PROJECT_ONLY_PREFIXES = ("VEH_", "FXT_", "SO3_", "BST_", "MC_ATT_CTRL", "MAV_SYS_ID")


@dataclass(frozen=True)
class Px4Outputs:
    """One HIL_ACTUATOR_CONTROLS as the physics uses it."""

    t_us: int
    armed: bool
    motors: tuple[float, float, float, float]  # normalised signals u of outputs 1-4


def rotor_speed_commands(outputs: Px4Outputs, model: VehicleModel) -> tuple[float, float, float, float]:
    """The rotor speeds [rad/s] PX4's outputs command: w = u w_max, at least idle when armed."""
    if not outputs.armed:
        return (0.0, 0.0, 0.0, 0.0)
    w_max, w_min = model.rotor_speed_max_rad_s, model.rotor_speed_min_rad_s
    u = [u if math.isfinite(u) else 0.0 for u in outputs.motors]  # a NaN never reaches the physics
    return tuple(max(w_min, min(1.0, max(0.0, x)) * w_max) for x in u)


class Px4HilAutopilot:
    """The autopilot seat of `sitl.runtime.simulation.Simulation` held by a real PX4: each
    period it commands what PX4's newest outputs say (`outputs`, set by the link)."""

    def __init__(self, model: VehicleModel):
        self.model = model
        self.t_us = 0
        self.outputs = Px4Outputs(0, False, (0.0, 0.0, 0.0, 0.0))

    #: no compiled cascade of ours: PX4 runs its own (`begin_tick` always answers)
    cascade = None

    def begin_tick(self, estimate: Estimate) -> tuple[float, float, float, float]:
        return rotor_speed_commands(self.outputs, self.model)

    #: PX4 in the loop judges its own position (its GNSS is the HIL_GPS stream, which a [[faults]]
    #: gnss does not cut): the dead reckoning of `Simulation` never applies to it
    position_valid = True

    def power_status(self, battery_remaining: float, esc_current_a: tuple[float, ...]) -> None:
        """PX4 in the loop simulates its own battery and has its own failure detector: nothing to do."""

    def gnss_status(self, fix: bool) -> None:
        """PX4 in the loop has its own GNSS (HIL_GPS): nothing to do."""


def px4_sys_ids(sim_port_base: int, n: int) -> list[int]:
    """The system ids PX4 SITL gives the vehicles whose simulator ports start at sim_port_base
    (PX4's multi-instance convention: instance i connects to 4560 + i and is MAV_SYS_ID i + 1)."""
    return [sim_port_base - PX4_SIM_PORT + i + 1 for i in range(n)]


def _effectiveness(params: dict, thrust_scale: float | None = None) -> np.ndarray:
    """Rows (Mx, My, Mz, Fx, Fy, Fz) per rotor as PX4 builds them (moment = ct p x a - ct km a,
    thrust = ct a, axis a = -z), with CA_ROTORj_CT, or thrust_scale [N] in its place."""
    B = np.zeros((6, N_ROTORS))
    a = np.array([0.0, 0.0, -1.0])
    for j in range(N_ROTORS):
        p = np.array([params[f"CA_ROTOR{j}_{c}"] for c in ("PX", "PY", "PZ")])
        ct = params[f"CA_ROTOR{j}_CT"] if thrust_scale is None else thrust_scale
        B[:3, j] = ct * np.cross(p, a) - ct * params[f"CA_ROTOR{j}_KM"] * a
        B[3:, j] = ct * a
    return B


def px4_mix(params: dict) -> np.ndarray:
    """PX4 v1.16's multicopter allocation matrix (rotor thrust fractions per normalised roll,
    pitch, yaw torque and thrust x, y, z), as its ControlAllocationPseudoInverse computes it."""
    mix = np.linalg.pinv(_effectiveness(params))
    n = [np.count_nonzero(np.abs(mix[:, k]) > 1e-3) for k in (0, 1)]
    rp = max(math.sqrt(float(np.sum(mix[:, k] ** 2)) / (n[k] / 2.0)) for k in (0, 1))
    mix[:, 0:2] /= rp
    mix[:, 2] /= mix[:, 2].max()
    for k in (3, 4, 5):
        nonzero = np.abs(mix[:, k]) > np.finfo(np.float32).eps
        if nonzero.any():
            mix[:, k] /= np.abs(mix[:, k]).sum() / nonzero.sum()
    return mix


def torque_authority(model: VehicleModel) -> dict[str, float]:
    """Angular acceleration [rad/s^2] per unit of PX4's normalised torque, per axis."""
    params = airframe_params(model)
    T_r = model.thrust_coef_n_s2 * model.rotor_speed_max_rad_s ** 2
    torque = _effectiveness(params, T_r)[:3] @ px4_mix(params)[:, :3]  # [N m] per unit command
    return {axis: float(torque[k, k]) / model.inertia_kg_m2[k] for k, axis in enumerate(("roll", "pitch", "yaw"))}


def airframe_params(model: VehicleModel) -> dict[str, float | int]:
    """PX4's model of this airframe: control allocation geometry, rotor and thrust model,
    outputs, hover thrust."""
    d, b, k = model.arm_length_m, model.thrust_coef_n_s2, model.torque_coef_n_m_s2
    ct = b * model.rotor_speed_max_rad_s ** 2
    e = AXIS_OFFSET_M
    layout = ((e, -d, 1.0), (d, e, -1.0), (-e, d, 1.0), (-d, -e, -1.0))
    p: dict[str, float | int] = {"CA_AIRFRAME": 0, "CA_ROTOR_COUNT": N_ROTORS, "THR_MDL_FAC": 1.0,
                                 "MPC_THR_HOVER": round(model.hover_thrust, 6)}
    for j, (px, py, spin) in enumerate(layout):
        p.update({f"CA_ROTOR{j}_PX": px, f"CA_ROTOR{j}_PY": py, f"CA_ROTOR{j}_PZ": 0.0,
                  f"CA_ROTOR{j}_CT": round(ct, 6), f"CA_ROTOR{j}_KM": round(spin * k / b, 6),
                  f"PWM_MAIN_FUNC{j + 1}": MOTOR_FUNCTION_BASE + j})
    return p


def px4_value(name: str, value: float, model: VehicleModel) -> float | None:
    """This project's parameter value as PX4 means it, or None if PX4 has no such parameter."""
    if name.startswith(PROJECT_ONLY_PREFIXES):
        return None
    authority = torque_authority(model)
    if _is_rate_gain(name):
        axis = next((a for p, a in _RATE_AXES.items() if name.startswith(p)), "roll")  # MC_RR_INT_LIM: roll
        return value / authority[axis]
    return value


def _is_rate_gain(name: str) -> bool:
    """MC_*RATE_P/I/D and the integrator limit MC_RR_INT_LIM (PX4 has one per axis: the pitch
    one, MC_PR_INT_LIM, is given the same value)."""
    return name == "MC_RR_INT_LIM" or any(name in (p + "P", p + "I", p + "D") for p in _RATE_AXES)


def px4_params(model: VehicleModel, project_params: dict[str, float],
               defaults: dict[str, float]) -> tuple[dict[str, float | int], list[str]]:
    """Every parameter PX4 needs to fly this airframe as this project's autopilot would: the
    airframe's, the rate gains converted (from `defaults`, this project's defaults for the
    model, overridden by `project_params`, the scenario's), and the scenario's other PX4
    parameters as they are. Returns them and the names PX4 does not have (not given)."""
    params = airframe_params(model)
    rate = {n: v for n, v in defaults.items() if _is_rate_gain(n)}
    skipped = []
    for name, value in {**rate, **project_params}.items():
        converted = px4_value(name, value, model)
        if converted is None:
            skipped.append(name)
        else:
            params[name] = round(converted, 6)
    if "MC_RR_INT_LIM" in params:
        params["MC_PR_INT_LIM"] = params["MC_RR_INT_LIM"]
    return params, skipped
