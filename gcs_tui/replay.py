"""Play a telemetry log (``.tlog``: 8-byte big-endian microsecond timestamp + MAVLink frame,
as trirotor-sitl ``--log``, QGroundControl and MAVProxy write them) into the store.

The messages reach the store at their recorded pace (or ``speed`` times faster) from a thread,
exactly as the live reader thread would deliver them, so every screen works on a past flight:
the F-Hybrid internals of a run can be examined after it. When the log ends the replay clock
stops, so ages and plots stay as they were at the last message.
"""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

from gcs_tui.mav import mavlink2
from gcs_tui.store import TelemetryStore

_TS = struct.Struct(">Q")
MAX_FRAME = 280  # MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature


class ReplayError(ValueError):
    """A log that cannot be replayed; the message names the file and the reason."""


def read_tlog(path: str | Path) -> list[tuple[float, object]]:
    """(timestamp [s since the epoch], message) for every frame of a ``.tlog``."""
    p = Path(path).expanduser()
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ReplayError(f"{p}: no such file") from None
    except OSError as exc:
        raise ReplayError(f"{p}: cannot read ({exc.strerror or exc})") from None
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    out: list[tuple[float, object]] = []
    i = 0
    while i + _TS.size < len(data):
        (us,) = _TS.unpack_from(data, i)
        i += _TS.size
        start = data[i]
        if start == 0xFD:  # MAVLink 2: length at byte 1, 12 bytes of framing, signature flag
            n = 12 + data[i + 1] + (13 if i + 2 < len(data) and data[i + 2] & 0x01 else 0)
        elif start == 0xFE:  # MAVLink 1
            n = 8 + data[i + 1]
        else:
            raise ReplayError(f"{p}: byte {i} is not the start of a MAVLink frame (not a .tlog?)")
        for msg in parser.parse_buffer(data[i : i + n]) or []:
            out.append((us / 1e6, msg))
        i += n
    if not out:
        raise ReplayError(f"{p}: no MAVLink messages in the file")
    return out


class TlogReplay:
    """Feeds ``messages`` into ``store`` from a thread, ``speed`` times the recorded pace."""

    def __init__(self, messages: list[tuple[float, object]], store: TelemetryStore,
                 speed: float = 1.0) -> None:  # fmt: skip
        if not (speed > 0 and speed <= 1000):
            raise ReplayError("replay speed must lie in (0, 1000]")
        self.messages = messages
        self.store = store
        self.speed = speed
        self._start_wall: float | None = None
        self._end_wall: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tlog-replay", daemon=True)
        self.done = threading.Event()

    @property
    def duration_s(self) -> float:
        return self.messages[-1][0] - self.messages[0][0]

    def clock(self) -> float:
        """The app's clock: wall time while playing, frozen at the last message after."""
        now = time.monotonic()
        if self._end_wall is not None:
            return min(now, self._end_wall)
        return now

    def start(self) -> None:
        self._start_wall = time.monotonic()
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        assert self._start_wall is not None
        t0 = self.messages[0][0]
        for ts, msg in self.messages:
            due = self._start_wall + (ts - t0) / self.speed
            delay = due - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            self.store.ingest(msg, max(due, self._start_wall))
        self._end_wall = self._start_wall + self.duration_s / self.speed
        self.store.log(6, f"replay finished ({self.duration_s:.1f} s of log)", self.clock())
        self.done.set()


def open_replay(path: str | Path, store: TelemetryStore, speed: float) -> TlogReplay:
    return TlogReplay(read_tlog(path), store, speed)
