"""DO_LAND_START against the real emulator: MAVProxy's ``land`` command (which sends it) and
pymavlink. With a DO_LAND_START in the mission the vehicle leaves the leg it is flying and flies
the landing sequence after that item, landing where the sequence says; without one it refuses,
with the reason, and nothing changes."""

from __future__ import annotations

import math
import time

import pytest

from .conftest import drain, gcs_connection
from .test_mission_mavproxy import mavproxy, stop_mavproxy

pytestmark = pytest.mark.e2e
DO_LAND_START = 189


def item(mav, seq, cmd, n=None, e=None, alt=0.0, frame=6, p=(0.0, 0.0, 0.0, 0.0)):
    from autopilot.geo import DEFAULT_HOME, Home

    x = y = 0
    if n is not None:
        lat, lon, _ = Home(*DEFAULT_HOME).ned_to_geodetic(n, e, 0.0)
        x, y = round(lat * 1e7), round(lon * 1e7)
    return mav.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, *p, x, y, alt)


def upload(conn, items) -> None:
    drain(conn)
    conn.mav.mission_count_send(1, 1, len(items), 0)
    end = time.monotonic() + 20
    while time.monotonic() < end:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=1)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            assert m.type == 0, f"mission refused: {m.type}"
            return
        conn.mav.send(items[m.seq])
    raise TimeoutError("mission upload did not finish")


def ack_and_text(conn, cmd: int, *params) -> tuple[int, str]:
    """COMMAND_LONG (params 0 as MAVProxy sends them); (result, STATUSTEXT around the ACK)."""
    p = list(params) + [0.0] * (7 - len(params))
    drain(conn)
    conn.mav.command_long_send(1, 0, cmd, 0, *p)
    result, texts, end = None, [], time.monotonic() + 5
    while time.monotonic() < end and not (result is not None and texts):
        m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.3)
        if m is not None and m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        elif m is not None and m.command == cmd:
            result = m.result
    assert result is not None
    return result, "".join(texts)


def wait_msg(conn, pred, timeout_s, what, types):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = conn.recv_match(type=types, blocking=True, timeout=1)
        if m is not None and pred(m):
            return m
    raise AssertionError(f"timed out waiting for {what}")


def test_do_land_start_from_pymavlink_and_mavproxy_land(sitl_factory, tmp_path):
    from pymavlink import mavutil

    mav = mavutil.mavlink
    sitl = sitl_factory(speedup="4")
    gcs = gcs_connection(sitl)
    # no mission: refused with the reason
    result, text = ack_and_text(gcs, DO_LAND_START)
    assert result == mav.MAV_RESULT_DENIED and "no mission" in text
    # a mission without DO_LAND_START: refused, the mission untouched
    plain = [
        item(mav, 0, 22, alt=10.0, frame=6),
        item(mav, 1, 16, 40.0, 0.0, 10.0),
        item(mav, 2, 21),
    ]
    upload(gcs, plain)
    result, text = ack_and_text(gcs, DO_LAND_START)
    assert result == mav.MAV_RESULT_DENIED and "no DO_LAND_START" in text

    # the mission: take off, a long leg north, then the landing sequence: DO_LAND_START,
    # a waypoint 15 m east at 8 m, land there
    mission = [
        item(mav, 0, 22, alt=10.0),
        item(mav, 1, 16, 60.0, 0.0, 10.0),
        item(mav, 2, 16, 60.0, 60.0, 10.0),
        item(mav, 3, DO_LAND_START, frame=2),
        item(mav, 4, 16, 0.0, 15.0, 8.0),
        item(mav, 5, 21, 0.0, 15.0, 0.0),
    ]
    upload(gcs, mission)
    # MAVProxy up before the flight (its start-up takes long on a loaded machine)
    child = mavproxy(sitl.api_port, tmp_path)
    child.expect(r"Received \d+ parameters", timeout=120)
    # on the ground it is refused too (a landing sequence is flown from the air)
    result, text = ack_and_text(gcs, DO_LAND_START)
    assert result == mav.MAV_RESULT_DENIED and "on the ground" in text
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 29, 4, 4, 0, 0, 0, 0)
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    wait_msg(gcs, lambda m: m.seq == 1, 120, "the leg north (item 1)", ["MISSION_CURRENT"])
    wait_msg(
        gcs,
        lambda m: m.relative_alt > 9500 and m.lat > 473979000,
        120,
        "10 m up and on the way north",
        ["GLOBAL_POSITION_INT"],
    )

    # MAVProxy's `land` sends DO_LAND_START (target component 0, params 0)
    try:
        child.sendline("land")
        child.expect("Got COMMAND_ACK: DO_LAND_START: ACCEPTED", timeout=30)
    finally:
        stop_mavproxy(child)
    # the vehicle skips the rest of the leg (items 1-2) and flies the landing sequence
    cur = wait_msg(gcs, lambda m: m.seq >= 3, 30, "the landing sequence", ["MISSION_CURRENT"])
    assert cur.seq in (3, 4)
    reached = []

    def landed(m):
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
            return False
        return (
            m.get_type() == "HEARTBEAT"
            and m.get_srcComponent() == 1
            and not (m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        )

    wait_msg(gcs, landed, 240, "landed and disarmed", ["MISSION_ITEM_REACHED", "HEARTBEAT"])
    assert 2 not in reached and 4 in reached and 5 in reached
    pos = wait_msg(gcs, lambda m: True, 10, "position", ["GLOBAL_POSITION_INT"])
    from autopilot.geo import DEFAULT_HOME, Home

    n, e, _ = Home(*DEFAULT_HOME).geodetic_to_ned(pos.lat * 1e-7, pos.lon * 1e-7, 488.0)
    assert math.hypot(n - 0.0, e - 15.0) < 1.5, (n, e)
