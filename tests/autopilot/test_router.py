"""Who becomes a peer, when peers expire, and how much input one poll may take."""

import os

from autopilot.mavlink.codec import Encoder, M
from autopilot.mavlink.router import MAX_PENDING, Router

from .conftest import FakeLink, poll_all


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class OutLink(FakeLink):
    """A fake --out link: one configured destination."""

    def default_peers(self):
        return [("127.0.0.1", 14550)]


class Sink:
    def __init__(self):
        self.got = []

    def handle(self, msg, peer):
        self.got.append((msg.get_type(), peer))
        return True

    def tick(self, now_s):
        """No time-driven work in this test service."""


def _ping(sysid=255):
    return Encoder(sysid, 190).encode(M.MAVLink_ping_message(1, 1, 0, 0))


def _router(link=None, **kw):
    clock = FakeClock()
    link = link or FakeLink()
    r = Router([link], sysid=1, clock=clock, **kw)
    sink = Sink()
    r.services.append(sink)
    return r, link, sink, clock


def test_garbage_from_many_ports_makes_nobody_a_peer():
    # One garbage datagram from each of 40 ports used to make 40 permanent telemetry
    # destinations (SYS_STATUS load 84 -> 145 permille).
    r, link, _sink, _ = _router()
    link.inbox = [(os.urandom(40), ("10.0.0.9", 20000 + i)) for i in range(40)]
    poll_all(r, 0.0)
    assert r.peers == {}
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    assert link.sent == []  # nobody to send to
    assert r.rx_counters().dropped >= 40
    assert len(r._pending) <= MAX_PENDING


def test_a_valid_frame_makes_a_peer_and_silence_expires_it():
    r, link, sink, clock = _router(peer_timeout_s=5.0)
    expired = []
    r.on_peer_expired.append(expired.append)
    link.inbox = [(_ping(), ("10.0.0.9", 30000))]
    poll_all(r, 0.0)
    (peer,) = r.peers.values()
    assert sink.got == [("PING", peer)]
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    assert [a for _, a in link.sent] == [("10.0.0.9", 30000)]
    clock.t += 4.0
    r.expire()
    assert len(r.peers) == 1  # not yet
    link.inbox = [(_ping(), ("10.0.0.9", 30000))]  # it speaks again: the clock restarts
    poll_all(r, 1.0)
    clock.t += 4.0
    r.expire()
    assert len(r.peers) == 1
    clock.t += 1.5
    poll_all(r, 2.0)  # poll looks for silent peers about once a second
    assert r.peers == {} and expired == [peer] and r.stats.expired == 1
    frames = r.rx_counters().frames
    assert frames == 2  # an expired peer's counters stay in the totals


def test_configured_destinations_never_expire():
    r, _link, _, clock = _router(OutLink(), peer_timeout_s=2.0)
    clock.t += 3600
    r.expire()
    assert [p.address for p in r.peers.values()] == [("127.0.0.1", 14550)]


def test_our_own_looped_back_frames_make_nobody_a_peer():
    r, link, sink, _ = _router()
    own = Encoder(1, 1).encode(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    link.inbox = [(own, ("10.0.0.1", 5000))]
    poll_all(r, 0.0)
    assert r.peers == {} and sink.got == []


class SlowClock(FakeClock):
    """Every look at the clock costs 0.1 ms of "work"."""

    def __call__(self) -> float:
        self.t += 1e-4
        return self.t


def test_one_poll_takes_only_its_input_budget_and_the_rest_waits():
    clock = SlowClock()
    link = FakeLink()
    r = Router([link], sysid=1, clock=clock, input_budget_s=1e-3)
    sink = Sink()
    r.services.append(sink)
    link.inbox = [(_ping(), ("10.0.0.9", 30000)) for _ in range(1000)]
    n = r.poll(0.0)
    waiting = len(link.inbox) + len(r._backlog)  # in the "socket", or read and not reached
    assert 0 < n < 1000 and waiting == 1000 - n
    assert r.stats.budget_stops == 1
    total = n
    while link.inbox or r._backlog:
        total += r.poll(0.0)
    assert total == 1000  # nothing lost, only delayed


def _two_peers():
    r, link, _sink, _ = _router()
    link.inbox = [(_ping(), ("10.0.0.9", 30000)), (_ping(201), ("10.0.0.8", 30001))]
    poll_all(r, 0.0)
    assert len(r.peers) == 2
    return r, link


def test_a_batch_packs_each_clients_frames_into_one_datagram_with_the_same_bytes():
    from pymavlink.dialects.v20 import common

    r, link = _two_peers()
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))  # outside a batch: one each
    assert len(link.sent) == 2
    link.sent.clear()
    r.begin_batch()
    msgs = [M.MAVLink_attitude_message(k, 0.1 * k, 0, 0, 0, 0, 0) for k in range(5)]
    for m in msgs:
        r.send(m)
    assert link.sent == []  # held until the batch ends
    r.end_batch()
    assert sorted(a for _, a in link.sent) == [("10.0.0.8", 30001), ("10.0.0.9", 30000)]
    for data, _addr in link.sent:
        dec = common.MAVLink(None)
        got = dec.parse_buffer(data)
        assert [g.time_boot_ms for g in got] == [0, 1, 2, 3, 4]  # every frame, in order
        assert all(g.get_srcSystem() == 1 for g in got)
    assert r.stats.tx_packed == 8  # 4 frames joined the first, per client


def test_a_batch_never_makes_a_datagram_longer_than_batch_bytes():
    from autopilot.mavlink.router import BATCH_BYTES

    r, link = _two_peers()
    r.begin_batch()
    for k in range(200):
        r.send(M.MAVLink_attitude_message(k, 0, 0, 0, 0, 0, 0))
    r.end_batch()
    assert max(len(d) for d, _ in link.sent) <= BATCH_BYTES
    from pymavlink.dialects.v20 import common

    for addr in {a for _, a in link.sent}:
        dec = common.MAVLink(None)
        got = [m for d, a in link.sent if a == addr for m in dec.parse_buffer(d) or []]
        assert [m.time_boot_ms for m in got] == list(range(200))


def test_serial_links_are_never_batched():
    r, link = _two_peers()
    link.datagram = False  # a byte stream: batching would only delay it
    r.begin_batch()
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    assert len(link.sent) == 2
    r.end_batch()
    assert len(link.sent) == 2
