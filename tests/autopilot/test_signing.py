import hashlib
import time

import pytest

from autopilot.mavlink.codec import Decoder, M
from autopilot.mavlink.router import Router
from autopilot.mavlink.signing import SigningError, load_key, setup_signing

from .conftest import FakeLink

KEY = hashlib.sha256(b"correct horse").digest()


def _client(key: bytes | None, sysid: int = 255):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 7
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return mav


def _frame(mav):
    buf = M.MAVLink_ping_message(1, 1, 0, 0).pack(mav)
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


def _router():
    link = FakeLink()
    r = Router([link], sysid=1)
    setup_signing(r, KEY, lambda: int(time.time() * 1e6))
    sink = Sink()
    r.services.append(sink)
    return r, link, sink


def test_signed_frames_pass_unsigned_and_wrong_key_are_dropped():
    r, link, sink = _router()
    link.inbox = [(_frame(_client(KEY)), ("a", 1))]
    r.poll(0.0)
    assert sink.got == ["PING"]
    link.inbox = [
        (_frame(_client(None)), ("b", 2)),
        (_frame(_client(hashlib.sha256(b"wrong").digest())), ("c", 3)),
    ]
    r.poll(0.0)
    assert sink.got == ["PING"]
    assert r.rx_counters().bad_signature == 2


def test_everything_the_vehicle_sends_is_signed_and_verifiable():
    r, link, _ = _router()
    link.inbox = [(_frame(_client(KEY)), ("a", 1))]
    r.poll(0.0)
    r.send(M.MAVLink_heartbeat_message(15, 12, 0, 0, 3, 3))
    ((data, _),) = link.sent
    assert data[2] & 0x01  # MAVLINK_IFLAG_SIGNED
    verifier = Decoder()
    verifier.mav.signing.secret_key = KEY
    assert [m.get_type() for m in verifier.feed(data)] == ["HEARTBEAT"]
    wrong = Decoder()
    wrong.mav.signing.secret_key = b"\0" * 32
    assert wrong.feed(data) == [] and wrong.counters.bad_signature == 1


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
