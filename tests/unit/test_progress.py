"""The run's progress line: phases from PX4 heartbeats, simulated time from stamps, the line's output."""

import io

from pymavlink.dialects.v20 import common as mavlink

from gcs.progress import FleetStatus, StatusLine, vehicle_phase

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def heartbeat(sys_id: int, base_mode: int, custom_mode: int, autopilot=mavlink.MAV_AUTOPILOT_PX4):
    """A HEARTBEAT as the recorder hands it over: packed by sys_id and parsed back."""
    msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, custom_mode,
                                            mavlink.MAV_STATE_ACTIVE, 3)
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(mavlink.MAVLink(None, srcSystem=sys_id, srcComponent=1))))


def test_phases_follow_px4_modes():
    assert vehicle_phase(False, False, px4_mode(4, 3)) == "preflight"
    assert vehicle_phase(True, False, px4_mode(4, 2)) == "taking off"
    assert vehicle_phase(True, True, px4_mode(6)) == "mission"
    assert vehicle_phase(True, True, px4_mode(3)) == "holding"  # POSCTL: e.g. the offboard-loss failsafe
    assert vehicle_phase(True, True, px4_mode(4, 6)) == "landing"
    assert vehicle_phase(True, True, px4_mode(4, 5)) == "landing"  # RTL
    assert vehicle_phase(False, True, px4_mode(4, 6)) == "landed"


def test_fleet_status_counts_vehicles_and_keeps_the_newest_stamp():
    now = [0.0]
    status = FleetStatus(clock=lambda: now[0])
    assert status.view().summary() == "no vehicle seen yet"
    status.observe(None, heartbeat(1, ARMED, px4_mode(4, 2)))
    now[0] = 2.5
    status.observe(None, heartbeat(2, ARMED, px4_mode(6)))
    status.observe(None, heartbeat(3, ARMED, px4_mode(6)))
    status.observe(None, heartbeat(4, 0, 0, autopilot=mavlink.MAV_AUTOPILOT_INVALID))  # a payload: not a vehicle
    status.observe(12_345, None)  # a stamped message
    status.observe(12_000, None)  # older: kept the newest
    view = status.view()
    assert view.summary() == "taking off 1, mission 2"
    assert view.sim_time_s == 12.345
    assert view.first_wall_s == {"taking off": 0.0, "mission": 2.5}
    status.observe(None, heartbeat(1, 0, px4_mode(4, 6)))  # disarmed after it had been armed
    assert status.view().phases[1] == "landed"


def test_status_line_off_a_terminal_prints_a_line_every_period():
    out, now = io.StringIO(), [0.0]
    line = StatusLine(out, period_s=5.0, clock=lambda: now[0], tty=False)
    for k in range(25):  # 12 s in steps of 0.5 s
        now[0] = 0.5 * k
        line.show(f"t = {now[0]:.1f}")
    line.say("done")
    assert out.getvalue().splitlines() == ["t = 0.0", "t = 5.0", "t = 10.0", "done"]


def test_status_line_on_a_terminal_rewrites_itself():
    out = io.StringIO()
    line = StatusLine(out, tty=True)
    line.show("starting: a long text")
    line.show("mission 3")
    line.close()
    assert out.getvalue() == "\rstarting: a long text" + "\rmission 3" + " " * 12 + "\n"
