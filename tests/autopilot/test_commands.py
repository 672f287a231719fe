import math

from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, FAILED, UNSUPPORTED, CommandService

from .conftest import client_msg, make_peer

NAN = math.nan


def long(cmd, *params, confirmation=0):
    p = list(params) + [NAN] * (7 - len(params))
    return client_msg(M.MAVLink_command_long_message(1, 1, cmd, confirmation, *p))


def test_unregistered_command_is_acked_unsupported_with_its_id(router, peer):
    svc = CommandService(router)
    assert svc.handle(long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 10), peer)
    (ack,) = router.sent("COMMAND_ACK")
    assert (ack.command, ack.result) == (M.MAV_CMD_NAV_TAKEOFF, UNSUPPORTED)
    assert (ack.target_system, ack.target_component) == (255, 190)


def test_resend_does_not_repeat_the_side_effect(router, peer):
    svc = CommandService(router)
    calls = []
    svc.register(4242, lambda cmd, p: calls.append(cmd.p(1)) or ACCEPTED)
    svc.handle(long(4242, 1.0), peer)
    svc.handle(long(4242, 1.0, confirmation=1), peer)  # the client's retry: same answer
    svc.handle(long(4242, 1.0, confirmation=2), peer)
    assert calls == [1.0]
    assert [a.result for a in router.sent("COMMAND_ACK")] == [ACCEPTED] * 3
    svc.handle(long(4242, 1.0), peer)  # a fresh command (confirmation 0) runs again
    assert calls == [1.0, 1.0]


def test_resends_from_another_peer_or_after_the_window_run_again(router):
    svc = CommandService(router, dedupe_window_s=1.0)
    calls = []
    svc.register(4242, lambda cmd, p: calls.append(1) or ACCEPTED)
    a, b = make_peer(255, 190, ("a", 1)), make_peer(245, 190, ("b", 2))
    svc.handle(long(4242, 1.0), a)
    svc.handle(long(4242, 1.0, confirmation=1), b)
    svc.tick(5.0)
    svc.handle(long(4242, 1.0, confirmation=1), a)
    assert len(calls) == 3


def test_nan_params_are_not_given_and_a_failing_handler_acks_failed(router, peer):
    svc = CommandService(router)
    seen = []

    def handler(cmd, p):
        seen.append([cmd.given(i) for i in range(1, 8)])
        raise RuntimeError("bug")

    svc.register(4243, handler)
    svc.handle(long(4243, 1.0), peer)
    assert seen == [[True] + [False] * 6]
    (ack,) = router.sent("COMMAND_ACK")
    assert ack.result == FAILED
    assert "failed" in router.sent("STATUSTEXT")[0].text


def test_command_int_carries_frame_and_integer_position(router, peer):
    svc = CommandService(router)
    got = []
    svc.register(M.MAV_CMD_DO_REPOSITION, lambda cmd, p: got.append(cmd) or ACCEPTED)
    msg = client_msg(
        M.MAVLink_command_int_message(
            1, 1, 6, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, NAN, 473977420, 85455940, 20.0
        )
    )
    svc.handle(msg, peer)
    (cmd,) = got
    assert cmd.is_int and cmd.frame == 6 and cmd.x == 473977420 and cmd.y == 85455940
    assert cmd.p(7) == 20.0 and not cmd.given(4)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_an_infinite_parameter_is_refused_for_every_command(router, peer):
    # DO_REPOSITION with lat/lon = +inf used to be ACCEPTED as "stay": the handler read inf
    # as "not given" (NaN's meaning). No command takes an infinite value.
    svc = CommandService(router)
    calls = []
    svc.register(M.MAV_CMD_DO_REPOSITION, lambda cmd, p: calls.append(cmd) or ACCEPTED)
    for lat, lon in ((math.inf, math.inf), (math.inf, 8.5), (47.4, -math.inf)):
        svc.handle(long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, 500), peer)
    assert calls == []
    assert [a.result for a in router.sent("COMMAND_ACK")] == [M.MAV_RESULT_DENIED] * 3
    assert "param5 is infinite" in router.sent("STATUSTEXT")[0].text
    svc.handle(long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, NAN, 500), peer)
    assert len(calls) == 1  # NaN still means "not given"


def test_do_set_mode_refuses_a_base_mode_that_is_not_a_uint8(router, vehicle):
    from autopilot.mavlink.commands import install_vehicle_commands

    svc = CommandService(router)
    install_vehicle_commands(svc, vehicle)
    peer = make_peer()
    before = vehicle.mode
    for base in (-1, 3.7, -255, 256, 1e12):
        svc.handle(long(M.MAV_CMD_DO_SET_MODE, base, 2, 0), peer)  # ALTCTL
    acks = router.sent("COMMAND_ACK")
    assert [a.result for a in acks] == [M.MAV_RESULT_DENIED] * 5
    assert vehicle.mode == before
    svc.handle(long(M.MAV_CMD_DO_SET_MODE, 1, 2, 0), peer)
    assert router.sent("COMMAND_ACK")[-1].result == ACCEPTED and vehicle.mode.name == "ALTCTL"


def test_a_command_flood_from_one_peer_is_rate_limited_and_others_are_served(router):
    clock = FakeClock()
    router.clock = clock
    svc = CommandService(router, rate_hz=100, burst=200)
    calls = []
    svc.register(4242, lambda cmd, p: calls.append(p) or ACCEPTED)
    flooder, other = make_peer(200, 190, ("h", 1)), make_peer(255, 190, ("h", 2))
    for _ in range(1000):  # all within one instant
        svc.handle(long(4242, 1.0), flooder)
    assert len(calls) == 200 and svc.rate_limited == 800
    warned = [t for t in router.sent("STATUSTEXT") if "rate" in t.text]
    assert len(warned) == 1  # once a second, not once per dropped command
    svc.handle(long(4242, 2.0), other)
    assert calls[-1] is other  # another peer has its own budget
    clock.t += 0.5  # half a second later: 50 more for the flooder
    for _ in range(100):
        svc.handle(long(4242, 1.0), flooder)
    assert sum(1 for c in calls if c is flooder) == 250
