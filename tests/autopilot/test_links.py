"""Links and the router over real sockets on 127.0.0.1 (ephemeral ports) and a pty pair."""

import os
import socket
import time

import pytest

from autopilot.link_spec import parse_serial, parse_udp
from autopilot.mavlink.codec import Decoder, Encoder, M
from autopilot.mavlink.link import LinkError, SerialLink, UdpListenLink, UdpOutLink
from autopilot.mavlink.router import Router


class Echo:
    """A service that answers every PING with a STATUSTEXT naming the peer."""

    def __init__(self, router):
        self.router = router

    def handle(self, msg, peer):
        if msg.get_type() == "PING":
            self.router.statustext(6, f"pong {peer.sysid}", peer)
            return True
        return False

    def tick(self, now_s):
        """Nothing to do on time for this test service."""


def _client(port=0):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.settimeout(1.0)
    return s


def _poll_until(router, cond, timeout=2.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        router.poll(0.0)
        if cond():
            return True
        time.sleep(0.002)
    return False


def _recv(sock):
    data, _ = sock.recvfrom(65535)
    return Decoder().feed(data)


def test_each_peer_is_answered_at_its_own_address_on_a_listen_link():
    probe = _client()
    port = probe.getsockname()[1]
    probe.close()
    link = UdpListenLink("127.0.0.1", port)
    r = Router([link], sysid=1)
    r.services.append(Echo(r))
    a, b = _client(), _client()
    try:
        a.sendto(Encoder(201).encode(M.MAVLink_ping_message(1, 1, 0, 0)), ("127.0.0.1", port))
        b.sendto(Encoder(202).encode(M.MAVLink_ping_message(1, 1, 0, 0)), ("127.0.0.1", port))
        assert _poll_until(r, lambda: len(r.peers) == 2)
        (ra,) = _recv(a)
        (rb,) = _recv(b)
        assert ra.text == "pong 201" and rb.text == "pong 202"
        r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))  # broadcast reaches both
        assert _recv(a)[0].get_type() == "HEARTBEAT" and _recv(b)[0].get_type() == "HEARTBEAT"
    finally:
        a.close()
        b.close()
        r.close()


def test_out_link_sends_first_and_mistargeted_messages_are_dropped():
    gcs = _client()
    link = UdpOutLink("127.0.0.1", gcs.getsockname()[1])
    r = Router([link], sysid=1)
    r.services.append(Echo(r))
    try:
        r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
        data, vehicle_addr = gcs.recvfrom(65535)
        assert Decoder().feed(data)[0].get_srcSystem() == 1
        # a ping for system 9 is not for us
        gcs.sendto(Encoder(255).encode(M.MAVLink_ping_message(1, 1, 9, 1)), vehicle_addr)
        gcs.sendto(b"\xfd\x09garbage-frame", vehicle_addr)
        assert _poll_until(r, lambda: r.stats.mistargeted == 1)
        assert r.rx_counters().dropped >= 1
        gcs.sendto(Encoder(255).encode(M.MAVLink_ping_message(1, 1, 0, 0)), vehicle_addr)
        assert _poll_until(r, lambda: r.rx_counters().frames == 2)
        assert Decoder().feed(gcs.recvfrom(65535)[0])[0].text == "pong 255"
    finally:
        gcs.close()
        r.close()


def test_out_link_to_a_port_nobody_listens_on_never_raises():
    link = UdpOutLink("127.0.0.1", 9)  # discard port, nothing there
    r = Router([link], sysid=1)
    for _ in range(20):
        r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
        assert r.poll(0.0) == 0  # ICMP port-unreachable comes back as ECONNREFUSED: swallowed
    assert r.stats.tx_frames == 20
    assert link.tx_errors < 20  # refusals are counted, the link keeps sending
    r.close()


def test_serial_link_over_a_pty_pair_streams_frames_both_ways():
    master, slave = os.openpty()
    link = SerialLink(os.ttyname(slave), 115200)
    r = Router([link], sysid=1)
    r.services.append(Echo(r))
    try:
        frame = Encoder(255).encode(M.MAVLink_ping_message(1, 1, 0, 0))
        os.write(master, frame[:7])  # a frame split across reads
        r.poll(0.0)
        os.write(master, frame[7:])
        assert _poll_until(r, lambda: r.rx_counters().frames == 1)
        time.sleep(0.05)
        got = Decoder().feed(os.read(master, 4096), datagram=False)
        assert got[0].text == "pong 255"
    finally:
        r.close()
        os.close(master)
        os.close(slave)


def test_link_specs_parse_and_bad_ones_say_why():
    assert parse_udp("udp:127.0.0.1:14550", "out").port == 14550
    assert parse_udp("0.0.0.0:14560", "listen").host == "0.0.0.0"
    assert parse_serial("/dev/ttyUSB0:921600").baud == 921600
    assert parse_serial("/dev/ttyACM0").baud == 57600
    for bad in ("udp:localhost", "udp:1.2.3.4:notaport", "udp:1.2.3.4:70000"):
        with pytest.raises(ValueError):
            parse_udp(bad, "out")
    with pytest.raises(LinkError, match="cannot open serial"):
        SerialLink("/dev/does-not-exist", 57600)


def test_listening_on_a_port_in_use_is_a_clear_error():
    busy = _client()
    try:
        with pytest.raises(LinkError, match="cannot listen"):
            UdpListenLink("127.0.0.1", busy.getsockname()[1])
    finally:
        busy.close()


def test_a_service_that_raises_is_contained_and_counted():
    from .conftest import FakeLink, poll_all

    class Broken:
        def handle(self, msg, peer):
            raise RuntimeError("bug")

        def tick(self, now_s):
            """Nothing to do on time."""

    link = FakeLink()
    r = Router([link], sysid=1)
    errors = []
    r.on_error = errors.append
    r.services.extend([Broken(), Echo(r)])
    link.inbox = [(Encoder(255).encode(M.MAVLink_ping_message(1, 1, 0, 0)), ("a", 1))] * 2
    poll_all(r, 0.0)
    assert r.stats.handler_errors == 2 and "Broken failed on PING" in errors[0]


def test_a_flood_is_read_in_bounded_slices():
    probe = _client()
    port = probe.getsockname()[1]
    probe.close()
    link = UdpListenLink("127.0.0.1", port)
    link.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    flood = _client()
    frame = Encoder(201).encode(M.MAVLink_ping_message(1, 1, 0, 0))
    try:
        for _ in range(600):
            flood.sendto(frame, ("127.0.0.1", port))
        time.sleep(0.05)
        sizes = []
        while (n := len(link.recv())) > 0:
            sizes.append(n)
        assert max(sizes) <= 256 and sum(sizes) == 600  # several polls, nothing lost
    finally:
        flood.close()
        link.close()
