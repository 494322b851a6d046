"""Motion-capture emulation: the pose of every tracked body, noisy, at a rate, with latency.

As a lab's mocap system (Vicon, OptiTrack; paper 003 uses a Kinect at 50 Hz,
0.5 cm) it captures every body at `rate_hz`, adds white noise (position, and a
small random rotation for attitude) and delivers each capture `latency_s`
later, stamped with its capture time. Poses are in the scenario's world frame
(NED, origin at the scenario home on the ground) and body FRD.

On the wire (docs/mocap.md): one ATT_POS_MOCAP per body and capture, sent from
the mocap link, with source system id = the body's owner (vehicle i: i + 1) and
source component id = MAV_COMP_ID_USER1 (25) + part (0: the body itself; arm
links and other parts later), so that one MAVLink stream identifies every body.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numba import njit

from sitl.schema import Bool, Int, Real, Schema, described, integer, real
from sitl.rotation import q_mul, q_normalize

COMPONENT_BASE = 25  # MAV_COMP_ID_USER1


class MocapSettings(Schema):
    """[mocap]"""

    enabled: Bool = described(True)
    rate_hz: Real = real(100.0, ge=1.0, le=1000.0, unit="Hz")
    position_noise_m: Real = real(0.001, ge=0.0, le=1.0, unit="m")
    attitude_noise_deg: Real = real(0.1, ge=0.0, le=10.0, unit="deg")
    latency_s: Real = real(0.01, ge=0.0, le=1.0, unit="s")
    bind_port: Int = integer(14610, ge=1, le=65535)
    remote_port: Int = integer(14620, ge=1, le=65535)

    @property
    def attitude_noise_rad(self) -> float:
        return math.radians(self.attitude_noise_deg)


@dataclass(frozen=True)
class BodyId:
    sys_id: int
    part: int = 0

    @property
    def comp_id(self) -> int:
        return COMPONENT_BASE + self.part


@dataclass(frozen=True, eq=False)
class MocapCapture:
    """Every body seen at one instant, with the mocap's noise: poses[k] is bodies[k]'s position
    (NED) then attitude (q, body FRD -> world NED)."""

    capture_us: int
    bodies: tuple[BodyId, ...]
    poses: np.ndarray  # (len(bodies), 7)


class Mocap:
    def __init__(self, cfg: MocapSettings, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.period_us = int(round(1e6 / cfg.rate_hz))
        self.latency_us = int(round(cfg.latency_s * 1e6))
        self._next_capture_us = 0
        self._in_flight: deque[tuple[int, MocapCapture]] = deque()

    def capture_due(self, t_us: int) -> bool:
        """Whether `update(t_us, ...)` captures (the bodies it is given are read only then)."""
        return t_us >= self._next_capture_us

    def update(self, t_us: int, bodies: tuple[BodyId, ...], truth: np.ndarray) -> list[MocapCapture]:
        """Capture if due (truth[k]: bodies[k]'s position, then q, as `MocapCapture.poses`); return
        the captures whose latency has elapsed by t_us."""
        if self.capture_due(t_us):
            self._next_capture_us += self.period_us
            if self._next_capture_us <= t_us:
                self._next_capture_us = t_us + self.period_us
            # every body's noise in one draw (the same stream as one draw of six per body, in order)
            z = self.rng.standard_normal((len(bodies), 6))
            poses = np.empty((len(bodies), 7))
            add_noise(truth, z, self.cfg.position_noise_m, self.cfg.attitude_noise_rad, poses)
            self._in_flight.append((t_us + self.latency_us, MocapCapture(t_us, bodies, poses)))
        out: list[MocapCapture] = []
        while self._in_flight and self._in_flight[0][0] <= t_us:
            out.append(self._in_flight.popleft()[1])
        return out


@njit(cache=True)
def add_noise(truth, z, sp, sa, out):
    """Each body's pose (truth[k]: position, q) with its noise (z[k]: six standard normal draws):
    white position noise of sigma sp, and a small rotation of sigma sa about each body axis."""
    for k in range(truth.shape[0]):
        dq = q_normalize((1.0, 0.5 * sa * z[k, 3], 0.5 * sa * z[k, 4], 0.5 * sa * z[k, 5]))
        q = q_normalize(q_mul((truth[k, 3], truth[k, 4], truth[k, 5], truth[k, 6]), dq))
        for j in range(3):
            out[k, j] = truth[k, j] + sp * z[k, j]
        for j in range(4):
            out[k, 3 + j] = q[j]
