"""Log download (MAVLink "Log protocol"): LOG_REQUEST_LIST -> LOG_ENTRY per file,
LOG_REQUEST_DATA -> LOG_DATA chunks of 90 bytes, LOG_ERASE, LOG_REQUEST_END.

Serves the ULog files of finished flights (``autopilot/flight_log.py``), oldest first, with
ids 0..n-1 as PX4 numbers them (MAVSDK's log_files, QGC's Log Download, MAVProxy's ``log``).
The flight being written is not listed until it is closed at disarm (its size is not final).

A transfer sends at most :data:`CHUNKS_PER_TICK` LOG_DATA per service tick (100 Hz): ~450 kB/s.
MAVSDK takes that in whole (a 365 KiB log in 1.0 s); MAVProxy, a Python client, loses part of
the first pass and asks again for what it missed, served in one round (below). Measured and
left: a fixed 20 per tick lost nothing to MAVProxy when idle but made MAVSDK take 2.3 s, and
halving a peer's rate on each re-request made MAVProxy slower (8 s against 5 s), because its
rounds kept halving it down to the floor (``benchmarks/bench_log_download.py``). A request
past the end of the file gets one LOG_DATA with count 0 (the end marker the protocol
defines), in its turn after the ranges asked for before it.

Each peer has its own transfer. Requests for the log being sent are served in the order they
came, each in full (up to :data:`MAX_RANGES` waiting; a range already waiting is not queued
twice): MAVProxy asks for up to 20 missing ranges in one go and waits for all of them, and
PX4's "a new request replaces the old one" served only the last of those, so its download of
a 374 kB log crawled at about one gap per 0.7 s retry round (16 s idle; one CI run gave up
after 120 s). A request starting at offset 0 for all of the file (a new download), or for
another log, replaces what was waiting. An expired peer's transfer is dropped.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router

CHUNK = 90  # LOG_DATA.data length
CHUNKS_PER_TICK = 50  # 50 x 90 B x 100 Hz = 450 kB/s per peer
ALL = 0xFFFFFFFF
MAX_RANGES = 64  # requested ranges waiting per peer; past that the oldest is dropped


@dataclass
class _Transfer:
    """The log being sent to one peer: the range in progress (``ofs`` .. ``end``) and the
    ranges waiting behind it. A range with ``ofs >= len(data)`` is the end marker."""

    log_id: int
    path: Path
    data: bytes
    ofs: int
    end: int
    waiting: deque[tuple[int, int]]

    def queue(self, ofs: int, end: int) -> None:
        serving = self.ofs < self.end
        if (serving and (ofs, end) == (self.ofs, self.end)) or (ofs, end) in self.waiting:
            return  # asked again while it is still waiting or being served
        if len(self.waiting) >= MAX_RANGES:
            self.waiting.popleft()
        self.waiting.append((ofs, end))


class LogFileService:
    """``files()`` gives the finished logs (oldest first); ``can_erase()`` says why erasing
    is refused now (None = allowed), e.g. while a flight log is being written."""

    def __init__(
        self,
        router: Router,
        files: Callable[[], list[Path]],
        can_erase: Callable[[], str | None] = lambda: None,
    ) -> None:
        self.router = router
        self.files = files
        self.can_erase = can_erase
        self._transfers: dict[Peer, _Transfer] = {}
        if hasattr(router, "on_peer_expired"):
            router.on_peer_expired.append(self._forget)
        self._listing: dict[Peer, list[tuple[int, int]]] = {}  # pending LOG_ENTRY (id, end)
        self.erased = 0

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_LOG_REQUEST_LIST:
            self._list(msg, peer)
        elif mid == M.MAVLINK_MSG_ID_LOG_REQUEST_DATA:
            self._request_data(msg, peer)
        elif mid == M.MAVLINK_MSG_ID_LOG_ERASE:
            self._erase(peer)
        elif mid == M.MAVLINK_MSG_ID_LOG_REQUEST_END:
            self._transfers.pop(peer, None)
        else:
            return False
        return True

    def _forget(self, peer: Peer) -> None:
        """An expired peer's transfer goes, and with it the log bytes it holds."""
        self._transfers.pop(peer, None)

    # -- listing -------------------------------------------------------------------------------
    def _entries(self) -> list[tuple[Path, int, int]]:
        out = []
        for p in self.files():
            try:
                st = p.stat()
            except OSError:
                continue  # erased under us: not listed
            out.append((p, st.st_size, int(st.st_mtime)))
        return out

    def _list(self, msg, peer: Peer) -> None:
        entries = self._entries()
        n = len(entries)
        if n == 0:
            # the protocol's "no logs": one LOG_ENTRY with num_logs 0
            self.router.send(M.MAVLink_log_entry_message(0, 0, 0, 0, 0), peer)
            return
        start = int(msg.start)
        end = min(int(msg.end), n - 1)
        for i in range(start, end + 1):
            _, size, mtime = entries[i]
            self.router.send(M.MAVLink_log_entry_message(i, n, n - 1, mtime, size), peer)

    # -- data ----------------------------------------------------------------------------------
    def _request_data(self, msg, peer: Peer) -> None:
        log_id = int(msg.id)
        entries = self._entries()
        if log_id >= len(entries):
            self.router.statustext(M.MAV_SEVERITY_WARNING, f"log {log_id} does not exist", peer)
            self.router.send(M.MAVLink_log_data_message(log_id, int(msg.ofs), 0, [0] * CHUNK), peer)
            return
        path = entries[log_id][0]
        ofs = int(msg.ofs)
        count = int(msg.count)
        cur = self._transfers.get(peer)
        if cur is not None and cur.path == path and not (ofs == 0 and count == ALL):
            end = len(cur.data) if count == ALL else min(len(cur.data), ofs + count)
            cur.queue(ofs, max(ofs, end))
            return
        try:
            data = path.read_bytes()
        except OSError as exc:
            self.router.statustext(M.MAV_SEVERITY_ERROR, f"log {log_id}: {exc}"[:100], peer)
            return
        end = len(data) if count == ALL else min(len(data), ofs + count)
        t = self._transfers[peer] = _Transfer(log_id, path, data, 0, 0, deque())
        t.queue(ofs, max(ofs, end))

    def tick(self, now_s: float) -> None:
        # a finished transfer keeps its bytes (re-requests of missed chunks are served from
        # memory) until LOG_REQUEST_END or a request for another log
        for peer, t in self._transfers.items():
            size = len(t.data)
            sent = 0
            while sent < CHUNKS_PER_TICK:
                if t.ofs >= t.end:  # this range is done: the next one waiting
                    if not t.waiting:
                        break
                    t.ofs, t.end = t.waiting.popleft()
                    if t.ofs >= size:  # past the end: one LOG_DATA with count 0
                        self.router.send(
                            M.MAVLink_log_data_message(t.log_id, t.ofs, 0, [0] * CHUNK), peer
                        )
                        t.end = t.ofs
                        sent += 1
                    continue
                n = min(CHUNK, t.end - t.ofs)
                chunk = t.data[t.ofs : t.ofs + n]
                if n < CHUNK:
                    chunk = chunk + bytes(CHUNK - n)
                self.router.send(M.MAVLink_log_data_message(t.log_id, t.ofs, n, chunk), peer)
                t.ofs += n
                sent += 1

    # -- erase ---------------------------------------------------------------------------------
    def _erase(self, peer: Peer) -> None:
        why = self.can_erase()
        if why is not None:
            self.router.statustext(M.MAV_SEVERITY_WARNING, f"logs not erased: {why}", peer)
            return
        self._transfers.clear()
        n = 0
        for p, _, _ in self._entries():
            try:
                os.remove(p)
                n += 1
            except OSError as exc:
                self.router.statustext(M.MAV_SEVERITY_ERROR, f"log erase: {exc}"[:100], peer)
        self.erased += n
        self.router.statustext(M.MAV_SEVERITY_INFO, f"{n} logs erased", peer)
