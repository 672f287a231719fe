"""Shared fixtures: a recording router (no sockets), peers, a vehicle on a noise-free sim."""

from __future__ import annotations

import weakref

import pytest

from autopilot.mavlink.codec import Decoder, Encoder, M
from autopilot.mavlink.router import Peer, Router


class FakeLink:
    name = "fake"
    datagram = True

    def __init__(self) -> None:
        self.sent: list[tuple[bytes, object]] = []
        self.inbox: list[tuple[bytes, object]] = []

    def fileno(self) -> int:
        return -1

    def recv(self, limit: int = 1 << 30):
        out, self.inbox = self.inbox[:limit], self.inbox[limit:]
        return out

    def send(self, data: bytes, address) -> bool:
        self.sent.append((data, address))
        return True

    def default_peers(self):
        return []

    def close(self) -> None:
        """Nothing to release: the fake link holds no socket."""


def poll_all(router, now_s: float = 0.0) -> int:
    """Poll until the router's fake links and backlog are empty. One poll handles only its
    input budget (0.5 ms of wall time), which a loaded machine spends on one datagram."""
    n = router.poll(now_s)
    while router._backlog or any(getattr(lk, "inbox", None) for lk in router.links):
        n += router.poll(now_s)
    return n


class RecordingRouter(Router):
    """A router whose sends are recorded as (message, peer) instead of hitting a socket."""

    def __init__(self, sysid: int = 1) -> None:
        super().__init__([], sysid)
        self.out: list[tuple[M.MAVLink_message, Peer | None]] = []

    def send(self, msg, peer=None) -> None:
        # round-trip through the wire format so tests see what a client would decode
        raw = Encoder(self.sysid).encode(msg)
        if msg.get_msgId() == 300:
            self.out.append((msg, peer))
            return
        decoded = Decoder().feed(raw)
        assert len(decoded) == 1, f"{msg.get_type()} did not survive encoding"
        self.out.append((decoded[0], peer))

    def sent(self, mtype: str) -> list:
        return [m for m, _ in self.out if m.get_type() == mtype]

    def clear(self) -> None:
        self.out.clear()


def make_peer(sysid: int = 255, compid: int = 190, address=("127.0.0.1", 40000)) -> Peer:
    p = Peer(FakeLink(), address, Decoder())
    p.sysid, p.compid, p.heard = sysid, compid, True
    return p


def client_msg(msg, sysid: int = 255, compid: int = 190):
    """``msg`` as the vehicle would receive it from a client (encoded, then decoded)."""
    raw = Encoder(sysid, compid).encode(msg)
    (out,) = Decoder().feed(raw)
    return out


@pytest.fixture
def router() -> RecordingRouter:
    return RecordingRouter()


@pytest.fixture
def peer() -> Peer:
    return make_peer()


#: The headless flight of every vehicle built here (run() and sim_of() look it up).
_FLIGHTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def fly(
    preset: str = "realistic",
    seed: int = 0,
    noise: bool = False,
    store=None,
    overrides=None,
    events: list | None = None,
):
    """A vehicle on its simulation, through the SITL bridge, on the runtime's schedule
    (``autopilot.loop.HeadlessFlight``); ``events`` collects its (severity, text) messages."""
    from autopilot.sim_io import headless_flight

    events = events if events is not None else []

    def notify(severity, text):
        events.append((severity, text))

    flight = headless_flight(
        preset, seed=seed, noise=noise, store=store, overrides=overrides, notify=notify
    )
    v = flight.vehicle
    v.events = events
    _FLIGHTS[v] = flight
    return flight


@pytest.fixture
def vehicle():
    return fly().vehicle


def sim_of(vehicle):
    """The simulation a vehicle built by :func:`fly` flies (the tests' view of the truth)."""
    return _FLIGHTS[vehicle].bridge.sim


def run(vehicle, seconds: float, inputs=None, until=None) -> bool:
    """Advance ``vehicle`` by ``seconds`` of simulated time on the runtime's schedule;
    ``inputs(t)`` runs before each control sample."""
    return _FLIGHTS[vehicle].run(seconds, inputs, until)
