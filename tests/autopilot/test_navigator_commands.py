"""Navigation commands (NAV_TAKEOFF, DO_REPOSITION, MISSION_START ...) against a real vehicle:
the results and refusals a ground station sees, and what the vehicle does."""

from __future__ import annotations

import math

from autopilot.core import FlightMode
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, DENIED, Command
from autopilot.mavlink.mission import MissionProtocol
from autopilot.mavlink.nav_commands import INT32_MAX, NavCommands
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem
from tests.autopilot.test_navigator_flight import HOME, Flight, wp

NAN = math.nan


def cmd(command, *p, frame=None, x=0, y=0):
    params = tuple(float(v) for v in p) + (NAN,) * (7 - len(p))
    return Command(command, params, frame=frame, x=x, y=y)


def rig():
    f = Flight()
    proto = MissionProtocol(f.mission, 1)
    return f, NavCommands(f.vehicle, f.nav, proto)


def test_takeoff_refused_disarmed_then_climbs_to_the_amsl_altitude():
    f, c = rig()
    res = c.takeoff(cmd(M.MAV_CMD_NAV_TAKEOFF), None)
    assert res.result == DENIED and "arm" in res.text
    assert f.vehicle.arm().ok
    low = c.takeoff(cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, HOME.alt_amsl_m + 0.5), None)
    assert low.result == DENIED  # half a metre above home is not a takeoff
    res = c.takeoff(cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, HOME.alt_amsl_m + 7), None)
    assert res.result == ACCEPTED and f.vehicle.mode == FlightMode.AUTO_TAKEOFF
    assert f.run(20, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    f.run(3)
    assert abs(f.trace[-1][3] - 7.0) < 0.3


def test_reposition_checks_and_int32_max_keeps_the_position():
    f, c = rig()
    goto = M.MAV_CMD_DO_REPOSITION
    assert c.reposition(cmd(goto, -1, 1, 0, NAN, 47.4, 8.5, 500), None).result == DENIED  # ground
    assert f.vehicle.arm().ok
    c.takeoff(cmd(M.MAV_CMD_NAV_TAKEOFF), None)
    assert f.run(20, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    bad = cmd(goto, -1, 1, 0, NAN, 95.0, 8.5, NAN)
    assert c.reposition(bad, None).result == DENIED
    half = cmd(goto, -1, 1, 0, NAN, 47.4, NAN, NAN)
    assert c.reposition(half, None).result == DENIED
    n0, e0 = f.trace[-1][1:3]
    climb = Command(
        goto,
        (-1.0, 1.0, 0.0, NAN, float(INT32_MAX), float(INT32_MAX), 6.0),
        frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        x=INT32_MAX,
        y=INT32_MAX,
    )
    assert c.reposition(climb, None).result == ACCEPTED
    f.run(10)
    _, n1, e1, h1, _, _ = f.trace[-1]
    assert math.hypot(n1 - n0, e1 - e0) < 0.5 and abs(h1 - 6.0) < 0.3


def test_change_speed_mission_start_and_set_current():
    f, c = rig()
    assert c.change_speed(cmd(M.MAV_CMD_DO_CHANGE_SPEED, 1, 0), None).result == DENIED
    assert c.change_speed(cmd(M.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0), None).result == ACCEPTED
    assert f.nav.nav.speed_m_s == 3.0
    assert c.mission_start(cmd(M.MAV_CMD_MISSION_START), None).result == DENIED  # no mission
    f.mission.replace(
        [
            MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
            wp(1, 10, 0, 5),
            wp(2, 10, 10, 5),
        ]
    )
    setc = M.MAV_CMD_DO_SET_MISSION_CURRENT
    assert c.set_mission_current(cmd(setc, 5), None).result == DENIED
    assert c.set_mission_current(cmd(setc, 2), None).result == ACCEPTED
    assert f.mission.current == 2
    assert c.mission_start(cmd(M.MAV_CMD_MISSION_START, 7), None).result == DENIED
    assert c.mission_start(cmd(M.MAV_CMD_MISSION_START, 0), None).result == ACCEPTED
    assert f.vehicle.mode == FlightMode.AUTO_MISSION
    pause = M.MAV_CMD_DO_PAUSE_CONTINUE
    assert c.pause_continue(cmd(pause, 0), None).result == ACCEPTED
    assert f.vehicle.mode == FlightMode.AUTO_LOITER
    assert c.pause_continue(cmd(pause, 1), None).result == ACCEPTED
    assert f.vehicle.mode == FlightMode.AUTO_MISSION
