"""The fast framing path (autopilot.mavlink.fastframe) against pymavlink's own ``pack``.

Every frame the Encoder puts on an unsigned link must be byte for byte what ``msg.pack(mav)``
gives with the same sequence, for every dialect message and any field values (extremes, NaN,
+-inf, -0.0, float32 overflow, trailing zeros in arrays and strings), and pymavlink must decode
it back to the values sent.
"""

from __future__ import annotations

import copy
import math
import struct

import numpy as np
import pytest

from autopilot.mavlink import fastframe
from autopilot.mavlink.codec import Encoder, M, ProtocolVersionMessage, _clamp_float_fields
from autopilot.mavlink.telemetry import TelemetryService

from .conftest import run

INT_RANGES = {
    "int8_t": (-(1 << 7), (1 << 7) - 1),
    "uint8_t": (0, (1 << 8) - 1),
    "int16_t": (-(1 << 15), (1 << 15) - 1),
    "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint32_t": (0, (1 << 32) - 1),
    "int64_t": (-(1 << 63), (1 << 63) - 1),
    "uint64_t": (0, (1 << 64) - 1),
    "uint8_t_mavlink_version": (0, 255),
}
FLT_MAX = 3.4028234663852886e38
SPECIAL_FLOATS = (
    0.0,
    -0.0,
    math.nan,
    math.inf,
    -math.inf,
    FLT_MAX,
    -FLT_MAX,
    1.4e-45,  # smallest float32 subnormal
    -1e-40,
    1e39,  # beyond float32: sent as +inf and counted
    -1e300,
    1.0,
)
SPECIAL_DOUBLES = (0.0, -0.0, math.nan, math.inf, -math.inf, 1.7976931348623157e308, 5e-324)
DIALECT = sorted(M.mavlink_map.values(), key=lambda c: c.id)


def _base(ftype: str) -> str:
    return ftype.split("[")[0]


def _scalar(rng: np.random.Generator, ftype: str, mode: str):
    t = _base(ftype)
    if t == "float":
        if mode == "zero":
            return 0.0
        if mode == "special":
            return SPECIAL_FLOATS[rng.integers(len(SPECIAL_FLOATS))]
        return float(rng.normal(0, 10.0 ** rng.integers(-3, 6)))
    if t == "double":
        if mode == "zero":
            return 0.0
        if mode == "special":
            return SPECIAL_DOUBLES[rng.integers(len(SPECIAL_DOUBLES))]
        return float(rng.normal(0, 1e6))
    lo, hi = INT_RANGES[t]
    if mode == "zero":
        return 0
    if mode == "special":
        return (lo, hi, 0, lo + 1, hi - 1)[rng.integers(5)]
    return int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if lo == 0 else np.int64))


def _value(rng: np.random.Generator, ftype: str, n: int, mode: str):
    """A value for one constructor argument: a scalar, a list of ``n`` or (char) bytes."""
    if _base(ftype) == "char":
        if mode == "zero":
            return b""
        k = int(rng.integers(0, n + 1))
        raw = bytes(rng.integers(1, 256, size=k, dtype=np.uint8))
        if mode == "special" and k:  # embedded and trailing NULs, exactly full strings
            raw = raw[: k // 2] + b"\0" * (k - k // 2)
        return raw
    if n:
        vals = [_scalar(rng, ftype, mode) for _ in range(n)]
        if mode != "zero" and rng.random() < 0.5:  # trailing zeros: truncated on the wire
            cut = int(rng.integers(0, n + 1))
            vals[cut:] = [_scalar(rng, ftype, "zero")] * (n - cut)
        return vals
    return _scalar(rng, ftype, mode)


def _message(cls, rng: np.random.Generator, mode: str):
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    args = [
        _value(rng, ftype, lengths[name], mode)
        for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True)
    ]
    return cls(*args)


def _reference(msg, mav) -> bytes:
    """pymavlink's frame of ``msg`` with ``mav``'s sequence, floats clamped as the Encoder
    has always clamped them (on a copy: the message under test stays as built)."""
    ref = copy.deepcopy(msg)
    try:
        return ref.pack(mav)
    except OverflowError:
        _clamp_float_fields(ref)
        return ref.pack(mav)


def _same(a, b) -> bool:
    """Field equality where NaN equals NaN and -0.0 differs from 0.0."""
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b and math.copysign(1, a) == math.copysign(1, b)
    return a == b


def _f32(x: float) -> float:
    if x > FLT_MAX or x < -FLT_MAX:
        return math.copysign(math.inf, x)
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _expected(msg, name: str, ftype: str):
    """What a receiver decodes for field ``name`` of ``msg``: float32-rounded floats, strings
    up to their first NUL."""
    if _base(ftype) == "char":
        return getattr(msg, name)
    v = getattr(msg, name)
    if _base(ftype) == "float":
        return [_f32(x) for x in v] if isinstance(v, list) else _f32(v)
    return v


@pytest.mark.parametrize("mode", ["random", "special", "zero"])
def test_every_dialect_message_frames_bit_identically_and_decodes_back(mode):
    _check_dialect(DIALECT, mode, reps=4)


def test_the_all_dialects_messages_too():
    """The mission service builds its messages from pymavlink's ``all`` dialect."""
    from pymavlink.dialects.v20 import all as everything

    classes = sorted(everything.mavlink_map.values(), key=lambda c: c.id)
    for mode in ("random", "special"):
        _check_dialect(classes, mode, reps=1, dialect=everything)


def _check_dialect(classes, mode: str, reps: int, dialect=M) -> None:
    """Encoder frames == pymavlink's ``pack`` frames for random messages of ``classes``, and
    ``dialect``'s parser decodes them back to the values sent."""
    # Only the dialect's own generated classes: another module may have registered a class of
    # its own in the dialect's map (gcs_tui.mav adds COMPONENT_METADATA to pymavlink's 'all'
    # when the whole suite is collected), and such a class rightly stays on pymavlink's path.
    classes = [c for c in classes if c.__module__ == dialect.__name__]
    rng = np.random.default_rng(13)
    enc = Encoder(42, 1)
    ref_mav = M.MAVLink(None, srcSystem=42, srcComponent=1)
    parser = dialect.MAVLink(None)
    checked = 0
    for rep in range(reps):
        for cls in classes:
            msg = _message(cls, rng, mode)
            ref_mav.seq = enc.mav.seq
            try:
                want = _reference(msg, ref_mav)
            except (struct.error, OverflowError, IndexError):
                with pytest.raises((struct.error, OverflowError, IndexError)):
                    enc.encode(msg)
                continue
            got = enc.encode(msg)
            assert got == want, f"{cls.msgname} (rep {rep}): {got.hex()} != {want.hex()}"
            (back,) = parser.parse_buffer(got)
            assert back.get_msgId() == cls.id and back.get_seq() == want[4]
            for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
                assert _same(getattr(back, name), _expected(msg, name, ftype)), (
                    f"{cls.msgname}.{name}: {getattr(back, name)!r} vs {getattr(msg, name)!r}"
                )
            checked += 1
    assert checked >= 0.75 * reps * len(classes)  # the fast path really ran on most classes
    assert enc.fast_frames == enc.frames == checked


def test_sequence_wraps_and_interleaves_with_pymavlinks_path_on_one_link():
    enc = Encoder(1)
    ref = M.MAVLink(None, srcSystem=1, srcComponent=1)
    att = M.MAVLink_attitude_message(7, 0.5, -0.25, 3.0, 0.0, 0.0, 0.0)
    pv = ProtocolVersionMessage()  # not a dialect class: pymavlink's path, same sequence
    for k in range(600):
        msg = pv if k % 7 == 0 else att
        ref.seq = k & 0xFF
        assert enc.encode(msg) == msg.pack(ref)
    assert enc.mav.seq == 600 & 0xFF and enc.frames == 600
    assert enc.fast_frames == 600 - len(range(0, 600, 7))


def test_clamped_floats_are_counted_on_the_fast_path():
    enc = Encoder(1)
    msg = M.MAVLink_attitude_target_message(5, 0, [1.0, 1e40, -1e300, 0.0], 1e52, -2e39, 0.5, 0.25)
    ref = M.MAVLink(None, srcSystem=1, srcComponent=1)
    want = _reference(msg, ref)
    assert enc.encode(msg) == want
    assert enc.clamped_fields == 4 and enc.fast_frames == 1


def test_signed_links_keep_pymavlinks_signing_path():
    key = bytes(range(32))
    enc = Encoder(1)
    enc.mav.signing.secret_key = key
    enc.mav.signing.sign_outgoing = True
    enc.mav.signing.link_id = 3
    enc.mav.signing.timestamp = 1000
    ref = M.MAVLink(None, srcSystem=1, srcComponent=1)
    ref.signing.secret_key = key
    ref.signing.sign_outgoing = True
    ref.signing.link_id = 3
    ref.signing.timestamp = 1000
    msg = M.MAVLink_attitude_message(7, 0.5, -0.25, 3.0, 0.0, 0.0, 0.0)
    got = enc.encode(msg)
    assert got == msg.pack(ref) and got[2] & 0x01  # MAVLINK_IFLAG_SIGNED
    assert enc.fast_frames == 0


def test_crc_table_matches_pymavlinks_reference_crc():
    from pymavlink.dialects.v20.development import _x25crc_slow

    rng = np.random.default_rng(1)
    for n in (0, 1, 9, 64, 280):
        data = bytes(rng.integers(0, 256, size=n, dtype=np.uint8))
        want = _x25crc_slow(data).crc
        assert fastframe.crc_x25_table(data) == want == fastframe.crc_x25(data, 0xFFFF)


def test_classes_that_are_not_dialect_classes_stay_on_pymavlink():
    class Custom(M.MAVLink_attitude_message):
        def pack(self, mav, force_mavlink1=False):
            return super().pack(mav, force_mavlink1)

    assert fastframe.layout_of(Custom(1, 0, 0, 0, 0, 0, 0)) is None
    assert fastframe.layout_of(ProtocolVersionMessage()) is None
    assert fastframe.layout_of(M.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0)) is not None


def test_every_telemetry_stream_is_fast_framed_as_pymavlink_frames_it(router, vehicle):
    tele = TelemetryService(router, vehicle, vehicle.store, _Commands())
    run(vehicle, 0.5)
    vehicle.arm()
    run(vehicle, 1.0)
    enc = Encoder(1)
    ref = M.MAVLink(None, srcSystem=1, srcComponent=1)
    types = set()
    for mid, build in tele.builders.items():
        for msg in build():
            ref.seq = enc.mav.seq
            assert enc.encode(msg) == _reference(msg, ref), msg.get_type()
            types.add(mid)
    streamed = {st.msg_id for st, _ in tele._active}
    assert streamed <= types | {300}
    # every dialect stream was fast-framed; only PROTOCOL_VERSION (our own class) was not
    assert enc.frames - enc.fast_frames == 1


class _Commands:
    def register(self, *args) -> None:
        """TelemetryService registers its commands; none are exercised here."""


def test_a_first_message_with_out_of_range_floats_admits_its_class():
    """The class is decided by its first message whatever its values: before, a first
    message beyond float32 decided nothing, so whether a later frame took the fast path
    depended on which test (or stream) had sent that class first in the process."""
    cls = M.MAVLink_attitude_target_message
    fastframe._layouts.pop(cls, None)
    enc = Encoder(1)
    msg = cls(5, 0, [1.0, 1e40, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5)
    want = _reference(msg, M.MAVLink(None, srcSystem=1, srcComponent=1))
    assert enc.encode(msg) == want
    assert enc.fast_frames == 1 and enc.clamped_fields == 1
    assert fastframe._layouts[cls] is not None
