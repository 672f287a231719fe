"""Standard modes: AVAILABLE_MODES as QGC reads it, CURRENT_MODE, DO_SET_STANDARD_MODE."""

from __future__ import annotations

import math

from autopilot.core import FlightMode, Outcome, ResultCode
from autopilot.mavlink import modes as md
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, DENIED, Command, CommandService, Result
from autopilot.mavlink.standard_modes import (
    DO_SET_STANDARD_MODE,
    StandardModesService,
    available_modes,
    mode_for_standard,
)

NAN = math.nan


class FakeRouter:
    def __init__(self):
        self.sent = []

    def send(self, msg, peer=None):
        self.sent.append((msg, peer))

    def statustext(self, severity, text, peer=None):
        self.sent.append((("STATUSTEXT", severity, text), peer))


class Peer:
    sysid, compid = 255, 190


def request(msg_id, index=NAN):
    return Command(M.MAV_CMD_REQUEST_MESSAGE, (float(msg_id), index, NAN, NAN, NAN, NAN, NAN))


def rig(previous=None):
    router = FakeRouter()
    commands = CommandService(router)
    if previous is not None:
        commands.register(M.MAV_CMD_REQUEST_MESSAGE, previous)
    state = {"mode": FlightMode.STABILIZED}

    def set_mode(mode):
        state["mode"] = mode
        return Outcome(ResultCode.ACCEPTED)

    svc = StandardModesService(router, commands, lambda: state["mode"], set_mode)
    return router, commands, svc, state


def test_available_modes_table_is_complete_and_px4_encoded():
    msgs = available_modes()
    assert [m.mode_index for m in msgs] == list(range(1, len(md.ALL_MODES) + 1))
    assert {m.number_modes for m in msgs} == {len(md.ALL_MODES)}
    by_name = {m.mode_name: m for m in msgs}
    assert by_name["Mission"].standard_mode == M.MAV_STANDARD_MODE_MISSION
    assert by_name["Return"].standard_mode == M.MAV_STANDARD_MODE_SAFE_RECOVERY
    assert by_name["Position"].standard_mode == M.MAV_STANDARD_MODE_POSITION_HOLD
    assert by_name["Altitude"].standard_mode == M.MAV_STANDARD_MODE_ALTITUDE_HOLD
    assert by_name["Land"].standard_mode == M.MAV_STANDARD_MODE_LAND
    assert by_name["Takeoff"].standard_mode == M.MAV_STANDARD_MODE_TAKEOFF
    assert by_name["Hold"].standard_mode == M.MAV_STANDARD_MODE_NON_STANDARD
    # custom_mode is the HEARTBEAT word: main mode in byte 2, sub mode in byte 3.
    assert by_name["Hold"].custom_mode == (4 << 16) | (3 << 24)
    assert by_name["Offboard"].custom_mode == 6 << 16
    assert by_name["Takeoff"].properties & M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    assert mode_for_standard(M.MAV_STANDARD_MODE_MISSION) == FlightMode.AUTO_MISSION
    # Orbit (issue 14): PX4's POSCTL main mode with the ORBIT sub mode, entered by DO_ORBIT only
    assert by_name["Orbit"].standard_mode == M.MAV_STANDARD_MODE_ORBIT
    assert by_name["Orbit"].custom_mode == (3 << 16) | (1 << 24)
    assert by_name["Orbit"].properties & M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    assert mode_for_standard(M.MAV_STANDARD_MODE_ORBIT) == FlightMode.ORBIT
    assert mode_for_standard(M.MAV_STANDARD_MODE_CRUISE) is None


def test_request_all_modes_sends_every_one_after_the_ack():
    router, commands, _, _ = rig()
    commands.execute(request(M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0.0), Peer())
    ack = router.sent[0][0]  # the ACK first, the modes right after it
    assert ack.get_type() == "COMMAND_ACK" and ack.result == ACCEPTED
    modes = [m for m, p in router.sent if getattr(m, "get_type", lambda: "")() == "AVAILABLE_MODES"]
    assert len(modes) == len(md.ALL_MODES)
    assert modes[-1].mode_index == modes[-1].number_modes  # QGC's "we are done" condition


def test_request_one_mode_by_index_and_out_of_range():
    router, commands, _, _ = rig()
    commands.execute(request(M.MAVLINK_MSG_ID_AVAILABLE_MODES, 3.0), Peer())
    modes = [m for m, p in router.sent if getattr(m, "get_type", lambda: "")() == "AVAILABLE_MODES"]
    assert [m.mode_index for m in modes] == [3]
    res = commands.execute(request(M.MAVLINK_MSG_ID_AVAILABLE_MODES, 99.0), Peer())
    assert res.result == DENIED


def test_other_message_requests_go_to_the_previous_handler():
    seen = []

    def previous(cmd, peer):
        seen.append(cmd.p(1))
        return Result(ACCEPTED)

    _, commands, _, _ = rig(previous)
    assert commands.execute(request(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION), Peer()).result == ACCEPTED
    assert seen == [float(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)]


def test_current_mode_streams_on_change_and_set_standard_mode_works():
    router, commands, svc, state = rig()
    svc.tick(0.0)
    svc.tick(0.5)  # unchanged and < 1 s: nothing new
    current = [m for m, _ in router.sent if getattr(m, "get_type", lambda: "")() == "CURRENT_MODE"]
    assert len(current) == 1 and current[0].custom_mode == md.custom_mode(FlightMode.STABILIZED)
    cmd = Command(DO_SET_STANDARD_MODE, (float(M.MAV_STANDARD_MODE_MISSION),) + (NAN,) * 6)
    assert commands.execute(cmd, Peer()).result == ACCEPTED
    assert state["mode"] == FlightMode.AUTO_MISSION
    svc.tick(0.6)
    current = [m for m, _ in router.sent if getattr(m, "get_type", lambda: "")() == "CURRENT_MODE"]
    assert current[-1].standard_mode == M.MAV_STANDARD_MODE_MISSION
    assert current[-1].custom_mode == md.custom_mode(FlightMode.AUTO_MISSION)
    # a standard mode with no mode of ours (ORBIT has one since issue 14: PX4's Orbit)
    bad = Command(DO_SET_STANDARD_MODE, (float(M.MAV_STANDARD_MODE_CRUISE),) + (NAN,) * 6)
    assert commands.execute(bad, Peer()).result == DENIED
