import math
import struct
from pathlib import Path

import pytest

from autopilot.mavlink.codec import (
    PROTOCOL_VERSION_CRC_EXTRA,
    Decoder,
    Encoder,
    M,
    ProtocolVersionMessage,
)

HB = M.MAVLink_heartbeat_message(15, 12, 1, 0, 3, 3)


def test_round_trip_is_mavlink2_with_our_identity():
    e = Encoder(7, 1)
    raw = e.encode(HB)
    assert raw[0] == 0xFD  # MAVLink 2 magic
    (m,) = Decoder().feed(raw)
    assert (m.get_srcSystem(), m.get_srcComponent(), m.type) == (7, 1, 15)


def test_sequence_numbers_advance_per_encoder_and_wrap():
    e = Encoder(1)
    seqs = [e.encode(HB)[4] for _ in range(258)]
    assert seqs[:3] == [0, 1, 2] and seqs[256] == 0 and seqs[257] == 1


def test_truncated_datagram_is_counted_and_does_not_poison_the_next():
    e, d = Encoder(1), Decoder()
    raw = e.encode(HB)
    assert d.feed(raw[:-4]) == []
    assert d.counters.truncated == 1
    assert len(d.feed(raw)) == 1  # the next datagram parses cleanly


def test_stream_mode_keeps_partial_frames_for_serial():
    e, d = Encoder(1), Decoder()
    raw = e.encode(HB) + e.encode(HB)
    assert d.feed(raw[:10], datagram=False) == []
    assert len(d.feed(raw[10:], datagram=False)) == 2
    assert d.counters.truncated == 0


def test_bad_crc_garbage_and_unknown_ids_are_counted_and_dropped():
    e, d = Encoder(1), Decoder()
    raw = bytearray(e.encode(M.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0)))
    raw[-3] ^= 0xFF  # payload byte: CRC no longer matches
    assert d.feed(bytes(raw)) == []
    assert d.counters.bad_crc == 1
    assert d.feed(b"\x00\x01garbage") == []
    assert d.counters.bad_prefix >= 1
    unknown = bytearray(e.encode(HB))
    unknown[7:10] = (60000).to_bytes(3, "little")  # message id nobody defines
    assert d.feed(bytes(unknown)) == []
    assert d.counters.unknown == 1
    assert d.counters.frames == 0
    assert len(d.feed(e.encode(HB))) == 1


def test_protocol_version_matches_the_standard_definition(tmp_path: Path):
    from pymavlink.generator import mavparse

    xml = tmp_path / "pv.xml"
    xml.write_text(
        '<?xml version="1.0"?><mavlink><version>3</version><messages>'
        '<message id="300" name="PROTOCOL_VERSION"><description>x</description>'
        '<field type="uint16_t" name="version">a</field>'
        '<field type="uint16_t" name="min_version">a</field>'
        '<field type="uint16_t" name="max_version">a</field>'
        '<field type="uint8_t[8]" name="spec_version_hash">a</field>'
        '<field type="uint8_t[8]" name="library_version_hash">a</field>'
        "</message></messages></mavlink>"
    )
    (msg,) = mavparse.MAVXML(str(xml), "2.0").message
    assert msg.crc_extra == PROTOCOL_VERSION_CRC_EXTRA
    raw = Encoder(1).encode(ProtocolVersionMessage(200, 100, 200))
    assert int.from_bytes(raw[7:10], "little") == 300
    payload = raw[10 : 10 + raw[1]]
    assert int.from_bytes(payload[0:2], "little") == 200
    assert int.from_bytes(payload[2:4], "little") == 100


def test_floats_beyond_float32_go_out_as_inf_and_are_counted():
    # A diverging controller's thrust (1e52 N) must not make struct refuse the whole frame:
    # MAVLink floats are float32, so the value is sent as a float32 cast makes it (+-inf).
    e = Encoder(1)
    msg = M.MAVLink_attitude_target_message(5, 0, [1.0, 1e40, -1e300, 0.0], 1e52, -2e39, 0.5, 0.25)
    (m,) = Decoder().feed(e.encode(msg))
    assert m.q[0] == 1.0 and m.q[1] == math.inf and m.q[2] == -math.inf and m.q[3] == 0.0
    assert m.body_roll_rate == math.inf and m.body_pitch_rate == -math.inf
    assert m.body_yaw_rate == 0.5 and m.thrust == 0.25 and m.time_boot_ms == 5
    assert e.clamped_fields == 4 and e.frames == 1


def test_nan_stays_nan_and_in_range_values_are_untouched():
    e = Encoder(1)
    big = 3.4e38  # still a finite float32
    msg = M.MAVLink_attitude_target_message(0, 0, [1.0, 0.0, 0.0, 0.0], math.nan, big, -big, 0.0)
    (m,) = Decoder().feed(e.encode(msg))
    assert math.isnan(m.body_roll_rate)
    assert math.isfinite(m.body_pitch_rate) and m.body_pitch_rate == pytest.approx(big, rel=1e-6)
    assert e.clamped_fields == 0


def test_an_overflow_in_an_integer_field_is_still_an_error():
    # Only float32 range is a wire-format fact; an integer out of range is a caller's bug.
    with pytest.raises(struct.error):
        Encoder(1).encode(M.MAVLink_heartbeat_message(15, 12, 1, 0, 3, 300))
