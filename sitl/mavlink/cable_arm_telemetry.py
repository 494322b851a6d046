"""What paper 002's cable-driven arms put on the wire (docs/dual_arm.md), from every vehicle,
time_usec the sample time: on its onboard link (the companion's) at `[arms] telemetry_rate_hz`,
on its GCS link at GCS_RATE_HZ (ground tools plot them; they do not close loops):

- ACTUATOR_OUTPUT_STATUS, on both links at GCS_RATE_HZ: `active` the joints' bitmask,
  actuator[k] joint k's link-side angle [rad] (as paper 003's arm: ground tools plot it);
- DEBUG_FLOAT_ARRAY "JOINTS", array_id = n (the number of joints): data[0:n] the link-side
  angles q [rad] (joint encoders), [n:2n] their rates [rad/s], [2n:3n] the motor-side angles
  theta [rad] (motor encoders), [3n:4n] their rates, [4n:5n] the torque each motor applies
  [N m] (as a drive reports it from its current);
- DEBUG_FLOAT_ARRAY "WRIST_FT", array_id = 0: data[0:3] the wrist sensor's force [N], [3:6] its
  torque [N m], in the tool frame (the arm file's last row: x along the pad's normal, z along
  the joints' axis), as the sensor reads them (the pad's weight included).

Motor torque commands come back as SET_ACTUATOR_CONTROL_TARGET group 3 (`sitl.mavlink.inbound`).
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink.arm_telemetry import actuator_output_status
from sitl.mavlink.rates import Every

FLOAT_ARRAY_LEN = 58  # DEBUG_FLOAT_ARRAY's data
GCS_RATE_HZ = 50.0


def _float_array(t_us: int, name: bytes, array_id: int, values) -> mavlink.MAVLink_debug_float_array_message:
    data = [float(v) for v in values]
    return mavlink.MAVLink_debug_float_array_message(t_us, name, array_id, data + [0.0] * (FLOAT_ARRAY_LEN - len(data)))


class CableArmTelemetry:
    def __init__(self, world, rate_hz: float):
        self.world = world
        self._onboard = Every(int(round(1e6 / rate_hz)))
        self._gcs = Every(int(round(1e6 / min(rate_hz, GCS_RATE_HZ))))

    def send(self, t_us: int, endpoints) -> None:
        onboard, gcs = self._onboard.due(t_us), self._gcs.due(t_us)
        if not (onboard or gcs):
            return
        n = self.world.n_joints
        for k, ep in enumerate(endpoints):
            j = self.world.joints(k)
            force, torque = self.world.wrist(k)
            msgs = [
                _float_array(t_us, b"JOINTS", n, np.concatenate([j.q_rad, j.q_dot_rad_s, j.theta_rad,
                                                                 j.theta_dot_rad_s, self.world.motor_torque[k]])),
                _float_array(t_us, b"WRIST_FT", 0, np.concatenate([force, torque])),
            ]
            if gcs:
                msgs.append(actuator_output_status(t_us, j.q_rad))
            for link, due in zip(ep.links, (onboard, gcs)):  # (onboard, GCS)
                for msg in msgs if due else ():
                    link.send(msg)
