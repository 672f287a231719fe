"""What a user writes to name a link: ``udp:HOST:PORT`` (out or listen) or ``DEVICE[:BAUD]``.

The configuration (``autopilot/config.py``) parses these; ``autopilot/mavlink/link.py`` opens
them. A description, not a transport: it knows no sockets and no MAVLink, so the configuration
needs nothing of the MAVLink edge (tests/test_architecture.py).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LinkSpec:
    """A parsed link description: ``udp:HOST:PORT`` (out/listen) or ``DEVICE[:BAUD]`` (serial)."""

    kind: str  # "out" | "listen" | "serial"
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind} udp:{self.host}:{self.port}"

    def shifted(self, offset: int) -> LinkSpec:
        """The same link with its port moved by ``offset`` (``--instance N`` uses 10 N)."""
        if self.kind == "serial" or offset == 0:
            return self
        return LinkSpec(self.kind, self.host, self.port + offset, self.device, self.baud)


def parse_udp(text: str, kind: str) -> LinkSpec:
    """Parse ``udp:HOST:PORT`` (the ``udp:`` prefix is optional); raises ValueError."""
    s = text.strip()
    for prefix in ("udp://", "udp:", "udpin:", "udpout:"):
        if s.startswith(prefix):
            s = s[len(prefix) :]
            break
    host, sep, port_s = s.rpartition(":")
    if not sep or not host:
        raise ValueError(f"expected udp:HOST:PORT, got {text!r}")
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"port in {text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} out of range 1..65535 in {text!r}")
    return LinkSpec(kind, host=host, port=port)


def parse_serial(text: str) -> LinkSpec:
    """Parse ``DEVICE[:BAUD]`` (``/dev/ttyUSB0:921600``); raises ValueError."""
    s = text.strip()
    if not s:
        raise ValueError("empty serial device")
    device, sep, baud_s = s.rpartition(":")
    if sep and baud_s.isdigit():
        baud = int(baud_s)
        if baud <= 0:
            raise ValueError(f"baud rate must be positive in {text!r}")
        return LinkSpec("serial", device=device, baud=baud)
    return LinkSpec("serial", device=s)
