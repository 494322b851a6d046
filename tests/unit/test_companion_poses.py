"""When the companion fuses a vehicle's mocap pose: after its answer to the telemetry that came
with it (`Companion._fuse_poses`), on real UDP sockets on 127.0.0.1."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightstack import config
from flightstack.link.decode import MOCAP_COMPONENT_BASE
from flightstack.node import Companion

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Peer:
    """One MAVLink sender (the SITL's side of a link) on its own socket."""

    def __init__(self, port: int, sys_id: int, comp_id: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(2.0)
        self.port = port
        self.mav = mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", self.port))

    def received(self) -> list:
        out = []
        self.sock.settimeout(0.2)
        try:
            while True:
                data, _ = self.sock.recvfrom(65535)
                out += self.mav.parse_buffer(data) or []
        except socket.timeout:
            return out


def imu(t_ms: int):
    return mavlink.MAVLink_highres_imu_message(t_ms * 1000, 0.0, 0.0, -9.80665, 0.0, 0.0, 0.0,
                                               0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 20.0, 0b1_1111_1111_1111)


def pose(t_ms: int):
    return mavlink.MAVLink_att_pos_mocap_message(t_ms * 1000, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, [0.0] * 21)


@pytest.fixture
def companion():
    vehicle_port, mocap_port = free_port(), free_port()
    cfg = config.load(ROOT / "configs" / "scenarios" / "square1.toml", [f"udpin://127.0.0.1:{vehicle_port}"],
                      f"udpin://127.0.0.1:{mocap_port}")
    c = Companion(cfg, say=lambda text: None)
    vehicle, mocap = Peer(vehicle_port, 1, 1), Peer(mocap_port, 1, MOCAP_COMPONENT_BASE)  # body 1, part 0
    yield c, vehicle, mocap
    c.close()
    vehicle.sock.close()
    mocap.sock.close()


def answers(peer: Peer) -> list:
    return [m for m in peer.received() if m.get_type() == "SET_ATTITUDE_TARGET"]


def test_a_pose_is_fused_after_the_answer_to_the_telemetry_that_came_with_it(companion):
    c, vehicle, mocap = companion
    vehicle.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0,
                                                   mavlink.MAV_STATE_STANDBY, 3))
    vehicle.send(imu(4))
    c.step(1.0)
    assert [m.time_boot_ms for m in answers(vehicle)] == [4]
    estimator = c.agents[0].estimator
    # the period's pose, then its telemetry (the SITL's order): answered first, the pose still held
    mocap.send(pose(8))
    vehicle.send(imu(8))
    c.step(1.0)
    assert [m.time_boot_ms for m in answers(vehicle)] == [8]
    assert not estimator.initialised
    c.step(0.0)  # nothing waits and the fleet has answered the period: the pose is fused
    assert estimator.initialised
    # a pose still held when the next telemetry comes is fused before it
    mocap.send(pose(12))
    vehicle.send(imu(12))
    c.step(1.0)
    n_updates = len(estimator.nis)
    vehicle.send(imu(16))
    c.step(1.0)
    assert len(estimator.nis) == n_updates + 1 and [m.time_boot_ms for m in answers(vehicle)] == [12, 16]
