"""A UDP proxy that drops, duplicates and reorders datagrams, for protocol tests over a bad link.

    client  <->  127.0.0.1:proxy.port  <->  vehicle (its ``--listen`` port)

Each datagram, in each direction, is independently dropped with probability ``drop``,
duplicated with ``duplicate``, and held back to be released after the next datagram (a
reorder) with ``reorder``. The decisions come from a seeded ``numpy.random.Generator``, so a
failing run can be replayed. Counters say what was done.
"""

from __future__ import annotations

import selectors
import socket
import threading
from dataclasses import dataclass

import numpy as np


@dataclass
class ProxyStats:
    forwarded: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


class LossyUdpProxy:
    def __init__(
        self,
        vehicle_port: int,
        *,
        drop: float = 0.3,
        duplicate: float = 0.3,
        reorder: float = 0.3,
        seed: int = 0,
    ) -> None:
        for name, p in (("drop", drop), ("duplicate", duplicate), ("reorder", reorder)):
            if not 0.0 <= p < 1.0:
                raise ValueError(f"{name} probability must be in [0, 1), got {p}")
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.p_drop, self.p_dup, self.p_reorder = drop, duplicate, reorder
        self.rng = np.random.default_rng(np.random.SeedSequence(seed))
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the client's side
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the vehicle's side
        self.back.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.client: tuple[str, int] | None = None
        self.stats = {"up": ProxyStats(), "down": ProxyStats()}
        self._held: dict[str, bytes | None] = {"up": None, "down": None}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)

    def __enter__(self) -> LossyUdpProxy:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.front.close()
        self.back.close()

    def _impair(self, direction: str, data: bytes, send) -> None:
        st = self.stats[direction]
        if self.rng.random() < self.p_drop:
            st.dropped += 1
            return
        copies = 2 if self.rng.random() < self.p_dup else 1
        st.duplicated += copies - 1
        if self._held[direction] is None and self.rng.random() < self.p_reorder:
            self._held[direction] = data  # goes out after the next datagram
            st.reordered += 1
            return
        for _ in range(copies):
            send(data)
            st.forwarded += 1
        held, self._held[direction] = self._held[direction], None
        if held is not None:
            send(held)
            st.forwarded += 1

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self.front, selectors.EVENT_READ, "up")
        sel.register(self.back, selectors.EVENT_READ, "down")
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.05):
                try:
                    data, addr = key.fileobj.recvfrom(65535)
                except OSError:
                    continue
                if key.data == "up":
                    self.client = addr
                    self._impair("up", data, lambda d: self.back.sendto(d, self.vehicle))
                elif self.client is not None:
                    client = self.client
                    self._impair("down", data, lambda d, c=client: self.front.sendto(d, c))
        sel.close()
