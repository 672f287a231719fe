"""Peers and dispatch: every client is answered at its own address, on its own link.

The router owns the links, one :class:`Encoder` per link (sequence numbers and signing are per
link) and one :class:`Decoder` per peer. Received messages go to the services in order; the
first whose ``handle(msg, peer)`` returns True consumes it. Services reply with
``router.send(msg, peer)`` (one peer) or ``router.send(msg)`` (every peer).

Hook for the missions engineer: ``router.services.append(MissionService(...))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from autopilot.mavlink.codec import Decoder, Encoder, M, RxCounters
from autopilot.mavlink.link import Address, Link

MAV_TYPE_GCS = 6
STATUSTEXT_MAX = 50  # characters per STATUSTEXT chunk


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
    last_heard_s: float = -math.inf
    is_gcs: bool = False  # it sent a HEARTBEAT with MAV_TYPE_GCS
    heard: bool = False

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
    rx_by_link: dict[str, RxCounters] = field(default_factory=dict)


class Router:
    """Links + peers + services. ``poll(now_s)`` reads every link once without blocking."""

    def __init__(
        self,
        links: list[Link],
        sysid: int,
        compid: int = 1,
        frame_hook: Callable[[bytes, bool, Link], None] | None = None,
    ) -> None:
        """``frame_hook(raw, outgoing, link)`` sees every frame in and out, with the link it
        went over (the tlog writer keeps one file per link: each has its own sequence)."""
        self.links = links
        self.sysid = sysid
        self.compid = compid
        self.encoders = {id(lk): Encoder(sysid, compid) for lk in links}
        self.services: list[Service] = []
        self.peers: dict[tuple[int, Address], Peer] = {}
        self.stats = RouterStats()
        self.frame_hook = frame_hook
        self.last_gcs_heartbeat_s = -math.inf
        self.decoder_setup: Callable[[Decoder], None] | None = None  # signing installs itself
        self.on_error: Callable[[str], None] = lambda text: None
        for lk in links:
            for addr in lk.default_peers():
                self._peer(lk, addr)

    # -- peers ---------------------------------------------------------------------------------
    def _peer(self, link: Link, address: Address) -> Peer:
        key = (id(link), address)
        p = self.peers.get(key)
        if p is None:
            dec = Decoder(self.sysid, self.compid)
            if self.decoder_setup is not None:
                self.decoder_setup(dec)
            p = Peer(link, address, dec)
            self.peers[key] = p
        return p

    def peers_heard(self) -> list[Peer]:
        return [p for p in self.peers.values() if p.heard]

    def rx_counters(self) -> RxCounters:
        """Sum of every peer's decoder counters."""
        total = RxCounters()
        for p in self.peers.values():
            c = p.decoder.counters
            for f in total.__dataclass_fields__:
                setattr(total, f, getattr(total, f) + getattr(c, f))
        return total

    # -- receive -------------------------------------------------------------------------------
    def fileno_list(self) -> list[int]:
        return [lk.fileno() for lk in self.links]

    def poll(self, now_s: float) -> int:
        """Read what every link has, dispatch it; returns the number of messages handled."""
        n = 0
        for lk in self.links:
            for data, addr in lk.recv():
                peer = self._peer(lk, addr)
                msgs = peer.decoder.feed(data, datagram=lk.datagram)
                for msg in msgs:
                    if self.frame_hook is not None:
                        self.frame_hook(msg.get_msgbuf(), False, lk)
                    self._dispatch(msg, peer, now_s)
                    n += 1
        return n

    def _dispatch(self, msg: M.MAVLink_message, peer: Peer, now_s: float) -> None:
        src_sys = msg.get_srcSystem()
        if src_sys == self.sysid and msg.get_srcComponent() == self.compid:
            return  # our own frame looped back (a shared bus); never act on it
        peer.sysid, peer.compid = src_sys, msg.get_srcComponent()
        peer.last_heard_s = now_s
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
        if peer is not None:
            buf = self.encoders[id(peer.link)].encode(msg)
            peer.link.send(buf, peer.address)
            self.stats.tx_frames += 1
            if hook is not None:
                hook(buf, True, peer.link)
            return
        for lk in self.links:
            addrs = [a for (lid, a) in self.peers if lid == id(lk)]
            if not addrs:
                continue
            buf = self.encoders[id(lk)].encode(msg)
            for a in addrs:
                lk.send(buf, a)
            self.stats.tx_frames += 1
            if hook is not None:
                hook(buf, True, lk)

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
