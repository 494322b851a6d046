"""Paper 000's transport as references: the payload's and every vehicle's over the mission.

The plan (`flightstack.planning.transport`) is made at start-up; during it every vehicle i
follows r_id = r_pd + L_i q_i. With approach_s = 0 the plan starts at the mission's start
wherever the lifted payload hangs, as the paper's §4.1 run does (its initial error is part
of the run); with approach_s > 0 the payload is first brought from where it hangs
(estimated from the vehicles' hold points: the mean of hold_i - L_i q_i0) to the first
waypoint by a minimum-jerk move, while the cables turn from their initial directions to the
plan's first (the tension distribution's least-tension formation at hover need not be the
initial one: tether10's differs by up to 12 deg, 1.5 m at the vehicles on 7 m cables).
After the plan the formation holds the last waypoint for hold_s, then puts the payload
down: its reference descends (minimum jerk, over put_down_s) to PUT_DOWN_BELOW_M under the
ground (z = 0 of the mocap frame), so that it rests and the cables go slack before the
vehicles land.
"""

from __future__ import annotations

import math

import numpy as np

from flightstack.control.base import Reference
from flightstack.missions.transport.config import TransportConfig
from flightstack.planning.tension import TensionLimits
from flightstack.planning.transport import TransportPlan, TransportTask, plan_transport
from flightstack.reference import min_jerk

PUT_DOWN_BELOW_M = 0.3


def make_transport_plan(m: TransportConfig) -> TransportPlan:
    n = len(m.cable_lengths_m)
    task = TransportTask(
        waypoints_m=np.array(m.waypoints_m, float),
        times_s=np.array(m.waypoint_times_s, float) - m.waypoint_times_s[0],
        payload_mass_kg=m.payload_mass_kg,
        cable_lengths_m=np.array(m.cable_lengths_m, float),
        initial_directions=np.array(m.initial_directions, float),
        vehicle_masses_kg=np.full(n, m.vehicle_mass_kg),
        thrust_max_n=np.full(n, m.thrust_max_n),
        limits=TensionLimits(m.tension_min_n, m.tension_max_n, math.radians(m.min_cable_angle_deg),
                             min_spread_rad=math.radians(m.min_spread_deg)),
        sample_hz=m.sample_hz,
    )
    return plan_transport(task)


def transport_payload_reference(plan: TransportPlan, m: TransportConfig, tau: float,
                                 start: np.ndarray | None = None):
    """The payload's reference (position, velocity, acceleration) tau after the mission start
    (`start`: where it hung then, for the approach)."""
    if tau < m.approach_s:
        return min_jerk(start, plan.payload.derivative(0.0), m.approach_s, tau)
    tau -= m.approach_s
    if tau <= plan.end_s:
        return plan.payload_state(tau)
    last = plan.payload.derivative(plan.end_s)
    down = last.copy()
    down[2] = -PUT_DOWN_BELOW_M
    return min_jerk(last, down, m.put_down_s, tau - plan.end_s - m.hold_s)


def payload_start(plan: TransportPlan, holds: list[Reference]) -> np.ndarray:
    """Where the payload hangs under vehicles holding at `holds`, if its cables are in their
    initial directions."""
    q0 = plan.task.initial_directions
    L = plan.task.cable_lengths_m
    return np.mean([h.position_enu_m - L[i] * q0[i] for i, h in enumerate(holds)], axis=0)


def turning_direction(q0: np.ndarray, q1: np.ndarray, T: float, t: float, h: float = 1e-3):
    """The unit direction from q0 to q1 along the great circle, with a minimum-jerk profile
    over T: (q, q', q''), the derivatives by central differences (smooth, error O(h^2))."""

    def q(t):
        c = min_jerk(q0, q1, T, t)[0]
        return c / np.linalg.norm(c)

    qm, qc, qp = q(t - h), q(t), q(t + h)
    return qc, (qp - qm) / (2.0 * h), (qp - 2.0 * qc + qm) / (h * h)


def transport_references(plan: TransportPlan, m: TransportConfig, holds: list[Reference], t0: float):
    start = payload_start(plan, holds)
    q0, q_start, q_end = plan.task.initial_directions, plan.directions(0.0), plan.directions(plan.end_s)
    refs = []
    for i, h in enumerate(holds):
        L = plan.task.cable_lengths_m[i]

        def reference(t, i=i, L=L, yaw=h.yaw_rad):
            tau = t - t0
            in_plan = tau - m.approach_s
            if 0.0 <= in_plan <= plan.end_s:
                p, v, a = plan.vehicle_state(i, in_plan)
            elif in_plan < 0.0 and m.approach_s > 0.0:
                p, v, a = transport_payload_reference(plan, m, tau, start)
                q, dq, ddq = turning_direction(q0[i], q_start[i], m.approach_s, tau)
                p, v, a = p + L * q, v + L * dq, a + L * ddq
            else:
                p, v, a = transport_payload_reference(plan, m, tau, start)
                p = p + L * (q0[i] if in_plan < 0.0 else q_end[i])
            return Reference(p, v, a, yaw)

        refs.append(reference)
    return refs, t0 + m.approach_s + plan.end_s + m.hold_s + m.put_down_s + 1.0, start
