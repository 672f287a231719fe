import hashlib
import time

import pytest

from autopilot.mavlink.codec import Decoder, M
from autopilot.mavlink.router import Router
from autopilot.mavlink.signing import SigningError, load_key, setup_signing, signing_timestamp

from .conftest import FakeLink, poll_all

KEY = hashlib.sha256(b"correct horse").digest()


class Clock:
    """Unix time in microseconds, moved by the test."""

    def __init__(self) -> None:
        self.us = int(time.time() * 1e6)

    def __call__(self) -> int:
        return self.us


def _client(key: bytes | None, sysid: int = 255, link_id: int = 7, unix_s: float | None = None):
    """A pymavlink encoder with pymavlink's own signing (what QGC/MAVProxy clients run)."""
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        t = time.time() if unix_s is None else unix_s
        mav.signing.timestamp = int((t - 1420070400) * 1e5)
    return mav


def _frame(mav, msg=None):
    buf = (msg or M.MAVLink_ping_message(1, 1, 0, 0)).pack(mav)
    mav.seq = (mav.seq + 1) & 0xFF
    return buf


class Sink:
    def __init__(self):
        self.got = []

    def handle(self, msg, peer):
        self.got.append(msg.get_type())
        return True

    def tick(self, now_s):
        """Nothing to do on time for this test service."""


def _router(clock=None, datagram=True):
    link = FakeLink()
    link.datagram = datagram
    r = Router([link], sysid=1)
    signing = setup_signing(r, KEY, clock or Clock())
    sink = Sink()
    r.services.extend([signing, sink])
    return r, link, sink, signing


def _feed(r, link, frame, addr):
    link.inbox = [(frame, addr)]
    poll_all(r, 0.0)


def test_signed_frames_pass_unsigned_and_wrong_key_are_dropped():
    r, link, sink, _ = _router()
    _feed(r, link, _frame(_client(KEY)), ("a", 1))
    assert sink.got == ["PING"]
    link.inbox = [
        (_frame(_client(None)), ("b", 2)),
        (_frame(_client(hashlib.sha256(b"wrong").digest())), ("c", 3)),
    ]
    poll_all(r, 0.0)
    assert sink.got == ["PING"]
    assert r.rx_counters().bad_signature == 2


def test_a_captured_frame_replayed_from_another_address_is_refused():
    # defect 9a: timestamps were kept per source address, so the same signed PARAM_SET sent
    # again from another UDP port was a "new stream" and accepted.
    r, link, sink, signing = _router()
    frame = _frame(_client(KEY), M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 3.0, 9))
    _feed(r, link, frame, ("10.0.0.5", 40000))
    _feed(r, link, frame, ("10.0.0.5", 40001))  # the attacker's port
    _feed(r, link, frame, ("10.0.0.5", 40000))  # or the same one
    assert sink.got == ["PARAM_SET"]
    assert signing.stats.replayed == 2
    assert len(r.peers) == 1  # the replaying address never became a peer


def test_a_new_stream_must_be_fresh_against_now_not_against_the_start():
    # defect 9b: the acceptance window for a new stream was measured from the vehicle's start
    clock = Clock()
    start_s = clock.us / 1e6
    r, link, sink, signing = _router(clock)
    clock.us += 30_000_000  # the vehicle has run for 30 s
    old = _frame(_client(KEY, sysid=200, unix_s=start_s - 45), M.MAVLink_ping_message(1, 1, 0, 0))
    _feed(r, link, old, ("10.0.0.6", 1))  # stamped 75 s before now: stale
    assert sink.got == [] and signing.stats.stale == 1
    fresh = _frame(_client(KEY, sysid=201, unix_s=start_s - 20))  # 50 s before now
    _feed(r, link, fresh, ("10.0.0.6", 2))
    assert sink.got == ["PING"]


def test_a_forged_frame_never_advances_a_streams_timestamp():
    # defect 9c: one wrong-signature frame stamped 2^47 with the client's ids recorded that
    # timestamp for the stream before the signature was checked: the client was locked out.
    r, link, sink, signing = _router()
    client = _client(KEY)
    _feed(r, link, _frame(client), ("10.0.0.7", 5000))
    forger = _client(b"\x01" * 32)
    forger.signing.timestamp = 2**47
    _feed(r, link, _frame(forger), ("10.0.0.7", 5000))  # same address, same ids, link id 7
    assert signing.stats.bad_signature == 1
    for _ in range(3):
        _feed(r, link, _frame(client), ("10.0.0.7", 5000))
    assert sink.got == ["PING"] * 4
    assert max(signing.streams.values()) < 2**47


def test_unsigned_senders_are_never_peers_and_get_nothing():
    # defect 9d: unsigned senders became peers and received the whole telemetry
    r, link, sink, _ = _router()
    for port in range(10):
        _feed(
            r,
            link,
            _frame(_client(None), M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)),
            ("10.0.0.8", 6000 + port),
        )
    radio = M.MAVLink_radio_status_message(200, 190, 100, 90, 50, 0, 0)
    _feed(r, link, _frame(_client(None), radio), ("10.0.0.8", 7000))  # allowed, but no peer
    assert r.peers == {} and sink.got == []
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    assert link.sent == []


def test_a_serial_link_is_the_secure_channel_for_unsigned_frames_and_setup_signing(tmp_path):
    link = FakeLink()
    link.datagram = False
    r = Router([link], sysid=1)
    key_file = tmp_path / "key"
    signing = setup_signing(r, None, Clock(), key_path=key_file)
    sink = Sink()
    r.services.extend([signing, sink])
    new_key = hashlib.sha256(b"from mavproxy").digest()
    setup = M.MAVLink_setup_signing_message(1, 1, list(new_key), 0)
    link.inbox = [(_frame(_client(None), setup), "/dev/pty")]
    poll_all(r, 0.0)
    assert signing.key == new_key and load_key(key_file) == new_key
    assert key_file.stat().st_mode & 0o777 == 0o600
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    verifier = Decoder()
    verifier.mav.signing.secret_key = new_key
    assert [m.get_type() for m in verifier.feed(link.sent[-1][0], datagram=False)] == ["HEARTBEAT"]
    link.inbox = [(_frame(_client(None)), "/dev/pty")]  # unsigned on serial: accepted
    poll_all(r, 0.0)
    assert sink.got == ["PING"]


def test_setup_signing_over_udp_is_refused():
    r, link, _, signing = _router()
    setup = M.MAVLink_setup_signing_message(1, 1, [9] * 32, 0)
    _feed(r, link, _frame(_client(KEY), setup), ("10.0.0.9", 1))
    assert signing.key == KEY
    assert any(b"SETUP_SIGNING refused" in data for data, _ in link.sent)  # told, signed


def test_everything_the_vehicle_sends_is_signed_and_verifiable():
    r, link, _, _ = _router()
    _feed(r, link, _frame(_client(KEY)), ("a", 1))
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    ((data, _),) = link.sent
    assert data[2] & 0x01  # MAVLINK_IFLAG_SIGNED
    verifier = Decoder()
    verifier.mav.signing.secret_key = KEY
    assert [m.get_type() for m in verifier.feed(data)] == ["HEARTBEAT"]
    wrong = Decoder()
    wrong.mav.signing.secret_key = b"\0" * 32
    assert wrong.feed(data) == [] and wrong.counters.bad_signature == 1


def test_outgoing_timestamps_follow_the_clock_so_late_clients_accept_them():
    clock = Clock()
    r, link, _, signing = _router(clock)
    _feed(r, link, _frame(_client(KEY)), ("a", 1))
    clock.us += 3600 * 1_000_000  # an hour later a client connects, its clock is now
    signing.tick(0.0)
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    late = Decoder()
    late.mav.signing.secret_key = KEY
    late.mav.signing.timestamp = signing_timestamp(clock.us)
    assert [m.get_type() for m in late.feed(link.sent[-1][0])] == ["HEARTBEAT"]


def test_key_files(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hexf = tmp_path / "hex.key"
    hexf.write_text(KEY.hex() + "\n")
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse\n")
    assert load_key(raw) == load_key(hexf) == load_key(phrase) == KEY
    (tmp_path / "empty.key").write_text("  \n")
    with pytest.raises(SigningError, match="empty"):
        load_key(tmp_path / "empty.key")
    with pytest.raises(SigningError, match="cannot read"):
        load_key(tmp_path / "missing.key")


def test_the_vehicle_timestamp_survives_a_restart_with_the_clock_set_back(tmp_path):
    """Spec: a system without a reliable clock keeps its timestamp across restarts. A frame
    captured while the first run was up is refused after a restart whose clock is 10 minutes
    behind; a frame newer than the saved time still passes."""
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY)
    clock = Clock()
    _r, _link, _sink, signing = _router_with_key_file(clock, key_file)
    captured = _frame(_client(KEY, unix_s=clock.us / 1e6))
    clock.us += 5 * 60 * 1_000_000  # five minutes of flight: the tick saves once a minute
    for _ in range(5):
        signing.tick(0.0)
    signing.close()
    saved = int((tmp_path / "key.timestamp").read_text())
    assert saved >= signing_timestamp(clock.us)

    back = Clock()
    back.us = clock.us - 10 * 60 * 1_000_000  # rebooted with a clock 10 min behind
    r2, link2, sink2, signing2 = _router_with_key_file(back, key_file)
    assert signing2.now() >= saved
    _feed(r2, link2, captured, ("a", 1))
    assert sink2.got == []
    assert signing2.stats.stale == 1
    _feed(r2, link2, _frame(_client(KEY, unix_s=clock.us / 1e6 + 1)), ("a", 1))
    assert sink2.got == ["PING"]


def test_a_corrupt_timestamp_file_is_reported_and_ignored(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY)
    (tmp_path / "key.timestamp").write_text("not a number\n")
    logged = []
    link = FakeLink()
    r = Router([link], sysid=1)
    clock = Clock()
    signing = setup_signing(r, KEY, clock, key_file, log=logged.append)
    assert signing.now() == signing_timestamp(clock.us)
    assert any("corrupt" in line for line in logged)
    signing.close()
    assert int((tmp_path / "key.timestamp").read_text()) == signing_timestamp(clock.us)


def _router_with_key_file(clock, key_file):
    link = FakeLink()
    r = Router([link], sysid=1)
    signing = setup_signing(r, KEY, clock, key_file)
    sink = Sink()
    r.services.extend([signing, sink])
    return r, link, sink, signing
