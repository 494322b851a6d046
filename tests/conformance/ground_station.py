"""pymavlink as a ground station on one vehicle's GCS link: what QGroundControl sends, by script.

One instance per vehicle and per process lifetime: PX4 answers on a UDP link only to the
first address it heard from, so a client keeps its socket. PX4's GCS link sends ~400
datagrams a second: a client that stops reading for a second fills its socket buffer, and
the answer to its next request is dropped by the kernel. So the buffer is large, and every
request first reads what is waiting.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

M = mavlink
NAN = float("nan")
REPEAT_HZ = 20.0


@dataclass(frozen=True)
class Beat:
    """What a ground station reads from a HEARTBEAT."""

    base_mode: int
    main_mode: int
    sub_mode: int
    system_status: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


class GroundStation:
    def __init__(self, gcs_address: tuple[str, int], sys_id: int):
        self.link = MavlinkUdp(peer=gcs_address, sys_id=255, comp_id=M.MAV_COMP_ID_MISSIONPLANNER)
        self.link.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sys_id = sys_id
        self.texts: list[str] = []  # every STATUSTEXT seen
        self.seen: list = []
        self.vehicle_ms = 0  # the vehicle's own clock: the latest time_boot_ms it stamped
        self._vehicle_ms_at: dict[int, int] = {}  # id(message seen) -> the vehicle's clock when it came
        self._last_beat = 0.0
        self._repeated = None  # a message sent at REPEAT_HZ while set (sticks, offboard setpoints)
        self._send_lock = threading.Lock()
        self._closed = threading.Event()
        self._repeater = threading.Thread(target=self._repeat, name="repeat", daemon=True)
        self._repeater.start()

    def close(self) -> None:
        self._closed.set()
        self._repeater.join(1.0)
        self.link.close()

    # ------------------------------------------------------------------ wire
    def _send(self, msg) -> None:
        with self._send_lock:  # the repeating thread sends too: one sequence counter
            self.link.send(msg)

    def heartbeat(self) -> None:
        self._send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        self._last_beat = time.monotonic()

    def repeat(self, msg) -> None:
        """Send msg at REPEAT_HZ from now on, from a thread of its own as QGroundControl's virtual
        joystick and MAVSDK's offboard plugin send on a timer (None: stop). Sent from `poll` (as it
        was), the stream paused whenever reading a backlog of telemetry took longer than
        COM_RC_LOSS_T on a loaded machine, and the vehicle's manual-control-loss failsafe began
        while the sticks were meant to be flying."""
        self._repeated = msg
        if msg is not None:
            self._send(msg)

    def _repeat(self) -> None:
        while not self._closed.wait(1.0 / REPEAT_HZ):
            msg = self._repeated
            if msg is not None:
                self._send(msg)

    def poll(self, timeout_s: float = 0.0) -> list:
        if time.monotonic() - self._last_beat > 1.0:  # as QGC: 1 Hz, so that the vehicle keeps us
            self.heartbeat()
        msgs = self.link.poll(timeout_s)
        for m in msgs:
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
            elif m.get_srcSystem() == self.sys_id and hasattr(m, "time_boot_ms"):
                self.vehicle_ms = max(self.vehicle_ms, m.time_boot_ms)
            self._vehicle_ms_at[id(m)] = self.vehicle_ms
        self.seen += msgs
        return msgs

    def clock_s(self) -> float:
        """The vehicle's clock now (what is waiting read first). PX4's SIH runs lockstep: starved
        of CPU, its clock runs slow, so its delays are timed by it, not by ours."""
        self.poll(0.0)
        return self.vehicle_ms * 1e-3

    def fly_for(self, seconds: float, timeout_s: float = 30.0) -> None:
        """Read until the vehicle's clock has advanced by seconds."""
        end_ms = (self.clock_s() + seconds) * 1e3
        assert self.wait_for(lambda m: self.vehicle_ms >= end_ms, timeout_s) is not None, \
            f"the vehicle's clock did not advance {seconds} s in {timeout_s} s"

    def collect(self, seconds: float) -> list:
        end = time.monotonic() + seconds
        out = []
        while (left := end - time.monotonic()) > 0:
            out += self.poll(min(left, 0.2))
        return out

    def wait_for(self, predicate, timeout_s: float, since: int | None = None):
        """The first message matching: among those seen from index `since` on (if given), else
        the next to arrive within timeout_s."""
        if since is not None:
            for m in self.seen[since:]:
                if predicate(m):
                    return m
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            for m in self.poll(min(left, 0.2)):
                if predicate(m):
                    return m
        return None

    def wait_type(self, name: str, timeout_s: float = 3.0, since: int | None = None, **fields):
        return self.wait_for(lambda m: m.get_type() == name and all(getattr(m, k) == v for k, v in fields.items()),
                             timeout_s, since)

    def mark(self) -> int:
        """An index into `seen`: wait_type(..., since=mark) also finds what came meanwhile."""
        self.poll(0.0)
        return len(self.seen)

    def send(self, msg) -> None:
        self.poll(0.0)
        self._send(msg)

    def connect(self, timeout_s: float = 60.0) -> Beat:
        self.heartbeat()
        beat = self.wait_for(self._is_autopilot_beat, timeout_s)
        assert beat is not None, "no heartbeat from the vehicle"
        return self.beat()

    def _is_autopilot_beat(self, m) -> bool:
        return m.get_type() == "HEARTBEAT" and m.get_srcSystem() == self.sys_id and m.get_srcComponent() == 1

    # -------------------------------------------------------------- requests
    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
        """COMMAND_LONG; the MAV_RESULT of its COMMAND_ACK (None: no answer)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.last_command_mark = self.mark()
        self.send(M.MAVLink_command_long_message(self.sys_id, 1, command, 0, *p))
        ack = self.wait_type("COMMAND_ACK", timeout_s, command=command)
        return None if ack is None else ack.result

    def set_mode(self, main: int, sub: int = 0) -> int | None:
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)

    def beat(self, timeout_s: float = 3.0) -> Beat:
        """The next heartbeat (after whatever was already queued)."""
        self.poll(0.0)
        m = self.wait_for(self._is_autopilot_beat, timeout_s)
        assert m is not None, "heartbeat lost"
        return Beat(m.base_mode, (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF, m.system_status)

    def settle_beat(self, delay_s: float = 0.3) -> Beat:
        """The heartbeat after a change has had time to show (PX4 sends one at 1 Hz)."""
        self.collect(delay_s)
        self.beat()
        return self.beat()

    def param(self, name: str, timeout_s: float = 3.0):
        self.send(M.MAVLink_param_request_read_message(self.sys_id, 1, name.encode(), -1))
        return self.wait_type("PARAM_VALUE", timeout_s, param_id=name)

    def set_param(self, name: str, value: float, timeout_s: float = 3.0):
        self.send(M.MAVLink_param_set_message(self.sys_id, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32))
        return self.wait_type("PARAM_VALUE", timeout_s, param_id=name)

    def position(self, timeout_s: float = 2.0):
        return self.wait_type("LOCAL_POSITION_NED", timeout_s)

    def position_at(self, time_boot_ms: float, timeout_s: float):
        """The first LOCAL_POSITION_NED stamped time_boot_ms or later by the vehicle's own clock."""
        m = self.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms >= time_boot_ms, timeout_s)
        assert m is not None, f"the vehicle's clock did not reach {time_boot_ms} ms in {timeout_s} s"
        return m

    def global_position(self, timeout_s: float = 2.0):
        return self.wait_type("GLOBAL_POSITION_INT", timeout_s)

    def timed_wait(self, predicate, timeout_s: float):
        """(the first message matching predicate, seconds of the vehicle's clock until it came:
        0 if it was waiting already), or (None, None) after timeout_s of ours."""
        waiting = len(self.seen)
        t0_ms = self.clock_s() * 1e3  # reads what is waiting: a match among it counts
        m = self.wait_for(predicate, timeout_s, since=waiting)
        return (None, None) if m is None else (m, max(0.0, (self._vehicle_ms_at[id(m)] - t0_ms) * 1e-3))

    def seconds_until(self, predicate, timeout_s: float) -> float | None:
        return self.timed_wait(predicate, timeout_s)[1]

    def wait_mode(self, main: int, sub: int, timeout_s: float) -> float | None:
        """Seconds of the vehicle's clock until the heartbeat shows main.sub, or None."""
        return self.seconds_until(lambda m: self._is_autopilot_beat(m) and (m.custom_mode >> 16) & 0xFF == main
                                  and (m.custom_mode >> 24) & 0xFF == sub, timeout_s)

    def wait_disarmed(self, timeout_s: float) -> float | None:
        """Seconds of the vehicle's clock until a heartbeat shows it disarmed, or None."""
        return self.seconds_until(lambda m: self._is_autopilot_beat(m)
                                  and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s)

    # --------------------------------------------------------------- missions
    def upload(self, items: list, mission_type: int = M.MAV_MISSION_TYPE_MISSION, timeout_s: float = 5.0):
        """MISSION_COUNT, then every item asked for; (the seqs asked for, the MISSION_ACK type)."""
        self.send(M.MAVLink_mission_count_message(self.sys_id, 1, len(items), mission_type))
        asked = []
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            m = self.wait_for(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
                              and m.mission_type == mission_type, end - time.monotonic())
            if m is None:
                break
            if m.get_type() == "MISSION_ACK":
                return asked, m.type
            if not asked or asked[-1] != m.seq:
                asked.append(m.seq)
            self.send(items[m.seq])
        return asked, None

    def clear(self, mission_type: int, tries: int = 4):
        """MISSION_CLEAR_ALL, resent after 1 s as QGroundControl does (PX4 ignores it while its
        mission manager is busy, e.g. just after boot: "WPM: IGN CLEAR CMD: Busy")."""
        for _ in range(tries):
            self.send(M.MAVLink_mission_clear_all_message(self.sys_id, 1, mission_type))
            ack = self.wait_type("MISSION_ACK", 1.0, mission_type=mission_type)
            if ack is not None:
                return ack
        return None

    def download(self, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> list | None:
        self.send(M.MAVLink_mission_request_list_message(self.sys_id, 1, mission_type))
        count = self.wait_type("MISSION_COUNT", 3.0, mission_type=mission_type)
        if count is None:
            return None
        items = []
        for seq in range(count.count):
            self.send(M.MAVLink_mission_request_int_message(self.sys_id, 1, seq, mission_type))
            items.append(self.wait_type("MISSION_ITEM_INT", 3.0, seq=seq, mission_type=mission_type))
        self.send(M.MAVLink_mission_ack_message(self.sys_id, 1, M.MAV_MISSION_ACCEPTED, mission_type))
        return items

    def waypoint(self, seq: int, lat_deg: float, lon_deg: float, rel_alt_m: float,
                 command: int = M.MAV_CMD_NAV_WAYPOINT, params=(0.0, 0.0, 0.0, NAN)):
        return M.MAVLink_mission_item_int_message(
            self.sys_id, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, int(seq == 0), 1, *params,
            int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), rel_alt_m, M.MAV_MISSION_TYPE_MISSION)

