"""Shared fixtures: a recording router (no sockets), peers, a vehicle on a noise-free sim."""

from __future__ import annotations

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


@pytest.fixture
def vehicle():
    from autopilot.geo import DEFAULT_HOME, Home
    from autopilot.parameters import ParamStore
    from autopilot.vehicle import Vehicle
    from simulator import Simulation, load_params

    sim = Simulation(load_params("realistic"), seed=0, noise=False)
    events: list[tuple[int, str]] = []
    v = Vehicle(sim, ParamStore(), Home(*DEFAULT_HOME), notify=lambda s, t: events.append((s, t)))
    v.events = events
    return v


def run(vehicle, seconds: float, inputs=None) -> None:
    """Advance ``vehicle`` by ``seconds`` of simulated time the way the scheduler does
    (control every Ts, slow logic every 50 ms); ``inputs(t)`` runs before each control tick."""
    ts = vehicle.ts_s
    n = round(seconds / ts)
    k0 = getattr(vehicle, "_next_k", 0)
    slow_every = round(0.05 / ts)
    for k in range(k0, k0 + n):
        t = k * ts
        if inputs is not None:
            inputs(t)
        vehicle.control_step(t)
        if k % slow_every == 0:
            vehicle.slow_step(t)
    vehicle._next_k = k0 + n
