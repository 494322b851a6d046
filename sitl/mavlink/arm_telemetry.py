"""What an arm puts on the wire (docs/manipulator.md): its joint angles.

ACTUATOR_OUTPUT_STATUS from the vehicle carrying it, on its onboard and GCS links at
`[arm] telemetry_rate_hz`: time_usec the sample time, `active` the bitmask of the joints,
actuator[k] joint k's measured angle [rad] (as a real arm's servo bus reports positions).
Commands come back as SET_ACTUATOR_CONTROL_TARGET, group 2 (`sitl.mavlink.inbound`).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink.rates import Every


def actuator_output_status(t_us: int, joints_rad) -> mavlink.MAVLink_actuator_output_status_message:
    """ACTUATOR_OUTPUT_STATUS of an arm: `active` the joints' bitmask, actuator[k] joint k's angle."""
    joints = [float(q) for q in joints_rad]
    return mavlink.MAVLink_actuator_output_status_message(t_us, (1 << len(joints)) - 1, joints + [0.0] * (32 - len(joints)))


class ArmTelemetry:
    def __init__(self, sim, rate_hz: float):
        self.sim = sim
        self._every = Every(int(round(1e6 / rate_hz)))

    def send(self, t_us: int, endpoints) -> None:
        if not self._every.due(t_us):
            return
        msg = actuator_output_status(t_us, self.sim.arm_joints_rad)
        for link in endpoints[self.sim.arm.vehicle].links:
            link.send(msg)
