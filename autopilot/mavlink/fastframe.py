"""MAVLink 2 frames for unsigned links without pymavlink's per-frame overhead, bit-identical.

pymavlink's ``msg.pack(mav)`` builds a header object, three bytearrays and two CRC passes per
frame (11-25 us on this machine, the largest part of a telemetry frame's cost at simulated-time
rates, TEL_WALL_CAP = 0). For a
dialect message this module does the same work once per message *class* (the payload's
``struct.Struct`` in wire order, the message id bytes, the CRC_EXTRA byte) and per frame only:
struct-pack the fields, strip the payload's trailing zeros (MAVLink 2 truncation, at least one
byte kept), prepend the 10-byte header with the link's sequence, and the X.25 CRC
(CRC-16/MCRF4XX over header-after-magic + payload + CRC_EXTRA) from ``fastcrc``'s compiled
kernel, the one pymavlink itself uses, or a 256-entry table when that is not installed.

The layout of a class (of any pymavlink dialect module: ``development`` for most services,
``all`` for the mission protocol) is read from pymavlink's own class metadata
(``ordered_fieldnames``, ``array_lengths``, ``unpacker``, ``crc_extra``) and checked once
against ``msg.pack`` on the first message of that class; a class whose frame differs (another
pymavlink's code generator, a subclass with its own ``pack``) or that is not a dialect class
stays on pymavlink's path.
Signed frames always take pymavlink's path (:class:`autopilot.mavlink.codec.Encoder` decides).
"""

from __future__ import annotations

import copy
import struct
import sys
from collections.abc import Callable
from operator import attrgetter
from typing import Any

from pymavlink.dialects.v20 import development as M

__all__ = ["Layout", "crc_x25", "crc_x25_table", "layout_of"]

MAGIC_V2 = 0xFD
_HEAD = struct.Struct("<BBBBBB")  # len, incompat, compat, seq, sysid, compid (after the magic)


def _make_table() -> tuple[int, ...]:
    """CRC-16/MCRF4XX (reflected 0x1021 = 0x8408) for each byte value."""
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = (c >> 1) ^ 0x8408 if c & 1 else c >> 1
        table.append(c)
    return tuple(table)


_TABLE = _make_table()


def crc_x25_table(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's X.25 CRC of ``data`` continuing from ``crc``, byte by byte from a table."""
    t = _TABLE
    for b in data:
        crc = (crc >> 8) ^ t[(crc ^ b) & 0xFF]
    return crc


try:  # the compiled CRC pymavlink uses (a dependency of pymavlink >= 2.4.42)
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx

    crc_x25: Callable[[bytes, int], int] = _mcrf4xx
except ImportError:  # pragma: no cover - depends on the installed pymavlink
    crc_x25 = crc_x25_table


class Layout:
    """How one dialect message class goes on the wire (built once per class)."""

    __slots__ = ("crc_extra", "ident", "name", "pack", "values")

    def __init__(self, cls: type, values: Callable[[Any], Any]) -> None:
        self.name: str = cls.msgname
        self.pack: Callable[..., bytes] = cls.unpacker.pack
        self.values = values
        self.crc_extra = bytes((cls.crc_extra,))
        self.ident = (cls.id & 0xFFFFFF).to_bytes(3, "little")

    def payload(self, msg: Any) -> bytes:
        """The full payload in wire order (struct raises as pymavlink's pack would)."""
        return self.pack(*self.values(msg))

    def frame(self, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
        """An unsigned MAVLink 2 frame of ``payload`` with its trailing zeros stripped."""
        p = payload.rstrip(b"\0") or payload[:1]
        body = _HEAD.pack(len(p), 0, 0, seq, sysid, compid) + self.ident + p
        crc = crc_x25(self.crc_extra, crc_x25(body, 0xFFFF))
        return b"\xfd" + body + crc.to_bytes(2, "little")


_layouts: dict[type, Layout | None] = {}
_PROBE = M.MAVLink(None, srcSystem=1, srcComponent=1)


def _values_getter(cls: type, msg: Any) -> Callable[[Any], Any] | None:
    """The pack arguments of ``cls`` in wire order, as its generated ``pack`` passes them:
    scalars as they are, char arrays as one bytes value (``_<name>_raw`` where the class
    keeps the raw bytes), other arrays element by element."""
    names: list[str] = []
    arrays: list[tuple[int, int]] = []  # (position in names, length) of non-char arrays
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        if types[name] == "char":
            raw = f"_{name}_raw"
            names.append(raw if hasattr(msg, raw) else name)
        else:
            if n:
                arrays.append((len(names), n))
            names.append(name)
    if not names:
        return None
    get = attrgetter(*names)
    if not arrays:
        if len(names) == 1:
            return lambda m: (get(m),)
        return get
    if len(names) == 1:
        (_, n0) = arrays[0]
        return lambda m: [get(m)[i] for i in range(n0)]
    spans = tuple(reversed(arrays))

    def values(m: Any) -> list:
        vals = list(get(m))
        for pos, n in spans:
            a = vals[pos]
            vals[pos : pos + 1] = [a[i] for i in range(n)]  # IndexError if short, as pymavlink
        return vals

    return values


def _build(msg: Any) -> Layout | None:
    cls = type(msg)
    dialect = sys.modules.get(cls.__module__)
    known = getattr(dialect, "mavlink_map", None)
    if not isinstance(known, dict) or known.get(getattr(cls, "id", -1)) is not cls:
        return None  # not a generated dialect class (e.g. codec.ProtocolVersionMessage)
    values = _values_getter(cls, msg)
    return None if values is None else Layout(cls, values)


def layout_of(msg: Any, clamp: Callable[[Any], int] | None = None) -> Layout | None:
    """The fast layout of ``msg``'s class, or None to use pymavlink's ``pack``.

    The first message of each class is packed both ways (sequence 0, system 1, component 1)
    and the class is admitted only if the frames are equal. A first message that cannot be
    packed as it is (a float beyond the float32 range) is probed as a copy with ``clamp``
    applied (the Encoder's clamping), so the class is decided by its first message whatever
    its values; without ``clamp``, or when even that fails, nothing is decided and the next
    message of the class is tried."""
    cls = type(msg)
    try:
        return _layouts[cls]
    except KeyError:
        pass
    lay = _build(msg)
    if lay is not None:
        try:
            ours, theirs = _probe(lay, msg)
        except OverflowError:
            if clamp is None:
                return None
            probe = copy.copy(msg)
            clamp(probe)
            try:
                ours, theirs = _probe(lay, probe)
            except Exception:
                return None
        except Exception:
            return None
        if ours != theirs:
            lay = None
    _layouts[cls] = lay
    return lay


def _probe(lay: Layout, msg: Any) -> tuple[bytes, bytes]:
    """``msg`` framed by ``lay`` and by pymavlink, both at sequence 0 from (1, 1)."""
    _PROBE.seq = 0
    return lay.frame(lay.payload(msg), 0, 1, 1), msg.pack(_PROBE)
