"""The same ground-station scripts against real PX4 v1.16 and against the SITL: a client must see
the same. Where the SITL differs on purpose (README, "Differences from PX4") the test names the
difference and leaves it out of the comparison."""

from __future__ import annotations

import struct
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.params import px4_setup_specs
from sitl.geo import GeoReference
from tests.conformance.ground_station import NAN, GroundStation

M = mavlink
POSCTL, ALTCTL, MANUAL, STABILIZED, ACRO, OFFBOARD, AUTO = 3, 2, 1, 7, 5, 6, 4
READY, TAKEOFF, LOITER, MISSION, RTL, LAND = 1, 2, 3, 4, 5, 6

#: Message ids PX4 SIH streams on its GCS link that the SITL does not, each for a reason named in
#: the README ("Differences from PX4"): no Remote ID, no distance sensor, no PX4 PING requests.
NOT_STREAMED_ON_PURPOSE = {"OPEN_DRONE_ID_LOCATION", "OPEN_DRONE_ID_SYSTEM", "DISTANCE_SENSOR", "PING"}


def both(vehicles, script):
    """script(gs) on each, side by side (one thread each, so that a flight takes its time once):
    {"px4": result, "sitl": result}."""
    with ThreadPoolExecutor(len(vehicles)) as pool:
        futures = {name: pool.submit(script, gs) for name, gs in vehicles.items()}
        return {name: f.result() for name, f in futures.items()}


def test_identity_and_capabilities(grounded):
    def identity(gs: GroundStation):
        beat = next(m for m in gs.seen if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1)
        assert gs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
        version = gs.wait_type("AUTOPILOT_VERSION", since=gs.last_command_mark)
        assert gs.command(M.MAV_CMD_REQUEST_MESSAGE, 300) == M.MAV_RESULT_ACCEPTED  # PROTOCOL_VERSION
        for msg_id in (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
                       M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, M.MAVLINK_MSG_ID_HOME_POSITION):
            assert gs.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id) == M.MAV_RESULT_ACCEPTED, msg_id
        return (beat.type, beat.autopilot, beat.mavlink_version, hex(version.capabilities),
                version.flight_sw_version >> 16)

    seen = both(grounded, identity)
    assert seen["sitl"] == seen["px4"] == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 3, "0xe8ff", (1 << 8) | 16)


def test_mode_switches_on_the_ground(grounded):
    """DO_SET_MODE to every mode, disarmed on the ground, and QGroundControl's SET_MODE: the
    answer and the heartbeat after it (base_mode, main/sub mode, system_status)."""
    asked = [(MANUAL, 0), (ALTCTL, 0), (POSCTL, 0), (AUTO, READY), (AUTO, TAKEOFF), (AUTO, LOITER),
             (AUTO, MISSION), (AUTO, RTL), (AUTO, LAND), (ACRO, 0), (OFFBOARD, 0), (STABILIZED, 0), (AUTO, LOITER)]

    def switch(gs: GroundStation):
        out = [(main, sub, gs.set_mode(main, sub), gs.settle_beat()) for main, sub in asked]
        gs.send(M.MAVLink_set_mode_message(gs.sys_id, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, POSCTL << 16))
        ack = gs.wait_type("COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE)
        out.append(("SET_MODE", POSCTL, ack and ack.result, gs.settle_beat()))
        gs.set_mode(AUTO, LOITER)
        return out

    seen = both(grounded, switch)
    assert seen["sitl"] == seen["px4"]


def test_arming_rules(grounded):
    """Arming in each mode with no sticks and no setpoints; disarming on the ground."""
    def arming(gs: GroundStation):
        out = []
        for main, sub in [(POSCTL, 0), (ALTCTL, 0), (AUTO, LAND), (AUTO, RTL), (AUTO, MISSION), (OFFBOARD, 0)]:
            gs.set_mode(main, sub)
            out.append((main, sub, gs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), gs.settle_beat().system_status))
        gs.set_mode(AUTO, LOITER)
        out.append(("arm", gs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), gs.settle_beat()))
        out.append(("disarm", gs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0), gs.settle_beat()))
        refused = [t for t in gs.texts if t.startswith("Arming denied")]
        return out, bool(refused)

    seen = both(grounded, arming)
    assert seen["sitl"] == seen["px4"]


def test_default_ground_station_streams(grounded):
    def streams(gs: GroundStation):
        gs.collect(1.0)
        t0 = time.monotonic()
        msgs = gs.collect(5.0)
        span = time.monotonic() - t0
        counts = {}
        for m in msgs:
            if m.get_srcComponent() == 1:
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        return {name: n / span for name, n in counts.items()}

    rates = both(grounded, streams)
    px4, sitl = rates["px4"], rates["sitl"]
    missing = {n for n, hz in px4.items() if hz >= 0.3} - set(sitl) - NOT_STREAMED_ON_PURPOSE  # > 1 in 5 s
    assert not missing, f"PX4 streams these, the SITL does not: {sorted(missing)}"
    for name, hz in px4.items():
        if name in sitl and hz >= 0.9:
            assert sitl[name] == pytest.approx(hz, rel=0.3), name


def ftp_request(gs: GroundStation, opcode: int, path: bytes = b"", seq: int = 1) -> tuple[int, int, int]:
    """(reply opcode, request opcode echoed, NAK error code or 0) of one MAVLink FTP request."""
    payload = struct.pack("<HBBBBBxI", seq, 0, opcode, len(path), 0, 0, 0) + path
    gs.send(M.MAVLink_file_transfer_protocol_message(0, gs.sys_id, 1, list(payload.ljust(251, b"\0"))))
    r = gs.wait_type("FILE_TRANSFER_PROTOCOL")
    assert r is not None, f"no FTP answer to opcode {opcode}"
    b = bytes(r.payload)
    rseq, _, op, size, req = struct.unpack("<HBBBB", b[:6])
    assert rseq == seq + 1
    return op, req, b[12] if op == 129 and size else 0


def test_ftp_answers_what_is_not_there(grounded):
    """MAVProxy fetches parameters as @PARAM/param.pck first, MAVSDK lists directories: both
    must get PX4's NAK at once. (Listing "/" differs on purpose: PX4 lists its rootfs, the SITL
    has no files and answers EOF.)"""
    def ftp(gs: GroundStation):
        return [ftp_request(gs, 4, b"@PARAM/param.pck\0", seq=10), ftp_request(gs, 4, b"/nonexistent\0", seq=20),
                ftp_request(gs, 1, seq=30), ftp_request(gs, 99, seq=40)]

    seen = both(grounded, ftp)
    assert seen["sitl"] == seen["px4"] == [(129, 4, 10), (129, 4, 10), (129, 1, 4), (129, 99, 7)]


#: Parameters of PX4's ground-station list whose value here differs on purpose (README,
#: "Differences from PX4"): the inertia-normalised rate gains, the thrust floor, the hover thrust
#: of the vehicle flown, and what the side-by-side set-up itself changes.
VALUE_DIFFERS = {"MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_PITCHRATE_P", "MC_PITCHRATE_I",
                 "MC_PITCHRATE_D", "MC_YAWRATE_P", "MC_YAWRATE_I", "MC_RR_INT_LIM", "MPC_THR_MIN", "MPC_THR_HOVER",
                 "MAV_SYS_ID"}


def wire_value(m) -> float | int:
    """A PARAM_VALUE's value: INT32 bytewise, as PX4 sends it."""
    if m.param_type == M.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<i", struct.pack("<f", m.param_value))[0]
    return m.param_value


def test_parameter_protocol(grounded):
    def params(gs: GroundStation):
        mark = gs.mark()
        gs.send(M.MAVLink_param_request_list_message(gs.sys_id, 1))
        first = gs.wait_type("PARAM_VALUE")
        gs.collect(3.0)
        listed = {m.param_id: (m.param_type, wire_value(m)) for m in gs.seen[mark:] if m.get_type() == "PARAM_VALUE"}
        count = first.param_count
        default = gs.param("MPC_XY_VEL_MAX")
        in_range = gs.set_param("MPC_XY_VEL_MAX", 8.0)
        out_of_range = gs.set_param("MPC_XY_VEL_MAX", 1e6)  # PX4 stores what it is sent
        gs.collect(0.5)
        gs.send(M.MAVLink_param_set_message(gs.sys_id, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32))
        unknown = gs.wait_type("PARAM_VALUE", 1.5, param_id="NO_SUCH_PARAM")
        return listed, count, (default.param_value, default.param_type, in_range.param_value,
                               out_of_range.param_value, unknown)

    seen = both(grounded, params)
    (listed_px4, count_px4, answers_px4), (listed, count, answers) = seen["px4"], seen["sitl"]
    assert answers == answers_px4
    assert len(set(listed_px4) - {"_HASH_CHECK"}) == count_px4 and len(listed) == count  # all within 3 s
    # what a ground station's setup pages read: there, with PX4's type and value
    setup = {s.name for s in px4_setup_specs()}
    assert setup <= set(listed_px4) and setup <= set(listed)
    assert {n: listed[n] for n in setup - VALUE_DIFFERS} == {n: listed_px4[n] for n in setup - VALUE_DIFFERS}


def square(gs: GroundStation, side_m: float, alt_m: float) -> list:
    """Three waypoints of a square with one corner at home (QGroundControl's plan, relative altitudes)."""
    home = gs.wait_type("HOME_POSITION", 5.0)
    if home is None:
        gs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        home = gs.wait_type("HOME_POSITION", 3.0)
    here = GeoReference(home.latitude * 1e-7, home.longitude * 1e-7, 0.0)
    corners = [(side_m, 0.0), (side_m, side_m), (0.0, side_m)]
    return [gs.waypoint(seq, *here.to_global(n, e), alt_m) for seq, (n, e) in enumerate(corners)]


def test_mission_protocol(grounded):
    def protocol(gs: GroundStation):
        out = []
        for mission_type in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
            out.append(gs.clear(mission_type).type)
            out.append(len(gs.download(mission_type)))  # an empty list, acknowledged as the protocol asks
        items = square(gs, 10.0, 5.0)
        out.append(gs.upload(items))
        back = gs.download()
        out.append([(m.seq, m.command, m.frame, m.x, m.y, m.z) == (i.seq, i.command, i.frame, i.x, i.y, i.z)
                    for m, i in zip(back, items)])
        gs.collect(1.0)  # PX4 ignores MISSION_SET_CURRENT in the moment after a download
        gs.send(M.MAVLink_mission_set_current_message(gs.sys_id, 1, 1))
        current = gs.wait_type("MISSION_CURRENT", 4.0, seq=1)
        assert current is not None
        out.append((current.seq, current.total, current.mission_state))
        out.append(gs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2))  # UNSUPPORTED on PX4 v1.16
        return out

    seen = both(grounded, protocol)
    assert seen["sitl"] == seen["px4"]
    assert seen["px4"][6] == ([0, 1, 2], M.MAV_MISSION_ACCEPTED)


@pytest.mark.slow
def test_a_ground_station_session_flies_the_same(vehicles):
    """What QGroundControl does: parameters, SET_MODE, upload a plan, arm, takeoff (NAV_TAKEOFF with
    NaN altitude: MIS_TAKEOFF_ALT, as MAVSDK's takeoff() too), a 3-waypoint mission, RTL, landing
    and auto-disarm. The same answers and modes in the same order, the takeoff altitude held,
    and the phases' durations alike (PX4's mission legs are slower: it also limits jerk)."""
    def session(gs: GroundStation):
        log = []
        gs.send(M.MAVLink_param_request_list_message(gs.sys_id, 1))
        gs.collect(2.0)
        gs.send(M.MAVLink_set_mode_message(gs.sys_id, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (LOITER << 24) | (AUTO << 16)))
        log.append(gs.wait_type("COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE).result)
        assert gs.upload(square(gs, 15.0, 5.0))[1] == M.MAV_MISSION_ACCEPTED
        log.append(gs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        log.append(gs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN))
        t_takeoff = gs.wait_mode(AUTO, LOITER, 30.0)
        log.append(t_takeoff is not None)
        gs.collect(4.0)
        held_m = gs.global_position().relative_alt * 1e-3  # above home, as MIS_TAKEOFF_ALT and the GCS
        # a stick mode without sticks in the air: ACCEPTED, not entered
        log.append((gs.set_mode(POSCTL), gs.settle_beat().main_mode))
        # QGroundControl's "go to location": DO_REPOSITION 5 m north at 2 m/s (DO_CHANGE_SPEED)
        start = gs.global_position()
        here = GeoReference(start.lat * 1e-7, start.lon * 1e-7, 0.0)
        log.append(gs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1))
        log.append(gs.command(M.MAV_CMD_DO_REPOSITION, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN,
                              *here.to_global(5.0, 0.0), NAN))
        gs.fly_for(8.0)
        moved = gs.global_position()
        moved_m = here.to_local(moved.lat * 1e-7, moved.lon * 1e-7)[0]
        log.append((gs.beat().main_mode, gs.beat().sub_mode))
        t0, wall0 = gs.clock_s(), time.monotonic()
        gs.send(M.MAVLink_set_mode_message(gs.sys_id, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (MISSION << 24) | (AUTO << 16)))
        reached = []
        while len(reached) < 3 and time.monotonic() - wall0 < 60.0:
            m = gs.wait_type("MISSION_ITEM_REACHED", 60.0 - (time.monotonic() - wall0))
            if m is not None and m.seq not in [seq for seq, _ in reached]:
                reached.append((m.seq, gs.clock_s() - t0))
        log.append([seq for seq, _ in reached])
        log.append(gs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
        log.append(gs.wait_mode(AUTO, RTL, 5.0) is not None)
        t_return = gs.wait_disarmed(90.0)
        log.append(t_return is not None)
        here = gs.position()
        log.append(abs(here.x) < 1.5 and abs(here.y) < 1.5)
        after = gs.settle_beat()
        log.append((after.main_mode, after.sub_mode, after.system_status))
        return log, (t_takeoff, held_m, moved_m, *[t for _, t in reached], t_return)

    seen = both(vehicles, session)
    (log_px4, times_px4), (log, times) = seen["px4"], seen["sitl"]
    assert log == log_px4
    assert log_px4[8] == [0, 1, 2] and log_px4[-1] == (AUTO, LOITER, 3)
    (takeoff_px4, held_px4, moved_px4, *legs_px4, back_px4), (takeoff, held, moved, *legs, back) = times_px4, times
    # PX4's own (baro-fused) estimate wanders on the ground too: its height above the origin held
    # 1.55-2.79 m (CI's failure: 1.55), above home 2.14-2.50 m (nine runs on 12-24, four loaded)
    assert held == pytest.approx(2.5, abs=0.2) and held_px4 == pytest.approx(2.5, abs=0.8)
    assert moved == pytest.approx(moved_px4, abs=1.0) and moved_px4 == pytest.approx(5.0, abs=1.0)
    assert takeoff == pytest.approx(takeoff_px4, rel=0.4)
    for a, b in zip(legs, legs_px4):
        assert a == pytest.approx(b, rel=0.5)
    assert back == pytest.approx(back_px4, rel=0.4)


def is_failsafe_text(m) -> bool:
    return m.get_type() == "STATUSTEXT" and m.text.startswith("Failsafe")


def sticks(gs: GroundStation, x: int = 0) -> M.MAVLink_manual_control_message:
    """MANUAL_CONTROL as QGroundControl's virtual joystick sends it: pitch stick x, throttle centred."""
    return M.MAVLink_manual_control_message(gs.sys_id, x, 0, 500, 0, 0)


def hold_here(gs: GroundStation) -> M.MAVLink_set_position_target_local_ned_message:
    """An OFFBOARD position setpoint where the vehicle is (MAVSDK's offboard set_position_ned)."""
    p = gs.position()
    position_only = 0b0000_1101_1111_1000  # ignore velocity, acceleration, yaw rate
    return M.MAVLink_set_position_target_local_ned_message(0, gs.sys_id, 1, M.MAV_FRAME_LOCAL_NED, position_only,
                                                           p.x, p.y, p.z, 0, 0, 0, 0, 0, 0, 0, 0)


@pytest.mark.slow
def test_the_loss_failsafes_and_the_sticks_fly_the_same(vehicles):
    """With PX4's default failsafe parameters. OFFBOARD with a position setpoint stream that
    stops (COM_OBL_RC_ACT 0, Position): POSCTL shown, and without sticks the vehicle descends at
    MPC_LAND_SPEED, lands and disarms. Then QGroundControl's virtual joystick in POSCTL
    (MANUAL_CONTROL pitch 0.8 for 4 s), and the sticks stop: Hold for COM_FAIL_ACT_T, then
    NAV_RCL_ACT (Return). The same answers, modes and states; distance and delays alike."""
    def takeoff(gs: GroundStation, log: list) -> None:
        log.append(gs.set_mode(AUTO, LOITER))
        log.append(gs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        log.append(gs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN))
        log.append(gs.wait_mode(AUTO, LOITER, 30.0) is not None)
        gs.collect(2.0)

    def flight(gs: GroundStation):
        log = []
        takeoff(gs, log)
        gs.repeat(hold_here(gs))
        gs.collect(1.0)
        log.append(gs.set_mode(OFFBOARD))
        log.append(gs.wait_mode(OFFBOARD, 0, 3.0) is not None)
        gs.collect(2.0)
        gs.repeat(None)
        t_loss = gs.clock_s()
        failsafe_text, to_failsafe_s = gs.timed_wait(is_failsafe_text, 5.0)
        log.append(gs.wait_mode(POSCTL, 0, 3.0) is not None)
        log.append(gs.beat().system_status)
        log.append(gs.wait_disarmed(60.0) is not None)
        to_disarm_s = gs.clock_s() - t_loss

        takeoff(gs, log)
        gs.repeat(sticks(gs))
        gs.collect(1.0)
        log.append((gs.set_mode(POSCTL), gs.settle_beat().main_mode))
        # from the first position stamped at or after the vehicle's clock when the sticks went
        # (what was waiting read first): the next position to arrive may be one a starved ground
        # station had left waiting, and time before the sticks would count as theirs
        sticks_ms = gs.clock_s() * 1e3
        gs.repeat(sticks(gs, 800))
        start = gs.position_at(sticks_ms, timeout_s=2.0)
        end = gs.position_at(start.time_boot_ms + 4000, timeout_s=12.0)
        moved_m = end.x - start.x
        gs.repeat(None)
        t_loss = gs.clock_s()
        hold_text, to_hold_s = gs.timed_wait(is_failsafe_text, 5.0)
        log.append(hold_text is not None and "Hold for 5 seconds" in hold_text.text)
        log.append(gs.wait_mode(AUTO, LOITER, 3.0) is not None)
        log.append(gs.wait_mode(AUTO, RTL, 10.0) is not None)
        to_return_s = gs.clock_s() - t_loss
        return log, (failsafe_text is not None, to_failsafe_s, to_disarm_s, moved_m, to_hold_s, to_return_s)

    seen = both(vehicles, flight)
    (log_px4, times_px4), (log, times) = seen["px4"], seen["sitl"]
    assert log == log_px4
    assert log_px4[6:9] == [True, M.MAV_STATE_CRITICAL, True] and log_px4[13] == (M.MAV_RESULT_ACCEPTED, POSCTL)
    (text_px4, failsafe_px4, disarm_px4, moved_px4, hold_px4, return_px4) = times_px4
    (text, failsafe, disarm, moved, hold, back) = times
    assert text and text_px4
    # the SITL stamps a setpoint with the simulated time it is read at: starved of CPU, a real-time
    # SITL reads a backlog late and then catches up, and the loss shows early (0.23 s against
    # PX4's 1.07 s once, in a fresh clone's make test)
    assert failsafe == pytest.approx(failsafe_px4, abs=0.9) and hold == pytest.approx(hold_px4, abs=0.5)
    assert disarm == pytest.approx(disarm_px4, rel=0.3) and back == pytest.approx(return_px4, abs=1.5)
    # distance in 4 s of the vehicle's own clock. Timed by the ground station's, PX4 flew 6.7 m once in
    # CI against 7.2-8.7 m in four runs here: PX4's SIH runs lockstep, and a starved PX4's clock runs
    # slow. By its own clock 8.2 m idle and 8.4 m beside four CPU burners, the SITL 9.0 m.
    assert moved_px4 > 6.0 and moved == pytest.approx(moved_px4, rel=0.3)
