"""A scripted mission test with pymavlink, written with the trirotor_sitl pytest plugin.

    pytest -p trirotor_sitl examples/test_mission_pymavlink.py

Uploads QGroundControl's square.plan (takeoff, three waypoints, return to launch), arms,
starts the mission and checks that every waypoint is reached and the vehicle lands at home.
"""

import time
from pathlib import Path

from pymavlink import mavutil

from trirotor_sitl import upload_plan, wait_landed, wait_mode

PLAN = Path(__file__).with_name("square.plan")
M = mavutil.mavlink


def command(conn, cmd, *params, timeout=5.0):
    """COMMAND_LONG, retried until its COMMAND_ACK; returns the result."""
    p = list(params) + [0.0] * (7 - len(params))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        conn.mav.command_long_send(conn.target_system, conn.target_component, cmd, 0, *p)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if ack is not None and ack.command == cmd:
            return ack.result
    raise AssertionError(f"no COMMAND_ACK for {cmd}")


def test_square_mission_lands_at_home(sitl):
    conn = sitl.pymavlink()
    assert upload_plan(conn, PLAN) == 5
    deadline = time.monotonic() + 30  # prearm checks (estimator, GPS) pass after a moment
    while command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
        assert time.monotonic() < deadline, "the vehicle never became armable"
        time.sleep(0.5)
    assert command(conn, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    wait_mode(conn, "MISSION")
    reached = set()
    deadline = time.monotonic() + 120
    while 3 not in reached:
        assert time.monotonic() < deadline, f"waypoints reached: {sorted(reached)}"
        m = conn.recv_match(type="MISSION_ITEM_REACHED", blocking=True, timeout=1.0)
        if m is not None:
            reached.add(m.seq)
    assert {1, 2, 3} <= reached
    wait_landed(conn, timeout=120)
    pos = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=5)
    assert pos is not None and abs(pos.x) < 3.0 and abs(pos.y) < 3.0  # back home
