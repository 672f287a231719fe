"""Telemetry log (``.tlog``): every frame in and out, as QGC and MAVProxy write them.

Each record is an 8-byte big-endian timestamp (microseconds since the Unix epoch) followed by
the raw MAVLink frame, which is exactly what pymavlink's ``mavlogdump.py`` reads.

One file per link (:class:`TlogSet`): each link numbers its frames with its own sequence
counter (MAVLink sequences are per link), so a file holds exactly what a ground station on
that link sent and received, and ``mavloss.py`` on it counts real loss only. The first link's
file has the plain name; the others add the link's number and name.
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
        suffix: str = "",
    ) -> None:
        directory = Path(directory)
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create --log directory {directory}: {exc}") from None
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(clock_us() / 1e6))
        base = f"trirotor-{stamp}-sys{sysid}{suffix}"
        path = directory / f"{base}.tlog"
        n = 1
        while path.exists():
            n += 1
            path = directory / f"{base}-{n}.tlog"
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


class TlogSet:
    """One :class:`TlogWriter` per link; ``write(frame, outgoing, link)`` is the router's
    frame hook."""

    def __init__(self, directory: Path, sysid: int, clock_us: Callable[[], int], links) -> None:
        self.writers: dict[int, TlogWriter] = {}
        try:
            for i, lk in enumerate(links):
                suffix = "" if i == 0 else f"-link{i + 1}-" + _safe(lk.name)
                self.writers[id(lk)] = TlogWriter(directory, sysid, clock_us, suffix=suffix)
        except OSError:
            self.close()
            raise

    @property
    def paths(self) -> list[Path]:
        return [w.path for w in self.writers.values()]

    def write(self, frame: bytes, outgoing: bool, link) -> None:
        w = self.writers.get(id(link))
        if w is not None:
            w.write(frame, outgoing)

    def close(self) -> None:
        for w in self.writers.values():
            w.close()


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in ".-" else "_" for c in name)
