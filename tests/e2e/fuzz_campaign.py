"""Drive a running trirotor-sitl with the seeded fuzzer and check it stays well.

``campaign(sitl, seed, n)`` sends ``n`` fuzzed datagrams (``mavfuzz.datagrams``) to the
vehicle's --listen port from one socket, in batches; after each batch a PING from the same
socket must be answered (the vehicle handled the batch and still answers: an event, so a loaded
machine only makes it slower). Meanwhile a listener on the vehicle's --out port counts
HEARTBEATs; the vehicle's simulated time is read with TIMESYNC at the start and the end.
Returns the figures; the caller asserts.
"""

from __future__ import annotations

import contextlib
import itertools
import socket
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as C

from .mavfuzz import datagrams

BATCH = 500  # datagrams between two PINGs: ~0.4 MiB of socket memory, inside the vehicle's 1 MiB
HEARTBEAT_ID = 0


@dataclass
class CampaignResult:
    sent: int = 0
    batches: int = 0
    unanswered_pings: int = 0  # PINGs resent because no reply came within 2 s
    heartbeats: int = 0
    sim_s: float = 0.0  # simulated time from the first to the last TIMESYNC
    wall_s: float = 0.0
    max_heartbeat_gap_wall_s: float = 0.0
    alive: bool = True
    gaps: list[float] = field(default_factory=list)


class _HeartbeatCounter(threading.Thread):
    """Counts the vehicle's HEARTBEATs on a UDP port (header bytes only: cheap at any rate)."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with contextlib.suppress(OSError):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.2)
        self.stamps: list[float] = []
        self.counting = False
        self.stop = False

    def run(self) -> None:
        while not self.stop:
            try:
                data = self.sock.recv(65535)
            except (TimeoutError, OSError):
                continue
            if self.counting and _is_vehicle_heartbeat(data):
                self.stamps.append(time.monotonic())

    def close(self) -> None:
        self.stop = True
        self.join(2)
        self.sock.close()


def _is_vehicle_heartbeat(data: bytes) -> bool:
    if len(data) >= 10 and data[0] == 0xFD:
        return data[5] == 1 and data[6] == 1 and data[7:10] == b"\0\0\0"
    if len(data) >= 6 and data[0] == 0xFE:
        return data[3] == 1 and data[4] == 1 and data[5] == HEARTBEAT_ID
    return False


class _Control:
    """The campaign's own socket: fuzz goes out of it, PINGs and TIMESYNCs check the vehicle."""

    def __init__(self, port: int) -> None:
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        with contextlib.suppress(OSError):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.settimeout(0.1)
        self.mav = C.MAVLink(None, srcSystem=250, srcComponent=190)
        self.rx = C.MAVLink(None)
        self.rx.robust_parsing = True
        self.seq = 0

    def send(self, data: bytes) -> None:
        with contextlib.suppress(OSError):
            self.sock.sendto(data, self.addr)

    def _wait(self, pred, msg_id: int, timeout: float):
        """The first reply of ``msg_id`` satisfying ``pred``; the vehicle's answers to the
        fuzz (parameter lists, ACKs, telemetry) are skipped by their header, unparsed."""
        want = msg_id.to_bytes(3, "little")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data = self.sock.recv(65535)
            except (TimeoutError, OSError):
                continue
            if want not in data:
                continue
            try:
                msgs = self.rx.parse_buffer(data) or []
            except Exception:
                msgs = []
            for m in msgs:
                if pred(m):
                    return m
        return None

    def ping(self, tries: int = 5) -> int:
        """PING until answered; returns how many tries went unanswered (``tries`` = dead)."""
        self.seq += 1
        seq = self.seq
        for k in range(tries):
            self.send(self.mav.ping_encode(12345, seq, 0, 0).pack(self.mav))
            m = self._wait(lambda m, s=seq: m.get_type() == "PING" and m.seq == s, 4, 2.0)
            if m is not None:
                return k
        return tries

    def sim_time_s(self) -> float:
        for _ in range(5):
            self.send(self.mav.timesync_encode(0, 424242).pack(self.mav))
            m = self._wait(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == 424242, 111, 2.0)
            if m is not None:
                return m.tc1 / 1e9
        raise TimeoutError("no TIMESYNC answer")

    def close(self) -> None:
        self.sock.close()


def campaign(sitl, seed: int, n: int, batch: int = BATCH) -> CampaignResult:
    res = CampaignResult()
    counter = _HeartbeatCounter(sitl.gcs_port)
    counter.start()
    ctl = _Control(sitl.listen_port)
    try:
        if ctl.ping() >= 5:
            raise TimeoutError("the vehicle does not answer before the campaign")
        t_sim0 = ctl.sim_time_s()
        counter.counting = True
        w0 = time.monotonic()
        pending = 0
        for d in datagrams(seed, n):
            ctl.send(d)
            res.sent += 1
            pending += 1
            if pending >= batch:
                pending = 0
                res.batches += 1
                missed = ctl.ping()
                res.unanswered_pings += missed
                if missed >= 5 or sitl.proc.poll() is not None:
                    res.alive = False
                    break
        if res.alive:
            res.unanswered_pings += ctl.ping()
            t_sim1 = ctl.sim_time_s()
            res.sim_s = t_sim1 - t_sim0
        counter.counting = False
        res.wall_s = time.monotonic() - w0
        st = counter.stamps
        res.heartbeats = len(st)
        res.gaps = [b - a for a, b in itertools.pairwise(st)]
        res.max_heartbeat_gap_wall_s = max(res.gaps, default=0.0)
        res.alive = res.alive and sitl.proc.poll() is None
    finally:
        ctl.close()
        counter.close()
    return res
