"""Peers and dispatch: every client is answered at its own address, on its own link.

The router owns the links, one :class:`Encoder` per link (sequence numbers and signing are per
link) and one :class:`Decoder` per source address. Received messages go to the services in
order; the first whose ``handle(msg, peer)`` returns True consumes it. Services reply with
``router.send(msg, peer)`` (one peer) or ``router.send(msg)`` (every peer).

Who is a peer (a telemetry destination):
- the configured destinations (``--out`` targets, a serial device): always;
- an address that sent a *valid* frame (well formed, for us or broadcast, and with signing:
  correctly signed with a fresh timestamp). Garbage, frames refused by signing and our own
  looped-back frames make nobody a peer; their decoder state is kept in a small bounded table
  (``MAX_PENDING``) that also expires.
- A peer that stays silent for ``peer_timeout_s`` of wall time expires (configured
  destinations never do); services that keep per-peer state hear of it through
  ``on_peer_expired``.

Input is bounded: one ``poll`` handles at most ``input_budget_s`` of wall time worth of
datagrams (read in small chunks), the rest waits in the socket for the next poll, so a flood
can delay its own messages but never the control tick.

Hook for the missions engineer: ``router.services.append(MissionService(...))``.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from autopilot.mavlink.codec import Decoder, Encoder, M, RxCounters
from autopilot.mavlink.link import Address, Link

MAV_TYPE_GCS = 6
STATUSTEXT_MAX = 50  # characters per STATUSTEXT chunk
BATCH_BYTES = 1400  # a batched datagram stays within a 1500-byte MTU with IP/UDP headers
PEER_TIMEOUT_S = 30.0  # wall seconds of silence after which a peer that is not configured expires
MAX_PENDING = 64  # decoders kept for addresses that never sent a valid frame
INPUT_BUDGET_S = 0.5e-3  # wall time one poll may spend on input
RECV_CHUNK = 16  # datagrams read between two looks at the budget
EXPIRE_EVERY_S = 1.0  # how often silent peers are looked for (wall time)


class Service(Protocol):
    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool: ...
    def tick(self, now_s: float) -> None: ...


@dataclass(eq=False)
class Peer:
    """One client at one address on one link."""

    link: Link
    address: Address
    decoder: Decoder
    sysid: int = 0  # learned from its frames; 0 until heard
    compid: int = 0
    last_heard_s: float = -math.inf  # simulated time of its last valid frame
    is_gcs: bool = False  # it sent a HEARTBEAT with MAV_TYPE_GCS
    heard: bool = False
    configured: bool = False  # an --out target or a serial device: never expires
    last_wall_s: float = -math.inf  # router clock of its last valid frame (for expiry)

    @property
    def key(self) -> str:
        return f"{self.link.name}@{self.address}"

    def __repr__(self) -> str:
        return f"Peer({self.key}, sys={self.sysid}, comp={self.compid})"


@dataclass
class RouterStats:
    mistargeted: int = 0  # messages for another system or component
    unhandled: int = 0  # well-formed messages no service wanted
    handler_errors: int = 0  # a service raised on a message (a bug: logged with traceback)
    tx_frames: int = 0
    tx_packed: int = 0  # frames that shared a datagram with the frame before (begin_batch)
    rx_by_link: dict[str, RxCounters] = field(default_factory=dict)
    expired: int = 0  # peers dropped after peer_timeout_s of silence
    pending_evicted: int = 0  # decoders of never-valid addresses dropped (table full or old)
    budget_stops: int = 0  # polls that left input in the sockets for the next poll


class RateLimiter:
    """A token bucket per key (a peer): ``rate_hz`` sustained, ``burst`` at once.

    ``clock()`` is wall time in seconds (injected; the router's clock). ``should_warn(key)`` is
    True at most once a second per key, for the STATUSTEXT that tells a peer it is limited.
    """

    def __init__(self, rate_hz: float, burst: float, clock: Callable[[], float]) -> None:
        if not (rate_hz > 0 and burst >= 1):
            raise ValueError(f"rate limit needs rate > 0 and burst >= 1, got {rate_hz}, {burst}")
        self.rate_hz = float(rate_hz)
        self.burst = float(burst)
        self.clock = clock
        self._buckets: dict[object, list[float]] = {}  # key -> [tokens, last time, last warning]

    def allow(self, key: object) -> bool:
        now = self.clock()
        b = self._buckets.get(key)
        if b is None:
            b = self._buckets[key] = [self.burst, now, -math.inf]
        b[0] = min(self.burst, b[0] + (now - b[1]) * self.rate_hz)
        b[1] = now
        if b[0] >= 1.0:
            b[0] -= 1.0
            return True
        return False

    def should_warn(self, key: object) -> bool:
        b = self._buckets.get(key)
        if b is None:
            return False
        now = self.clock()
        if now - b[2] >= 1.0:
            b[2] = now
            return True
        return False

    def forget(self, key: object) -> None:
        self._buckets.pop(key, None)


class Router:
    """Links + peers + services. ``poll(now_s)`` reads the links without blocking."""

    def __init__(
        self,
        links: list[Link],
        sysid: int,
        compid: int = 1,
        frame_hook: Callable[[bytes, bool, Link], None] | None = None,
        clock: Callable[[], float] = time.perf_counter,
        peer_timeout_s: float = PEER_TIMEOUT_S,
        input_budget_s: float = INPUT_BUDGET_S,
    ) -> None:
        """``frame_hook(raw, outgoing, link)`` sees every frame in and out, with the link it
        went over (the tlog writer keeps one file per link: each has its own sequence);
        ``clock()`` is wall time in seconds, for peer expiry, rate limits and the input budget
        (tests inject a fake one)."""
        if not peer_timeout_s > 0:
            raise ValueError(f"peer timeout must be positive, got {peer_timeout_s}")
        self.links = links
        self.sysid = sysid
        self.compid = compid
        self.clock = clock
        self.peer_timeout_s = float(peer_timeout_s)
        self.input_budget_s = float(input_budget_s)
        self.encoders = {id(lk): Encoder(sysid, compid) for lk in links}
        self.link_ids = {id(lk): i & 0xFF for i, lk in enumerate(links)}
        self.services: list[Service] = []
        self.peers: dict[tuple[int, Address], Peer] = {}
        self._pending: OrderedDict[tuple[int, Address], tuple[Decoder, float]] = OrderedDict()
        self._retired = RxCounters()  # counters of expired peers and evicted decoders
        self.stats = RouterStats()
        self.frame_hook = frame_hook
        self.last_gcs_heartbeat_s = -math.inf
        self.decoder_setup: Callable[[Decoder], None] | None = None
        # accept(msg, link) -> True / False / None (accepted, but the sender is no peer for it):
        # signing's verdict on a decoded frame
        self.accept: Callable[[M.MAVLink_message, Link], bool | None] | None = None
        self.on_peer_expired: list[Callable[[Peer], None]] = []
        self.on_error: Callable[[str], None] = lambda text: None
        self._next_expiry_s = -math.inf
        self._backlog: deque[tuple[Link, bytes, Address]] = deque()
        self._batch: dict[tuple[int, Address], tuple[Link, list[bytes]]] | None = None
        self._batch_targets: list[tuple[Link, Encoder, list]] | None = None
        for lk in links:
            for addr in lk.default_peers():
                p = self._new_peer(lk, addr, self._decoder())
                p.configured = True

    # -- peers ---------------------------------------------------------------------------------
    def _decoder(self) -> Decoder:
        dec = Decoder(self.sysid, self.compid)
        if self.decoder_setup is not None:
            self.decoder_setup(dec)
        return dec

    def _new_peer(self, link: Link, address: Address, dec: Decoder) -> Peer:
        p = Peer(link, address, dec)
        self.peers[(id(link), address)] = p
        return p

    def _decoder_for(self, link: Link, address: Address) -> tuple[Decoder, Peer | None]:
        key = (id(link), address)
        p = self.peers.get(key)
        if p is not None:
            return p.decoder, p
        entry = self._pending.get(key)
        if entry is None:
            if len(self._pending) >= MAX_PENDING:
                _, (old, _t) = self._pending.popitem(last=False)
                self._retire(old.counters)
                self.stats.pending_evicted += 1
            dec = self._decoder()
        else:
            dec = entry[0]
            self._pending.move_to_end(key)
        self._pending[key] = (dec, self.clock())
        return dec, None

    def _retire(self, c: RxCounters) -> None:
        for f in self._retired.__dataclass_fields__:
            setattr(self._retired, f, getattr(self._retired, f) + getattr(c, f))

    def peers_heard(self) -> list[Peer]:
        return [p for p in self.peers.values() if p.heard]

    def rx_counters(self) -> RxCounters:
        """Sum of every decoder's counters (peers, pending addresses and retired ones)."""
        total = RxCounters()
        decoders = [p.decoder for p in self.peers.values()]
        decoders += [d for d, _ in self._pending.values()]
        for c in [self._retired, *(d.counters for d in decoders)]:
            for f in total.__dataclass_fields__:
                setattr(total, f, getattr(total, f) + getattr(c, f))
        return total

    def expire(self) -> list[Peer]:
        """Drop peers silent for ``peer_timeout_s`` (configured ones stay) and old pending
        decoders; returns the expired peers (their services were told)."""
        now = self.clock()
        gone = [
            p
            for p in self.peers.values()
            if not p.configured and now - p.last_wall_s > self.peer_timeout_s
        ]
        for p in gone:
            del self.peers[(id(p.link), p.address)]
            self._retire(p.decoder.counters)
            self.stats.expired += 1
            for fn in self.on_peer_expired:
                fn(p)
        for key in [k for k, (_, t) in self._pending.items() if now - t > self.peer_timeout_s]:
            dec, _ = self._pending.pop(key)
            self._retire(dec.counters)
            self.stats.pending_evicted += 1
        return gone

    # -- receive -------------------------------------------------------------------------------
    def fileno_list(self) -> list[int]:
        return [lk.fileno() for lk in self.links]

    def poll(self, now_s: float) -> int:
        """Read what the links have, within the input budget, and dispatch it; returns the
        number of messages handled. The budget is looked at after every datagram (one can
        cost half a millisecond: decode, handler, replies); datagrams read but not reached
        wait in a small backlog, the rest in the sockets, for the next poll."""
        clock = self.clock
        t0 = clock()
        stop_at = t0 + self.input_budget_s
        n = 0
        backlog = self._backlog
        while backlog:
            lk, data, addr = backlog.popleft()
            n += self._receive(lk, data, addr, now_s)
            if clock() >= stop_at:
                self.stats.budget_stops += 1
                return n
        for lk in self.links:
            while True:
                batch = lk.recv(RECV_CHUNK)
                for i, (data, addr) in enumerate(batch):
                    n += self._receive(lk, data, addr, now_s)
                    if clock() >= stop_at:
                        backlog.extend((lk, d, a) for d, a in batch[i + 1 :])
                        self.stats.budget_stops += 1
                        return n
                if len(batch) < RECV_CHUNK:
                    break  # this link is drained
        if t0 >= self._next_expiry_s:
            self._next_expiry_s = t0 + EXPIRE_EVERY_S
            self.expire()
        return n

    def _receive(self, lk: Link, data: bytes, addr: Address, now_s: float) -> int:
        dec, peer = self._decoder_for(lk, addr)
        n = 0
        for msg in dec.feed(data, datagram=lk.datagram):
            verdict = True if self.accept is None else self.accept(msg, lk)
            if verdict is False:
                dec.counters.frames -= 1
                dec.counters.bad_signature += 1
                continue
            src_sys = msg.get_srcSystem()
            if src_sys == self.sysid and msg.get_srcComponent() == self.compid:
                continue  # our own frame looped back (a shared bus); never act on it
            if verdict is None and peer is None:
                self.stats.unhandled += 1  # e.g. an unsigned RADIO_STATUS: no peer, no reply
                continue
            if peer is None:
                key = (id(lk), addr)
                self._pending.pop(key, None)
                peer = self._new_peer(lk, addr, dec)
            if self.frame_hook is not None and msg.get_msgId() != M.MAVLINK_MSG_ID_SETUP_SIGNING:
                self.frame_hook(msg.get_msgbuf(), False, lk)  # a secret key never goes to a log
            self._dispatch(msg, peer, now_s)
            n += 1
        return n

    def _dispatch(self, msg: M.MAVLink_message, peer: Peer, now_s: float) -> None:
        peer.sysid, peer.compid = msg.get_srcSystem(), msg.get_srcComponent()
        peer.last_heard_s = now_s
        peer.last_wall_s = self.clock()
        peer.heard = True
        if msg.get_msgId() == M.MAVLINK_MSG_ID_HEARTBEAT and msg.type == MAV_TYPE_GCS:
            peer.is_gcs = True
            self.last_gcs_heartbeat_s = now_s
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts not in (0, self.sysid):
            self.stats.mistargeted += 1
            return
        tc = getattr(msg, "target_component", None)
        if tc is not None and tc not in (0, self.compid):
            self.stats.mistargeted += 1
            return
        for svc in self.services:
            try:
                if svc.handle(msg, peer):
                    return
            except Exception as exc:  # one bad message must not stop the vehicle
                self.stats.handler_errors += 1
                self.on_error(f"{type(svc).__name__} failed on {msg.get_type()}: {exc!r}")
                return
        self.stats.unhandled += 1

    # -- send ----------------------------------------------------------------------------------
    def send(self, msg: M.MAVLink_message, peer: Peer | None = None) -> None:
        """Send to one peer, or (None) to every peer on every link."""
        hook = self.frame_hook
        batch = self._batch
        if peer is not None:
            lk = peer.link
            buf = self.encoders[id(lk)].encode(msg)
            if batch is None or not lk.datagram:
                lk.send(buf, peer.address)
            else:
                self._queue(batch, lk, peer.address).append(buf)
            self.stats.tx_frames += 1
            if hook is not None:
                hook(buf, True, lk)
            return
        if batch is None:
            targets = self._targets()
        else:
            targets = self._batch_targets
            if targets is None:
                targets = self._batch_targets = self._targets(batch)
        for lk, enc, outs in targets:
            buf = enc.encode(msg)
            for out in outs:
                if type(out) is list:
                    out.append(buf)
                else:
                    lk.send(buf, out)
            self.stats.tx_frames += 1
            if hook is not None:
                hook(buf, True, lk)

    def _targets(self, batch: dict | None = None) -> list[tuple[Link, Encoder, list]]:
        """Per link with peers: its encoder and, per peer address, where a frame goes (the
        address itself, or the batch's frame list for it on a datagram link)."""
        by_link: dict[int, list[Address]] = {}
        for lid, a in self.peers:
            by_link.setdefault(lid, []).append(a)
        out = []
        for lk in self.links:
            addrs = by_link.get(id(lk))
            if not addrs:
                continue
            if batch is not None and lk.datagram:
                outs: list = [self._queue(batch, lk, a) for a in addrs]
            else:
                outs = list(addrs)
            out.append((lk, self.encoders[id(lk)], outs))
        return out

    @staticmethod
    def _queue(batch: dict, lk: Link, addr: Address) -> list[bytes]:
        key = (id(lk), addr)
        entry = batch.get(key)
        if entry is None:
            entry = batch[key] = (lk, [])
        return entry[1]

    def begin_batch(self) -> None:
        """From now until :meth:`end_batch`, frames for one address on a datagram link are
        packed into as few datagrams as fit ``BATCH_BYTES`` (frame boundaries kept, bytes and
        order unchanged), as PX4 packs a loop iteration's messages into its network buffer.
        Every MAVLink parser (pymavlink, MAVSDK, QGC) reads several frames from one datagram;
        the vehicle saves a system call per frame. Serial links are a byte stream already.
        The peers cannot change inside a batch (no input is read), so the broadcast targets
        are looked up once per batch."""
        if self._batch is None:
            self._batch = {}
            self._batch_targets = None

    def end_batch(self) -> None:
        """Send what the batch holds: per address, its frames in order, greedily packed into
        datagrams of at most ``BATCH_BYTES``."""
        batch, self._batch = self._batch, None
        self._batch_targets = None
        if not batch:
            return
        packed = 0
        for (_lid, addr), (lk, frames) in batch.items():
            if not frames:
                continue
            chunk: list[bytes] = []
            size = 0
            for f in frames:
                if chunk and size + len(f) > BATCH_BYTES:
                    lk.send(b"".join(chunk), addr)
                    chunk = []
                    size = 0
                elif chunk:
                    packed += 1
                chunk.append(f)
                size += len(f)
            lk.send(b"".join(chunk) if len(chunk) > 1 else chunk[0], addr)
        self.stats.tx_packed += packed

    def statustext(self, severity: int, text: str, peer: Peer | None = None) -> None:
        """STATUSTEXT, split into 50-character chunks sharing one id when it is longer."""
        raw = text.encode("ascii", "replace")
        if len(raw) <= STATUSTEXT_MAX:
            self.send(M.MAVLink_statustext_message(severity, raw, 0, 0), peer)
            return
        self._text_id = getattr(self, "_text_id", 0) % 65535 + 1
        chunks = [raw[i : i + STATUSTEXT_MAX] for i in range(0, len(raw), STATUSTEXT_MAX)]
        for seq, chunk in enumerate(chunks):
            self.send(M.MAVLink_statustext_message(severity, chunk, self._text_id, seq), peer)

    # -- services ------------------------------------------------------------------------------
    def tick(self, now_s: float) -> None:
        for svc in self.services:
            svc.tick(now_s)

    def close(self) -> None:
        for lk in self.links:
            lk.close()
