"""AUTO.MISSION's items and the automatic modes' straight moves (pure), and the autopilot flying a
mission on the truth physics."""

import math

import pytest

from sitl.autopilot import modes
from sitl.autopilot.autopilot import ACCEPTED
from sitl.autopilot.mission import ItemKind, MissionItem, MissionRun, Step
from sitl.autopilot.trajectory import StraightMove
from tests.unit.test_autopilot import Harness, model  # noqa: F401 - the fixture


def test_a_straight_move_accelerates_cruises_and_stops_at_the_goal():
    move = StraightMove((0.0, 0.0, -2.0), (15.0, 0.0, -2.0), 5.0, 3.0)
    assert move.duration_s() == pytest.approx(5.0 / 3.0 + 15.0 / 5.0)
    speeds = [math.hypot(*move.setpoint(t)[1][:2]) for t in (0.5, 2.5, move.duration_s() - 0.5)]
    assert speeds == pytest.approx([1.5, 5.0, 1.5])
    pos, vel = move.setpoint(move.duration_s() + 1.0)
    assert pos == (15.0, 0.0, -2.0) and vel == (0.0, 0.0, 0.0)
    short = StraightMove((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 5.0, 3.0)  # never reaches the cruise speed
    assert max(math.hypot(*short.setpoint(t / 100)[1]) for t in range(200)) == pytest.approx(math.sqrt(3.0), rel=0.02)


def test_items_are_flown_in_order_with_speed_changes_and_holds():
    items = (MissionItem(ItemKind.CHANGE_SPEED, speed_m_s=2.0),
             MissionItem(ItemKind.WAYPOINT, (10.0, 0.0, -5.0), hold_s=1.0),
             MissionItem(ItemKind.RETURN_TO_LAUNCH))
    run = MissionRun(items)
    target = run.step(0, (0.0, 0.0, -5.0), 0.0, 2.0, 0.8)
    assert target.step == Step.GO and target.position_ned_m == (10.0, 0.0, -5.0) and run.speed_m_s == 2.0
    assert run.step(1_000_000, (9.5, 0.0, -5.0), 0.0, 2.0, 0.8, under_way=True).step == Step.GO
    assert run.take_reached() == [0]
    assert run.step(2_000_000, (9.5, 0.0, -5.0), 0.0, 2.0, 0.8).step == Step.GO  # arrived: holding 1 s
    assert run.take_reached() == [1]
    assert run.step(3_100_000, (9.9, 0.0, -5.0), 0.0, 2.0, 0.8).step == Step.RETURN
    assert run.finished and run.take_reached() == [2]


def test_a_mission_on_the_ground_climbs_first():
    run = MissionRun((MissionItem(ItemKind.WAYPOINT, (5.0, 0.0, -8.0)),))
    run.start_on_ground((0.0, 0.0, 0.0), 2.5, 0.0)
    target = run.step(0, (0.0, 0.0, 0.0), 0.0, 2.0, 0.8)
    assert target.position_ned_m == (0.0, 0.0, -8.0)  # straight up to the first item's altitude


def test_the_autopilot_flies_a_mission_and_lands_at_its_end(model):  # noqa: F811
    h = Harness(model)
    h.run(0.6)
    h.ap.load_mission((MissionItem(ItemKind.TAKEOFF, (None, None, -3.0)),
                       MissionItem(ItemKind.WAYPOINT, (8.0, 0.0, -3.0)),
                       MissionItem(ItemKind.WAYPOINT, (8.0, 6.0, -4.0)),
                       MissionItem(ItemKind.LAND, (8.0, 6.0, None))))
    assert h.ap.set_mode(modes.AUTO_MISSION).result == ACCEPTED
    assert h.ap.arm().result == ACCEPTED
    assert h.run(60.0, until=lambda: not h.ap.armed)
    assert h.ap.reached == [0, 1, 2]
    assert h.pos[0] == pytest.approx(8.0, abs=0.3) and h.pos[1] == pytest.approx(6.0, abs=0.3)
    assert h.ap.mode == modes.AUTO_LOITER and h.pos[2] == 0.0
