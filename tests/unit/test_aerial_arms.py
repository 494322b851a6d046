"""Paper 002's physics (`sitl.dynamics.aerial_arms`): the cable-driven joint against the rigid
one, energy with no input and no damping, and the wrist sensor's reading."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sitl.dynamics.aerial_arms import AerialArms
from sitl.runtime.setup import AerialArmsSetup
from sitl.dynamics.arm import load_cable_driven_arm
from sitl.vehicle_model import GRAVITY_M_S2, load_vehicle_model

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
ARM = load_cable_driven_arm(CONFIGS / "arms" / "paper002_arm.toml")
VEHICLE = load_vehicle_model(CONFIGS / "vehicles" / "paper002_quad.toml")
POSE = tuple(math.radians(a) for a in (0.0, 60.0, 30.0))  # paper 002 §3.1's initial angles


def with_drive(**changes):
    return replace(ARM, drive=replace(ARM.drive, **changes))


def swing(setup: AerialArmsSetup, dt: float, seconds: float = 0.3) -> np.ndarray:
    """The link angles, every 10 ms, of the arm on its grounded platform under a torque profile
    of the motors (a real drive's command, held 10 ms)."""
    world = AerialArms([(VEHICLE, (0.0, 0.0, 0.0), 0.0)], setup, dt)
    per_command = round(0.01 / dt)
    out = []
    for k in range(round(seconds / 0.01)):
        t = k * 0.01
        world.command_torques(0, [3.0 * math.sin(3 * t), -2.0 * math.sin(5 * t), 1.5 * math.cos(4 * t)])
        world.step(np.zeros((1, 4)), np.zeros((1, 3)), per_command)
        out.append(world.joints(0).q_rad)
    return np.array(out)


def test_a_very_stiff_cable_reproduces_the_rigid_arm():
    dt = 1e-4  # a stiff cable's mode (1.4 kHz at 4e4 N m/rad) needs the short step; the arm on a bench
    rigid = swing(AerialArmsSetup(ARM, POSE, flexible=False, fixed_base=True), dt)
    stiff = swing(AerialArmsSetup(with_drive(stiffness_n_m_rad=(4e4,) * 3, spring_damping_n_m_s_rad=(2.0,) * 3), POSE, fixed_base=True), dt)
    cables = swing(AerialArmsSetup(ARM, POSE, fixed_base=True), dt)
    assert np.ptp(rigid, axis=0).min() > 0.02  # the profile moves every joint
    assert np.abs(stiff - rigid).max() < 1e-4  # rad
    # and the arm file's cables (100 x softer) are a real flexibility: far from the rigid arm
    assert np.abs(cables - rigid).max() > 10 * np.abs(stiff - rigid).max()


def test_energy_of_the_free_undamped_arm_without_gravity_is_conserved():
    arm = with_drive(motor_damping_n_m_s_rad=(0.0,) * 3, spring_damping_n_m_s_rad=(0.0,) * 3)
    arm = replace(arm, pad=replace(arm.pad, damping_n_s_m=0.0))  # the wrist's spring stays, undamped
    vehicle = VEHICLE.model_copy(update=dict(linear_drag_n_s_m=(0.0, 0.0, 0.0), angular_drag_n_m_s=0.0))
    world = AerialArms([(vehicle, (0.0, 0.0, 0.0), 0.0)], AerialArmsSetup(arm, POSE, integrator="RK4"), 1e-4,
                       gravity_m_s2=0.0)
    world.data.qpos[2] = -5.0  # far from the ground: the platform floats with its arm
    # (the step: link 3's cable mode is 110 Hz)
    rng = np.random.default_rng(7)
    world.data.qvel[6:] = rng.uniform(-2.0, 2.0, world.model.nv - 6)  # joints and motors, both sides
    # free: no torque commands, and the drive's hold switched off by an ever-fresh zero command
    energies = []
    for _ in range(200):
        world.command_torques(0, [0.0, 0.0, 0.0])
        world.step(np.zeros((1, 4)), np.zeros((1, 3)), 100)
        energies.append(world.mechanical_energy_j())
    e = np.array(energies)
    assert e[0] > 0.1  # the motion carries energy, in the springs and the bodies
    assert np.abs(e - e[0]).max() < 1e-5 * e[0]
    joints = world.joints(0)
    assert np.abs(joints.theta_rad - joints.q_rad).max() > 1e-3  # the cables did stretch


def test_the_wrist_sensor_reads_the_pads_weight_in_the_tool_frame():
    world = AerialArms([(VEHICLE, (0.0, 0.0, 0.0), 0.0)], AerialArmsSetup(ARM, POSE), 1e-3)
    world.step(np.zeros((1, 4)), np.zeros((1, 3)), 1000)  # settled on the ground, the drive holding
    force, _ = world.wrist(0)
    pad_kg = ARM.arm.links[-1].mass_kg
    # at POSE the tool points forward, its y up (z along the joints, right): the arm holds the
    # pad up with its weight
    assert force == pytest.approx([0.0, pad_kg * GRAVITY_M_S2, 0.0], abs=0.01)
    assert world.tool_ned(0)[0] == pytest.approx(0.15 * math.sin(math.radians(60)) + 0.12, abs=2e-3)
