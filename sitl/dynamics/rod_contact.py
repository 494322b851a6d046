"""A rigid rod held between two end effectors by contact with friction (paper 002's payload),
on MuJoCo's contact solver.

Paper 002 carries a rod between two aerial arms by grip alone: it stays while friction at the
two contacts can carry the load, slips or drops when the grip force is lost. The contact
forces must be the physics' own, never assumed, so this part is left to a well-kept engine
rather than a contact solver of ours: MuJoCo (docs/dual_arm.md says why MuJoCo and not
Pinocchio's constrained dynamics). MuJoCo's contacts are soft (a constraint with a time
constant, `solref`) with elliptic friction cones; `impratio` weights friction against
penetration so that static friction holds with negligible creep.

The model here is the cross-check case with a known answer: the rod (a box, long axis z)
between two pads on slide joints along x, each pad pushed against it with a normal force F_n,
a load along -z on the rod. Coulomb friction at two contacts holds the rod while the load is
below 2 mu F_n and lets it slip above (`tests/unit/test_rod_contact.py`). Frames: world x
across the grip, z along the rod; SI units. Deterministic: MuJoCo's step is a pure function of
its state, kept in `self.data`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class RodGripSettings:
    rod_mass_kg: float = 0.5
    rod_length_m: float = 0.6
    rod_width_m: float = 0.03
    friction: float = 0.5  # mu, sliding (Coulomb) coefficient at each pad
    pad_half_size_m: float = 0.01
    pad_mass_kg: float = 0.1
    timestep_s: float = 0.001
    contact_time_constant_s: float = 0.002  # MuJoCo solref[0]: stiffness of the soft contact
    friction_weight: float = 50.0  # MuJoCo impratio: friction held this much harder than penetration


def grip_mjcf(s: RodGripSettings) -> str:
    """The MuJoCo model (MJCF) of the rod between the two pads, gravity off (the load is
    applied explicitly)."""
    w, p = s.rod_width_m, s.pad_half_size_m
    return f"""<mujoco model="rod_grip">
  <option timestep="{s.timestep_s}" gravity="0 0 0" cone="elliptic" impratio="{s.friction_weight}"
          integrator="implicitfast"/>
  <default><geom friction="{s.friction} 0.005 0.0001" condim="4" solref="{s.contact_time_constant_s} 1"
                 solimp="0.95 0.99 0.0005"/></default>
  <worldbody>
    <body name="pad_a" pos="{-(w / 2 + p)} 0 0"><joint name="slide_a" type="slide" axis="1 0 0"/>
      <geom name="pad_a" type="box" size="{p} {2 * p} {2 * p}" mass="{s.pad_mass_kg}"/></body>
    <body name="pad_b" pos="{w / 2 + p} 0 0"><joint name="slide_b" type="slide" axis="1 0 0"/>
      <geom name="pad_b" type="box" size="{p} {2 * p} {2 * p}" mass="{s.pad_mass_kg}"/></body>
    <body name="rod"><freejoint/>
      <geom name="rod" type="box" size="{w / 2} {w / 2} {s.rod_length_m / 2}" mass="{s.rod_mass_kg}"/></body>
  </worldbody>
</mujoco>"""


def contact_force_on(model, data, geom: int) -> np.ndarray:
    """The sum of the contact forces on a geom (world frame), as MuJoCo solved them."""
    total, f6 = np.zeros(3), np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        if geom not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(model, data, k, f6)
        force = np.asarray(c.frame).reshape(3, 3).T @ f6[:3]  # rows of frame: normal, tangents; on geom2
        total += force if c.geom2 == geom else -force
    return total


class RodGrip:
    def __init__(self, settings: RodGripSettings = RodGripSettings()):
        self.settings = settings
        self.model = mujoco.MjModel.from_xml_string(grip_mjcf(settings))
        self.data = mujoco.MjData(self.model)
        self._rod = self.model.body("rod").id
        self._pad_dofs = [self.model.joint(n).dofadr[0] for n in ("slide_a", "slide_b")]
        self._rod_geom = self.model.geom("rod").id

    def step(self, grip_force_n: float, load_n: float, n_steps: int = 1) -> None:
        """Advance n_steps: each pad pressed against the rod with grip_force_n, the rod loaded
        with load_n along -z."""
        for _ in range(n_steps):
            self.data.qfrc_applied[self._pad_dofs[0]] = grip_force_n
            self.data.qfrc_applied[self._pad_dofs[1]] = -grip_force_n
            self.data.xfrc_applied[self._rod, 2] = -load_n
            mujoco.mj_step(self.model, self.data)

    @property
    def rod_position_m(self) -> np.ndarray:
        return self.data.xpos[self._rod].copy()

    def rod_contact_force_n(self) -> np.ndarray:
        """The sum of the contact forces the pads exert on the rod (world frame)."""
        return contact_force_on(self.model, self.data, self._rod_geom)
