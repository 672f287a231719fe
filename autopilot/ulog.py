"""ULog writer: the PX4 flight-log format, as pyulog, Flight Review and PlotJuggler read it.

File layout (PX4 ``docs/en/dev_log/ulog_file_format.md``): a 16-byte header (magic
``ULog\\x01\\x12\\x35``, version 1, start timestamp in microseconds), a FLAG_BITS message, then
definitions (FORMAT 'F', INFORMATION 'I', PARAMETER 'P', ADD_LOGGED_MSG 'A') and, after them,
DATA 'D' and LOGGING 'L' messages. Every message is ``uint16 size, uint8 type, payload``
(little-endian, no padding); every topic's first field is ``uint64_t timestamp``.

This module knows the format only: no vehicle, no clock, no MAVLink. Records are packed into an
in-memory buffer; full buffers go to a writer thread, so the control loop never waits on the
disk (``benchmarks/bench_ulog.py`` prints the cost per logged sample).
"""

from __future__ import annotations

import queue
import struct
import threading
from collections.abc import Sequence
from pathlib import Path

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1

_TYPES = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "char": "c",
}
_HDR = struct.Struct("<HB")
FLUSH_BYTES = 1 << 16  # hand a buffer to the writer thread once it holds this much


class UlogError(ValueError):
    """A topic definition or a record does not fit the format; the message says why."""


class Topic:
    """One logged topic: name, fields ``(type, name)`` (arrays as ``"float[4]"``) and its
    message id. ``timestamp`` (uint64_t, us) is always the first field."""

    __slots__ = ("fields", "header", "msg_id", "name", "packer", "size")

    def __init__(self, name: str, fields: Sequence[tuple[str, str]], msg_id: int) -> None:
        if not name or not name.replace("_", "").isalnum():
            raise UlogError(f"topic name {name!r}: letters, digits and '_' only")
        self.name = name
        self.fields = (("uint64_t", "timestamp"), *tuple(fields))
        self.msg_id = msg_id
        fmt = "<"
        for typ, fname in self.fields:
            base, n = _array(typ)
            if base not in _TYPES:
                raise UlogError(f"topic {name}: unknown type {typ!r} of {fname}")
            fmt += f"{n}{_TYPES[base]}" if n > 1 or "[" in typ else _TYPES[base]
        self.packer = struct.Struct(fmt)
        self.size = self.packer.size
        # DATA message header + msg_id: constant per topic
        self.header = _HDR.pack(self.size + 2, 0x44) + struct.pack("<H", msg_id)

    def format_line(self) -> bytes:
        return (self.name + ":" + "".join(f"{t} {n};" for t, n in self.fields)).encode()


def _array(typ: str) -> tuple[str, int]:
    if "[" in typ:
        base, _, rest = typ.partition("[")
        return base, int(rest.rstrip("]"))
    return typ, 1


class UlogWriter:
    """Writes one ULog file. ``start_us`` is the header timestamp (the time base of every
    record: microseconds since the vehicle booted, simulated time).

    Call :meth:`add_info`, :meth:`add_parameter` and :meth:`add_topic` first, then
    :meth:`write` and :meth:`log` as often as needed, then :meth:`close`. Definitions after the
    first data record are refused (the format puts them before the data section)."""

    def __init__(self, path: Path, start_us: int) -> None:
        self.path = Path(path)
        self._f = open(self.path, "wb")  # the writer thread owns it until close
        self._buf = bytearray()
        self._q: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._error: OSError | None = None
        self._thread = threading.Thread(target=self._drain, name="ulog-writer", daemon=True)
        self._thread.start()
        self._topics: dict[str, Topic] = {}
        self._data_started = False
        self._adds: list[bytes] = []
        self.bytes_written = 0
        self.closed = False
        self._buf += MAGIC + bytes([VERSION]) + struct.pack("<Q", int(start_us))
        # FLAG_BITS: no compat/incompat flags, no appended data
        self._msg(b"B", bytes(16) + bytes(24))

    # -- definitions ---------------------------------------------------------------------------
    def add_info(self, key: str, value: str | int | float) -> None:
        """An INFORMATION message: ``sys_name``, ``ver_sw`` ... (char[], int32_t or float)."""
        self._definition()
        if isinstance(value, str):
            raw = value.encode()
            k = f"char[{len(raw)}] {key}"
        elif isinstance(value, int):
            raw = struct.pack("<i", value)
            k = f"int32_t {key}"
        else:
            raw = struct.pack("<f", value)
            k = f"float {key}"
        kb = k.encode()
        self._msg(b"I", bytes([len(kb)]) + kb + raw)

    def add_parameter(self, name: str, value: float) -> None:
        """A PARAMETER message (every parameter of ours is a float, as on the wire). After
        the first data record it records a change in flight (pyulog: changed_parameters)."""
        kb = f"float {name}".encode()
        self._msg(b"P", bytes([len(kb)]) + kb + struct.pack("<f", float(value)))

    def add_topic(self, name: str, fields: Sequence[tuple[str, str]]) -> Topic:
        """FORMAT + ADD_LOGGED_MSG for a topic (multi id 0); returns it for :meth:`write`."""
        self._definition()
        if name in self._topics:
            raise UlogError(f"topic {name} defined twice")
        t = Topic(name, fields, len(self._topics))
        self._topics[name] = t
        self._msg(b"F", t.format_line())
        # ADD_LOGGED_MSG opens the data section (pyulog stops reading definitions at the
        # first one): they all go out together before the first record
        self._adds.append(struct.pack("<BH", 0, t.msg_id) + name.encode())
        return t

    def _definition(self) -> None:
        if self._data_started:
            raise UlogError("definitions must come before the first data record")

    def _start_data(self) -> None:
        self._data_started = True
        for a in self._adds:
            self._msg(b"A", a)
        self._adds = []

    # -- data ----------------------------------------------------------------------------------
    def write(self, topic: Topic, timestamp_us: int, *values) -> None:
        """One DATA record of ``topic``; ``values`` in field order (arrays flattened)."""
        if not self._data_started:
            self._start_data()
        buf = self._buf
        buf += topic.header
        buf += topic.packer.pack(timestamp_us, *values)
        if len(buf) >= FLUSH_BYTES:
            self._handoff()

    def log(self, level: int, timestamp_us: int, text: str) -> None:
        """A LOGGING message (level 0 EMERG .. 7 DEBUG, as MAV_SEVERITY), e.g. a STATUSTEXT."""
        if not self._data_started:
            self._start_data()
        raw = text.encode(errors="replace")[:1000]
        self._msg(b"L", struct.pack("<BQ", ord("0") + max(0, min(7, level)), timestamp_us) + raw)

    def _msg(self, typ: bytes, payload: bytes) -> None:
        if len(payload) > 0xFFFF:
            raise UlogError(f"ULog message of {len(payload)} bytes is too long")
        self._buf += _HDR.pack(len(payload), typ[0])
        self._buf += payload

    # -- the writer thread ---------------------------------------------------------------------
    def _handoff(self) -> None:
        self.bytes_written += len(self._buf)
        self._q.put(bytes(self._buf))
        self._buf.clear()

    def _drain(self) -> None:
        while True:
            chunk = self._q.get()
            if chunk is None:
                return
            if self._error is not None:
                continue
            try:
                self._f.write(chunk)
            except OSError as exc:  # disk full ...: keep flying, report at close
                self._error = exc

    def close(self) -> int:
        """Write what is buffered, close the file; returns its size in bytes. Raises the first
        write error (after closing) so the caller can tell the user."""
        if self.closed:
            return self.bytes_written
        self.closed = True
        if not self._data_started:
            self._start_data()
        if self._buf:
            self._handoff()
        self._q.put(None)
        self._thread.join()
        try:
            self._f.flush()
        except OSError as exc:
            self._error = self._error or exc
        self._f.close()
        if self._error is not None:
            raise self._error
        return self.bytes_written
