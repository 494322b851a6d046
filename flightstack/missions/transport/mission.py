"""Paper 000's cooperative transport flown: the plan made at start-up, the vehicles' references
r_pd + L_i q_i (`plan.transport_references`), and the formation's two optional corrections,
updated once per control period: paper 001's damping on the formation
(`flightstack.control.formation_damping`, from the payload's motion capture) and the internal
tensions brought to the plan's (`flightstack.control.load_sharing`, from each vehicle's
thrust and accelerometer). If a vehicle failed before the start, the others hold, then land.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from flightstack.control.base import Reference
from flightstack.control.formation_damping import FormationDamping
from flightstack.control.load_sharing import LoadSharing, cable_force_enu
from flightstack.missions.base import FleetSettings, FlyingVehicle, MissionBase
from flightstack.missions.transport.config import TransportConfig
from flightstack.missions.transport.resume import Settling, TimeWarp, nearest_plan_time
from flightstack.missions.transport.plan import make_transport_plan, transport_payload_reference, transport_references
from flightstack.topics import PoseMeasurement


RESUME_MAX_M = 0.5  # a restarted companion resumes the carry if the payload is this near the plan
RESUME_RAMP_S = 3.0  # ... the plan's clock brought from rest to its rate over this long
STILL_M_S, STILL_S = 0.15, 0.5  # a carry starts once the payload has been slower than this for this long
SETTLE_MAX_S = 10.0  # ... or after this long (a fleet holding may keep it swinging)


class TransportMission(MissionBase):
    kind = "transport"
    Config = TransportConfig
    coupled = True  # the payload hangs from every vehicle

    def __init__(self, cfg: TransportConfig, fleet: FleetSettings, say: Callable[[str], None]):
        self.cfg = cfg
        self.fleet = fleet
        self.say = say
        self.payload_sys_id = cfg.payload_sys_id or fleet.n_vehicles + 1
        self.plan = make_transport_plan(cfg)
        T = self.plan.tensions_n
        say(f"flightstack: transport plan: {self.plan.end_s:.2f} s through {len(cfg.waypoints_m)} waypoints, "
            f"planned tensions {T.min():.2f} .. {T.max():.2f} N")
        self.damping = FormationDamping(cfg.damping, cfg.payload_mass_kg) if cfg.damping_gamma_theta > 0.0 else None
        self.sharing = (LoadSharing(fleet.n_vehicles, cfg.load_sharing_m_per_n)
                        if cfg.load_sharing_m_per_n > 0.0 else None)
        self.payload_position: np.ndarray | None = None
        self._t0 = 0.0
        self._warp: TimeWarp | None = None  # a resumed carry's clock
        self._settling = Settling(STILL_M_S)  # the payload's speed, before a carry resumes
        self._asked_s: float | None = None  # when the fleet was first ready but for the payload
        self._refs: dict[int, Callable[[float], Reference]] = {}
        self._payload_start: np.ndarray | None = None
        self._base_refs: list | None = None  # the references before the damping's and sharing's shifts
        self._share_offsets = np.zeros((fleet.n_vehicles, 3))
        self._next_formation_s = 0.0

    def start(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float:
        m = self.cfg
        self._t0 = t0
        if len(vehicles) < self.fleet.n_vehicles:
            self.say("flightstack: a vehicle of the transport failed: the others hold, then land")
            self._refs = {v.index: (lambda t, h=v.hold: h) for v in vehicles}
            self.end_s = t0
            return t0
        for v in vehicles:
            for name, value, planned in (("mass", v.vehicle.mass_kg, m.vehicle_mass_kg),
                                         ("thrust scale", v.vehicle.thrust_max_n, m.thrust_max_n)):
                if abs(value - planned) > 0.05 * planned:
                    v.log(f"warning: {name} {value:g}, the plan assumed {planned:g}")
        refs, self.end_s, self._payload_start = transport_references(self.plan, m, [v.hold for v in vehicles], t0)
        self._install(vehicles, refs)
        return self.end_s

    def _install(self, vehicles: Sequence[FlyingVehicle], refs: list) -> None:
        """The vehicles' references (functions of time), with the formation's shifts if any."""
        if self.damping is not None or self.sharing is not None:
            self._base_refs = refs
            refs = [lambda t, i=i, base=base: self._shifted(i, base(t)) for i, base in enumerate(refs)]
        self._refs = {v.index: ref for v, ref in zip(vehicles, refs)}

    def resume(self, vehicles: Sequence[FlyingVehicle], t0: float) -> float | None:
        """A restarted companion found the fleet flying: fly on from the plan's time nearest to
        where the payload is, the plan's clock started from rest (`resume`); None (fly the
        mission from its start) when a vehicle is missing or the payload is not seen on the plan."""
        m, plan = self.cfg, self.plan
        if len(vehicles) < self.fleet.n_vehicles or self.payload_position is None:
            return None
        tau, distance = nearest_plan_time(lambda t: plan.payload_state(t)[0], plan.end_s, self.payload_position)
        if distance > RESUME_MAX_M:
            self.say(f"flightstack: the payload is {distance:.2f} m from the plan: flying the mission from its start")
            return None
        refs, _, self._payload_start = transport_references(plan, m, [v.hold for v in vehicles], 0.0)
        self._warp = TimeWarp(t0, m.approach_s + tau, RESUME_RAMP_S)
        refs = [lambda t, r=r: self._warp.warped(r, t) for r in refs]
        self._install(vehicles, refs)
        self.end_s = self._warp.end(m.approach_s + plan.end_s + m.hold_s + m.put_down_s + 1.0)
        self.say(f"flightstack: resuming the carry at plan time {tau:.2f} s (the payload {distance * 100:.1f} cm "
                 f"from it), the plan's clock from rest over {RESUME_RAMP_S:g} s")
        return self.end_s

    def _tau(self, t: float) -> float:
        """The mission's clock at t: t - t0, or the warped clock of a resumed carry."""
        return self._warp.at(t)[0] if self._warp is not None else t - self._t0

    def reference(self, i: int, t: float) -> Reference:
        return self._refs[i](t)

    def prepare(self, t_s: float) -> None:
        """The plan's payload state and cable directions at t_s (`TransportPlan.vehicle_state`
        keeps the newest instant's for every vehicle): evaluated while the companion waits, not
        on the first vehicle's answer (~60 us a period with three vehicles)."""
        ref = self._base_refs[0] if self._base_refs else next(iter(self._refs.values()), None)
        if ref is not None and 0.0 <= self._tau(t_s) - self.cfg.approach_s <= self.plan.end_s:  # (elsewhere: no cache)
            ref(t_s)

    def on_body_pose(self, pose: PoseMeasurement) -> None:
        if pose.sys_id == self.payload_sys_id:
            self.payload_position = pose.position_enu_m
            self._settling.add(pose.t_s, pose.position_enu_m)

    def ready_to_go(self, now_s: float) -> bool:
        """The carry starts, or a restarted companion's resumes, once the payload has stopped
        swinging (from a takeoff whose vehicles left the ground at different times, or the
        autopilots' hold braking the fleet), or after SETTLE_MAX_S."""
        if self._asked_s is None:
            self._asked_s = now_s  # every vehicle holding in OFFBOARD: from now on it must be still
        waited = now_s - self._asked_s
        return min(waited, self._settling.still_since(now_s)) >= STILL_S or waited > SETTLE_MAX_S

    def carried(self, tau: float) -> bool:
        """Whether the payload is carried tau after the mission's start (approach, plan and
        hold; not the put-down)."""
        m = self.cfg
        return 0.0 <= tau <= m.approach_s + self.plan.end_s + m.hold_s

    def _shifted(self, i: int, reference: Reference) -> Reference:
        """Vehicle i's reference with the formation's damping and load-sharing shifts."""
        if self.damping is not None:
            reference = self.damping.shift(reference)
        return Reference(reference.position_enu_m + self._share_offsets[i], reference.velocity_enu_m_s,
                         reference.acceleration_enu_m_s2, reference.yaw_rad)

    def fleet_update(self, now_s: float, vehicles: Sequence[FlyingVehicle]) -> None:
        """The formation's shifts, once per control period: paper 001's correction on the
        formation (plan and hold; decaying otherwise) and the internal tensions to the
        plan's (while every vehicle flies the carry; held after it)."""
        if self._base_refs is None or now_s < self._next_formation_s:
            return
        self._next_formation_s = now_s + 1.0 / self.fleet.control_rate_hz - 1e-9
        m, tau = self.cfg, self._tau(now_s)
        flying = [(v, self._base_refs[v.index](v.now).position_enu_m) for v in vehicles if v.in_mission]
        carried = self.carried(tau) and bool(flying)
        r_pd = transport_payload_reference(self.plan, m, tau, self._payload_start)[0] if carried else None
        if self.damping is not None:
            if carried and self.payload_position is not None:
                error = np.mean([v.estimate().position_enu_m - r for v, r in flying], axis=0)
                self.damping.update(now_s, self.payload_position, r_pd + error)
            else:
                self.damping.update(now_s, None, None)
        if self.sharing is not None and carried and len(flying) == self.fleet.n_vehicles:
            q = np.array([(r - r_pd) / np.linalg.norm(r - r_pd) for _, r in flying])
            forces = []
            for v, _ in flying:
                est = v.estimate()
                forces.append(cable_force_enu(v.vehicle.mass_kg, est.q_enu_flu, v.last_imu.accel_flu_m_s2,
                                              est.accel_bias_flu, v.thrust_n))
            delta = self.sharing.update(now_s, np.array(forces), q, self.plan.tensions_at(tau - m.approach_s))
            self._share_offsets = delta[:, None] * q

    def log_rows(self, vehicle: FlyingVehicle) -> list[tuple[str, np.ndarray]]:
        """The payload's reference while it is carried (logged with the first vehicle's rows)."""
        tau = self._tau(vehicle.now)
        if vehicle.index != 0 or not vehicle.in_mission or not self.carried(tau):
            return []
        return [("payload", transport_payload_reference(self.plan, self.cfg, tau, self._payload_start)[0])]


MISSION = TransportMission
