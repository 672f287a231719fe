"""The mission protocol state machine, driven message by message (no sockets).

Every inbound message is packed by a pymavlink encoder with a real source id and parsed back,
so the protocol sees exactly what the router would hand it.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import all as mavlink

from autopilot.mavlink.mission import MissionProtocol
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore

LAT0, LON0 = 473977420, 85455940  # Zurich, degE7


def wire(msg, src=(255, 190)):
    """Pack ``msg`` as system/component ``src`` and decode it again."""
    enc = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    enc.robust_parsing = True
    buf = msg.pack(enc)
    dec = mavlink.MAVLink(None)
    out = dec.parse_buffer(buf)
    assert out and len(out) == 1
    return out[0]


def item_int(
    seq,
    cmd=mi.NAV_WAYPOINT,
    *,
    frame=mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
    p1=0.0,
    p2=0.0,
    x=None,
    y=None,
    z=10.0,
    mission_type=0,
    target=(1, 1),
):
    x = LAT0 + 1000 * seq if x is None else x
    y = LON0 + 1000 * seq if y is None else y
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], seq, frame, cmd, 0, 1, p1, p2, 0.0, math.nan, x, y, z, mission_type
    )


def count(n, mission_type=0, target=(1, 1)):
    return mavlink.MAVLink_mission_count_message(target[0], target[1], n, mission_type)


class Harness:
    def __init__(self, **kw):
        self.store = MissionStore()
        self.changes: list[str] = []
        self.texts: list[tuple[int, str]] = []
        self.proto = MissionProtocol(
            self.store,
            sysid=1,
            on_change=self.changes.append,
            statustext=lambda sev, t: self.texts.append((sev, t)),
            **kw,
        )
        self.t = 0.0

    def send(self, msg, peer="A", src=(255, 190), dt=0.01):
        self.t += dt
        out = self.proto.handle(wire(msg, src), peer, self.t)
        assert out is not None, "mission message not consumed"
        return out

    def upload(self, items, peer="A", src=(255, 190)):
        out = self.send(count(len(items)), peer, src)
        for it in items:
            ((req, to),) = out
            assert req.get_type() == "MISSION_REQUEST_INT" and to == peer
            assert req.seq == it.seq
            out = self.send(it, peer, src)
        return out


def only(out, mtype):
    msgs = [m for m, _ in out if m.get_type() == mtype]
    assert len(msgs) == 1, [m.get_type() for m, _ in out]
    return msgs[0]


def test_upload_completes_swaps_mission_and_acks_with_target_of_sender():
    h = Harness()
    items = [item_int(0, mi.NAV_TAKEOFF, x=0, y=0), item_int(1), item_int(2, p1=3.0, p2=2.0)]
    out = h.upload(items, src=(245, 190))
    ack = only(out, "MISSION_ACK")
    assert ack.type == mi.MISSION_ACCEPTED and ack.mission_type == 0
    assert (ack.target_system, ack.target_component) == (245, 190)
    assert [it.command for it in h.store.items] == [mi.NAV_TAKEOFF, 16, 16]
    assert h.store.items[2].param1 == 3.0 and h.store.items[2].x == LAT0 + 2000
    assert h.store.state == mi.STATE_NOT_STARTED and h.changes == ["uploaded"]


def test_download_round_trip_int_and_legacy_forms():
    h = Harness()
    items = [item_int(0), item_int(1, mi.NAV_LOITER_TIME, p1=5.0), item_int(2, mi.NAV_LAND)]
    h.upload(items)
    c = only(
        h.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0), peer="B"), "MISSION_COUNT"
    )
    assert c.count == 3 and c.mission_type == 0
    for seq in range(3):
        m = only(
            h.send(mavlink.MAVLink_mission_request_int_message(1, 1, seq, 0), peer="B"),
            "MISSION_ITEM_INT",
        )
        sent = items[seq]
        assert (m.seq, m.command, m.frame, m.x, m.y) == (
            seq,
            sent.command,
            sent.frame,
            sent.x,
            sent.y,
        )
        assert m.z == pytest.approx(sent.z) and m.param1 == pytest.approx(sent.param1)
        assert m.current == (1 if seq == 0 else 0)
    legacy = only(
        h.send(mavlink.MAVLink_mission_request_message(1, 1, 1, 0), peer="B"), "MISSION_ITEM"
    )
    assert legacy.frame == mi.FRAME_GLOBAL_RELATIVE_ALT
    assert legacy.x == pytest.approx((LAT0 + 1000) * 1e-7, abs=1e-6)
    bad = only(
        h.send(mavlink.MAVLink_mission_request_int_message(1, 1, 3, 0), peer="B"), "MISSION_ACK"
    )
    assert bad.type == mi.MISSION_INVALID_SEQUENCE


def test_unsupported_item_is_refused_at_upload_and_old_mission_kept():
    h = Harness()
    h.upload([item_int(0), item_int(1)])
    old = h.store.items
    out = h.send(count(2))
    assert only(out, "MISSION_REQUEST_INT").seq == 0
    out = h.send(item_int(0))
    do_set_servo = 183
    out = h.send(item_int(1, do_set_servo, frame=mi.FRAME_MISSION))
    assert only(out, "MISSION_ACK").type == mi.MISSION_UNSUPPORTED
    assert h.store.items == old
    assert any("rejected" in t for _, t in h.texts)


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (item_int(0, frame=1), mi.MISSION_UNSUPPORTED_FRAME),  # MAV_FRAME_LOCAL_NED
        (item_int(0, x=950_000_000), mi.MISSION_INVALID_PARAM5_X),
        (item_int(0, y=-1_900_000_000), mi.MISSION_INVALID_PARAM6_Y),
        (item_int(0, z=math.nan), mi.MISSION_INVALID_PARAM7),
        (item_int(0, x=0, y=0), mi.MISSION_INVALID_PARAM5_X),  # a waypoint on Null Island
        (item_int(0, p1=-1.0), mi.MISSION_INVALID_PARAM1),  # negative hold time
        (
            item_int(0, mi.DO_JUMP, frame=mi.FRAME_MISSION, p1=5.0, p2=1.0),
            mi.MISSION_INVALID_PARAM1,
        ),
        (
            item_int(0, mi.DO_JUMP, frame=mi.FRAME_MISSION, p1=0.0, p2=1.0),
            mi.MISSION_INVALID_PARAM1,
        ),
        (
            item_int(0, mi.DO_CHANGE_SPEED, frame=mi.FRAME_MISSION, p2=math.nan),
            mi.MISSION_INVALID_PARAM2,
        ),
        (item_int(0, mi.NAV_LOITER_TIME, p1=math.nan), mi.MISSION_INVALID_PARAM1),
    ],
)
def test_invalid_items_get_the_specific_error(item, result):
    h = Harness()
    h.send(count(2))
    assert only(h.send(item), "MISSION_ACK").type == result
    assert h.store.items == ()


def test_out_of_order_and_duplicate_items_are_handled():
    h = Harness()
    h.send(count(3))
    out = h.send(item_int(1))  # early: the protocol asks for 0 again
    assert only(out, "MISSION_REQUEST_INT").seq == 0
    assert only(h.send(item_int(0)), "MISSION_REQUEST_INT").seq == 1
    assert h.send(item_int(0)) == []  # duplicate: ignored
    assert only(h.send(count(3)), "MISSION_REQUEST_INT").seq == 1  # repeated COUNT: continue
    h.send(item_int(1))
    ack = only(h.send(item_int(2)), "MISSION_ACK")
    assert ack.type == mi.MISSION_ACCEPTED and len(h.store.items) == 3
    # The client did not hear our ACK and sends the last item again: it gets the ACK again.
    assert only(h.send(item_int(2)), "MISSION_ACK").type == mi.MISSION_ACCEPTED
    assert h.changes == ["uploaded"]


def test_silence_re_requests_then_times_out_keeping_old_mission():
    h = Harness(retry_s=0.25, timeout_s=2.0)
    h.upload([item_int(0)])
    old = h.store.items
    h.send(count(2))
    h.send(item_int(0))
    t0 = h.t
    assert h.proto.tick(t0 + 0.1) == [] or all(
        m.get_type() == "MISSION_CURRENT" for m, _ in h.proto.tick(t0 + 0.1)
    )
    re = [m for m, _ in h.proto.tick(t0 + 0.3) if m.get_type() == "MISSION_REQUEST_INT"]
    assert [m.seq for m in re] == [1]
    out = h.proto.tick(t0 + 2.1)
    assert only(out, "MISSION_ACK").type == mi.MISSION_OPERATION_CANCELLED
    assert h.store.items == old
    assert [m for m, _ in h.proto.tick(t0 + 2.5) if m.get_type() == "MISSION_REQUEST_INT"] == []


def test_two_peers_upload_interleaved_each_atomic():
    h = Harness()
    a = [item_int(0, z=11.0), item_int(1, z=11.0)]
    b = [item_int(0, z=22.0), item_int(1, z=22.0), item_int(2, z=22.0)]
    ra = h.send(count(2), "A", (255, 190))
    rb = h.send(count(3), "B", (245, 190))
    assert only(ra, "MISSION_REQUEST_INT").target_system == 255
    assert only(rb, "MISSION_REQUEST_INT").target_system == 245
    h.send(a[0], "A", (255, 190))
    h.send(b[0], "B", (245, 190))
    h.send(b[1], "B", (245, 190))
    assert only(h.send(a[1], "A", (255, 190)), "MISSION_ACK").type == 0
    assert [it.z for it in h.store.items] == [11.0, 11.0]
    assert only(h.send(b[2], "B", (245, 190)), "MISSION_ACK").type == 0
    assert [it.z for it in h.store.items] == [22.0, 22.0, 22.0]


def test_fence_and_rally_are_answered_honestly():
    h = Harness()
    for mtype in (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY):
        c = only(h.send(mavlink.MAVLink_mission_request_list_message(1, 1, mtype)), "MISSION_COUNT")
        assert (c.count, c.mission_type) == (0, mtype)
        ack = only(h.send(count(3, mission_type=mtype)), "MISSION_ACK")
        assert (ack.type, ack.mission_type) == (mi.MISSION_UNSUPPORTED, mtype)
        ack = only(h.send(mavlink.MAVLink_mission_clear_all_message(1, 1, mtype)), "MISSION_ACK")
        assert ack.type == mi.MISSION_ACCEPTED


def test_clear_all_and_zero_count_clear_the_mission():
    h = Harness()
    h.upload([item_int(0), item_int(1)])
    ack = only(h.send(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), "MISSION_ACK")
    assert ack.type == mi.MISSION_ACCEPTED and h.store.items == ()
    assert h.store.state == mi.STATE_NO_MISSION
    h.upload([item_int(0)])
    assert only(h.send(count(0)), "MISSION_ACK").type == mi.MISSION_ACCEPTED
    assert h.store.items == () and h.changes == ["uploaded", "cleared", "uploaded", "cleared"]


def test_set_current_valid_and_invalid():
    h = Harness()
    h.upload([item_int(0), item_int(1), item_int(2)])
    cur = only(h.send(mavlink.MAVLink_mission_set_current_message(1, 1, 2)), "MISSION_CURRENT")
    assert (cur.seq, cur.total) == (2, 3) and h.store.current == 2
    cur = only(h.send(mavlink.MAVLink_mission_set_current_message(1, 1, 7)), "MISSION_CURRENT")
    assert cur.seq == 2 and h.store.current == 2
    assert any("does not exist" in t for _, t in h.texts)


def test_messages_for_another_system_are_dropped_silently():
    h = Harness()
    assert h.send(count(2, target=(7, 1))) == []
    assert h.send(mavlink.MAVLink_mission_request_list_message(1, 50, 0)) == []
    assert h.proto.handle(wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), "A", 0) is None


def test_tick_reports_progress_items_reached_and_current_changes():
    h = Harness()
    h.upload([item_int(0), item_int(1)])
    first = h.proto.tick(10.0)
    assert only(first, "MISSION_CURRENT").total == 2
    assert h.proto.tick(10.1) == []  # nothing changed and less than 1 s since the last one
    h.store.reached.append(0)
    h.store.current = 1
    h.store.state = mi.STATE_ACTIVE
    out = h.proto.tick(10.2)
    assert only(out, "MISSION_ITEM_REACHED").seq == 0
    cur = only(out, "MISSION_CURRENT")
    assert (cur.seq, cur.mission_state) == (1, mi.STATE_ACTIVE)
    assert all(to is None for _, to in out)  # progress goes to every peer
    assert only(h.proto.tick(11.3), "MISSION_CURRENT").seq == 1  # 1 Hz while unchanged


def test_legacy_mission_item_upload_with_nan_latitude_is_refused():
    h = Harness()
    h.send(count(1))
    m = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mi.FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0, math.nan, 8.5, 10.0, 0
    )
    assert only(h.send(m), "MISSION_ACK").type == mi.MISSION_INVALID_PARAM5_X
    h.send(count(1))
    m = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mi.FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0, 47.5, 8.5, 10.0, 0
    )
    assert only(h.send(m), "MISSION_ACK").type == mi.MISSION_ACCEPTED
    assert h.store.items[0] == MissionItem(
        0, mi.FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 475000000, 85000000, 10.0
    )


def test_too_many_items_get_no_space():
    h = Harness()
    assert only(h.send(count(mi.MAX_ITEMS + 1)), "MISSION_ACK").type == mi.MISSION_NO_SPACE


def test_client_cancel_ends_the_upload():
    h = Harness()
    h.upload([item_int(0)])
    old = h.store.items
    h.send(count(2))
    h.send(mavlink.MAVLink_mission_ack_message(1, 1, mi.MISSION_OPERATION_CANCELLED, 0))
    assert h.send(item_int(0)) == []
    assert h.store.items == old


def test_bad_retry_configuration_is_refused():
    with pytest.raises(ValueError):
        MissionProtocol(MissionStore(), 1, retry_s=1.0, timeout_s=0.5)


def test_download_request_abandons_the_same_peers_upload():
    # A stale duplicate MISSION_COUNT (a lossy link) starts an upload the client never serves;
    # the client's next download must be answered at once, with the mission it uploaded.
    h = Harness()
    h.upload([item_int(0), item_int(1)])
    old = h.store.items
    h.send(count(2))  # the stale duplicate
    c = only(h.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), "MISSION_COUNT")
    assert c.count == 2
    m = only(h.send(mavlink.MAVLink_mission_request_int_message(1, 1, 1, 0)), "MISSION_ITEM_INT")
    assert m.seq == 1 and h.store.items == old
    assert [m for m, _ in h.proto.tick(h.t + 0.5) if m.get_type() == "MISSION_REQUEST_INT"] == []


def test_refusal_ack_is_repeated_when_the_client_repeats_the_refused_item():
    # Over a lossy link the refusal ACK can be lost; the client then resends the item.
    h = Harness()
    h.send(count(3))
    h.send(item_int(0))
    bad = item_int(1, 183, frame=mi.FRAME_MISSION)  # DO_SET_SERVO
    assert only(h.send(bad), "MISSION_ACK").type == mi.MISSION_UNSUPPORTED
    assert only(h.send(bad), "MISSION_ACK").type == mi.MISSION_UNSUPPORTED
    assert h.send(item_int(0)) == []  # anything else from the dead upload: dropped


def test_an_expired_peer_leaves_no_state_behind():
    """Per-peer tables are dropped when the router expires the peer: 40 peers that each
    downloaded the mission, half-uploaded one or finished one and went silent hold nothing."""
    h = Harness()
    for i in range(40):
        peer = f"P{i}"
        if i % 3 == 0:
            h.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0), peer)
        elif i % 3 == 1:
            h.send(count(3), peer)  # upload left half done
        else:
            h.upload([item_int(0)], peer)
    assert h.proto.peers_kept() == 40
    for i in range(40):
        h.proto.forget(f"P{i}")
    assert h.proto.peers_kept() == 0
    # a peer that comes back starts afresh
    out = h.upload([item_int(0), item_int(1)], "P1")
    assert only(out, "MISSION_ACK").type == mi.MISSION_ACCEPTED


def test_the_mission_service_forgets_peers_the_router_expires():
    from autopilot.mavlink.nav_commands import MissionService

    class Router:
        def __init__(self):
            self.on_peer_expired = []

        def send(self, msg, peer=None):
            """Outgoing frames are not looked at here."""

    r = Router()
    h = Harness()
    MissionService(r, h.proto, lambda: h.t)
    h.send(count(3), "A")
    assert h.proto.peers_kept() == 1
    for fn in r.on_peer_expired:
        fn("A")
    assert h.proto.peers_kept() == 0
