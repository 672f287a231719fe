"""The thin edge between bytes and pymavlink dialect objects (MAVLink 2).

Everything else in :mod:`autopilot.mavlink` builds and reads pymavlink message objects through
this module's ``M`` (the ``development`` dialect: common + standard modes + AVAILABLE_MODES).
Encoding is per link (MAVLink sequence numbers and signing state belong to a link); decoding is
per peer, so a truncated datagram from one client can never corrupt another client's frames.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import development as M

from autopilot.mavlink.fastframe import layout_of

__all__ = ["Decoder", "Encoder", "M", "ProtocolVersionMessage", "RxCounters"]

MAV_COMP_ID_AUTOPILOT1 = 1
_HEADER_LEN_V1 = 6


@dataclass
class RxCounters:
    """What a decoder has seen: good frames and each kind of rejected input."""

    frames: int = 0
    bytes: int = 0
    bad_crc: int = 0  # CRC mismatch, bad length or unpack failure
    bad_prefix: int = 0  # bytes that are not a frame start
    bad_signature: int = 0
    truncated: int = 0  # a datagram ended inside a frame
    unknown: int = 0  # valid framing, message id not in the dialect

    @property
    def dropped(self) -> int:
        return self.bad_crc + self.bad_prefix + self.bad_signature + self.truncated + self.unknown


class Encoder:
    """Packs messages for one link as (sysid, compid), MAVLink 2, with that link's sequence."""

    def __init__(self, sysid: int, compid: int = MAV_COMP_ID_AUTOPILOT1) -> None:
        if not 1 <= sysid <= 255:
            raise ValueError(f"system id must be 1..255, got {sysid}")
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.frames = 0
        self.clamped_fields = 0
        """Float fields sent as +-inf because their value is beyond the float32 range."""
        self.fast_frames = 0
        """Frames framed by :mod:`autopilot.mavlink.fastframe` (the rest by pymavlink)."""

    def encode(self, msg: M.MAVLink_message) -> bytes:
        """Serialise ``msg`` (signed if signing is set up on this link) and advance the sequence.

        MAVLink floats are IEEE float32: a finite value beyond +-FLT_MAX (a diverging controller's
        thrust, say) goes out as +-inf, as a float32 cast would make it, and is counted in
        ``clamped_fields``; NaN stays NaN. struct would otherwise refuse the whole frame.

        Unsigned frames of dialect messages are framed by :mod:`~autopilot.mavlink.fastframe`
        (the same bytes as pymavlink's ``pack`` at 30-40 % of its cost); signed frames and other
        classes by pymavlink."""
        mav = self.mav
        if not mav.signing.sign_outgoing:
            lay = layout_of(msg, _clamp_float_fields)
            if lay is not None:
                try:
                    payload = lay.payload(msg)
                except OverflowError:
                    self.clamped_fields += _clamp_float_fields(msg)
                    payload = lay.payload(msg)
                seq = mav.seq
                buf = lay.frame(payload, seq, mav.srcSystem, mav.srcComponent)
                mav.seq = (seq + 1) & 0xFF
                self.frames += 1
                self.fast_frames += 1
                return buf
        try:
            buf = msg.pack(mav)
        except OverflowError:
            self.clamped_fields += _clamp_float_fields(msg)
            buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self.frames += 1
        return buf


FLT_MAX = 3.4028234663852886e38
"""Largest finite IEEE float32."""


def _f32(x: float) -> float:
    """``x`` as it survives a float32 field: beyond +-FLT_MAX it is +-inf (NaN, inf kept)."""
    if x > FLT_MAX or x < -FLT_MAX:
        return math.copysign(math.inf, x)
    return x


def _clamp_float_fields(msg: M.MAVLink_message) -> int:
    """Replace out-of-range values of ``msg``'s float fields (scalars and arrays) by +-inf in
    place; returns how many values changed."""
    n = 0
    for name, ftype in zip(msg.fieldnames, msg.fieldtypes, strict=True):
        if ftype != "float":
            continue
        v = getattr(msg, name)
        if isinstance(v, list | tuple):
            vals = [float(x) for x in v]
            new = [_f32(x) for x in vals]
            changed = sum(1 for a, b in zip(vals, new, strict=True) if a != b)
            if changed:
                setattr(msg, name, new)
                n += changed
        else:
            x = float(v)
            y = _f32(x)
            if y != x:
                setattr(msg, name, y)
                n += 1
    return n


class Decoder:
    """Turns received bytes into messages, counting and dropping what is malformed.

    ``datagram=True`` (UDP) treats the input as whole frames: bytes left over at the end are a
    truncated frame and are discarded so the next datagram starts clean. Serial input is a byte
    stream (``datagram=False``): partial frames wait for the rest.
    """

    def __init__(self, sysid: int = 1, compid: int = MAV_COMP_ID_AUTOPILOT1) -> None:
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.counters = RxCounters()

    def feed(self, data: bytes, datagram: bool = True) -> list[M.MAVLink_message]:
        """Parse ``data``; returns the good, known messages in order."""
        c = self.counters
        c.bytes += len(data)
        try:
            parsed = self.mav.parse_buffer(data) or []
        except Exception:
            parsed = []
            c.bad_crc += 1
            self._reset()
        out: list[M.MAVLink_message] = []
        for m in parsed:
            mid = m.get_msgId()
            if mid == M.MAVLINK_MSG_ID_BAD_DATA:
                reason = str(getattr(m, "reason", ""))
                if "prefix" in reason:
                    c.bad_prefix += 1
                elif "ignature" in reason:
                    c.bad_signature += 1
                else:
                    c.bad_crc += 1
            elif mid == M.MAVLINK_MSG_ID_UNKNOWN:
                c.unknown += 1
            else:
                c.frames += 1
                out.append(m)
        if datagram and self.mav.buf_len() > 0:
            c.truncated += 1
            self._reset()
        return out

    def _reset(self) -> None:
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = _HEADER_LEN_V1 + 2


MSG_ID_PROTOCOL_VERSION = 300
PROTOCOL_VERSION_CRC_EXTRA = 217  # from the standard.xml definition (checked by a test)


class ProtocolVersionMessage(M.MAVLink_message):
    """PROTOCOL_VERSION (300). pymavlink 2.4.50 ships the command (519) but not the message,
    so this one message is defined here with the same wire layout as ``standard.xml``."""

    id = MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = (
        "version",
        "min_version",
        "max_version",
        "spec_version_hash",
        "library_version_hash",
    )
    crc_extra = PROTOCOL_VERSION_CRC_EXTRA
    _packer = struct.Struct("<HHH8s8s")

    def __init__(
        self,
        version: int = 200,
        min_version: int = 100,
        max_version: int = 200,
        spec_version_hash: bytes = b"\0" * 8,
        library_version_hash: bytes = b"\0" * 8,
    ):
        M.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = list(self.fieldnames)
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = spec_version_hash
        self.library_version_hash = library_version_hash

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self._packer.pack(
            self.version,
            self.min_version,
            self.max_version,
            bytes(self.spec_version_hash)[:8],
            bytes(self.library_version_hash)[:8],
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)
