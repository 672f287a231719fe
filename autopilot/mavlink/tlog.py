"""Telemetry log (``.tlog``): every frame in and out, as QGC and MAVProxy write them.

Each record is an 8-byte big-endian timestamp (microseconds since the Unix epoch) followed by
the raw MAVLink frame, which is exactly what pymavlink's ``mavlogdump.py`` reads.
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Callable
from pathlib import Path

_TS = struct.Struct(">Q")


class TlogWriter:
    """Appends frames to ``DIR/trirotor-YYYYmmdd-HHMMSS-<sysid>.tlog``.

    ``clock_us`` gives the timestamp of each record (injected by the scheduler, which is the
    only owner of time). Writes are buffered and flushed at most every ``flush_every`` records
    and at :meth:`close`.
    """

    def __init__(
        self,
        directory: Path,
        sysid: int,
        clock_us: Callable[[], int],
        flush_every: int = 2000,
    ) -> None:
        directory = Path(directory)
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create --log directory {directory}: {exc}") from None
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(clock_us() / 1e6))
        path = directory / f"trirotor-{stamp}-sys{sysid}.tlog"
        n = 1
        while path.exists():
            n += 1
            path = directory / f"trirotor-{stamp}-sys{sysid}-{n}.tlog"
        self.path = path
        self._f = open(path, "wb", buffering=1 << 16)
        self._clock_us = clock_us
        self._flush_every = flush_every
        self._pending = 0
        self.records = 0

    def write(self, frame: bytes, outgoing: bool = True) -> None:
        """Record one frame (direction is implied by its source system id)."""
        if self._f.closed:
            return
        self._f.write(_TS.pack(self._clock_us()) + bytes(frame))
        self.records += 1
        self._pending += 1
        if self._pending >= self._flush_every:
            self._f.flush()
            self._pending = 0

    def close(self) -> None:
        if self._f.closed:
            return
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
