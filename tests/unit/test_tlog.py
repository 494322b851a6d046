"""The tlog recorder on a real UDP port: sim stamps from each vehicle's newest time, a repeated
frame kept once, irregular datagrams through pymavlink's parser (garbage counted), the observer
told of every frame, and what is still in the socket at the stop recorded; wall stamps from the
kernel's receive time."""

import socket
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.ports import free_port_block
from gcs.tlog import TlogRecorder

START_US = 1_700_000_000_000_000


class Seen:
    def __init__(self):
        self.times, self.heartbeats = [], []

    def observe(self, time_boot_ms, heartbeat):
        self.times.append(time_boot_ms)
        if heartbeat is not None:
            self.heartbeats.append(heartbeat.get_srcSystem())


def frame(msg, sys_id: int) -> bytes:
    return msg.pack(mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=1))


def test_a_sim_stamped_recording(tmp_path):
    port = free_port_block(1)
    seen = Seen()
    recorder = TlogRecorder(port, stamp="sim", start_unix_us=START_US, observer=seen).start()
    beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3)
    datagrams = [
        frame(mavlink.MAVLink_system_time_message(0, 4), 1) + frame(beat, 1),
        frame(beat, 1),  # repeated at the same simulated time: kept once
        frame(mavlink.MAVLink_servo_output_raw_message(8_000, 0, *[1500] * 8), 2),  # uint32 time_usec: 8 ms
        b"\x00garbage" + frame(mavlink.MAVLink_attitude_message(12, 0.1, 0.2, 0.3, 0, 0, 0), 1),
        frame(beat, 2),
    ]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in datagrams:
            s.sendto(d, ("127.0.0.1", port))
    assert recorder.stop(tmp_path / "f.tlog") == 5  # the last ones were still in the socket, or just read
    log = mavutil.mavlink_connection(str(tmp_path / "f.tlog"))
    got = []
    while (m := log.recv_msg()) is not None:
        got.append((round(m._timestamp * 1e6) - START_US, m.get_srcSystem(), m.get_type()))
    assert got == [(4_000, 1, "SYSTEM_TIME"), (4_000, 1, "HEARTBEAT"), (8_000, 2, "SERVO_OUTPUT_RAW"),
                   (8_000, 2, "HEARTBEAT"), (12_000, 1, "ATTITUDE")]
    assert recorder.malformed >= 1
    assert [t for t in seen.times if t is not None] == [4, 12] and seen.heartbeats == [1, 1, 2]


def test_a_wall_stamp_is_the_frames_arrival_not_when_the_recorder_read_it(tmp_path):
    """A frame's wall stamp is the kernel's receive time, however late the recorder reads it (its
    thread held up for 0.2 s here, as by a busy machine)."""
    port = free_port_block(1)
    recorder = TlogRecorder(port, stamp="wall")
    # Linux switches its receive timestamps on a moment after the first socket asks (a deferred
    # work item, when no other socket has them on): a datagram in that moment is stamped when
    # read. Measured here: the first of the three, in 2 of 12 runs without this wait
    time.sleep(0.1)
    beat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3)
    sent = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(3):
            sent.append(time.time())
            s.sendto(frame(beat, 1), ("127.0.0.1", port))
            time.sleep(0.01)
    time.sleep(0.2)
    reading = time.time()
    recorder.start()
    assert recorder.stop(tmp_path / "w.tlog") == 3
    log = mavutil.mavlink_connection(str(tmp_path / "w.tlog"))
    stamps = []
    while (m := log.recv_msg()) is not None:
        stamps.append(m._timestamp)
    assert len(stamps) == 3 and all(s <= t < reading for t, s in zip(stamps, sent))
