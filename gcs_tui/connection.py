"""Connection strings: parse them, check them and open the pymavlink link with clear errors.

Accepted forms (the same spelling as MAVProxy and pymavlink):

- ``udpin:HOST:PORT``  listen; the vehicle sends first (default ``udpin:0.0.0.0:14550``)
- ``udpout:HOST:PORT`` send first; we send heartbeats to the vehicle's listening port
- ``udp:HOST:PORT``    a synonym of ``udpin`` (MAVProxy's meaning)
- ``serial:DEVICE[:BAUD]`` or a bare device path ``/dev/ttyUSB0[:BAUD]`` (default 57600 baud)
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from gcs_tui.mav import DIALECT

DEFAULT_CONNECTION = "udpin:0.0.0.0:14550"
DEFAULT_BAUD = 57600
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER, as QGC uses


class ConnectionStringError(ValueError):
    """A connection string that cannot be understood; the message says what is accepted."""


class LinkOpenError(OSError):
    """The link could not be opened (port in use, no such device, permission denied)."""


@dataclass(frozen=True)
class ConnectionSpec:
    """A parsed connection string. ``kind`` is ``udpin``, ``udpout`` or ``serial``."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    def url(self) -> str:
        """The pymavlink device string for this connection."""
        if self.kind == "serial":
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


_USAGE = (
    "expected udpin:HOST:PORT, udpout:HOST:PORT, serial:DEVICE[:BAUD] or /dev/DEVICE[:BAUD] "
    f"(default {DEFAULT_CONNECTION})"
)


def _port(text: str, whole: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise ConnectionStringError(f"{whole!r}: port {text!r} is not a number; {_USAGE}") from None
    if not 1 <= port <= 65535:
        raise ConnectionStringError(f"{whole!r}: port {port} is outside 1-65535")
    return port


def _baud(text: str, whole: str) -> int:
    try:
        baud = int(text)
    except ValueError:
        raise ConnectionStringError(f"{whole!r}: baud rate {text!r} is not a number") from None
    if not 300 <= baud <= 12_000_000:
        raise ConnectionStringError(f"{whole!r}: baud rate {baud} is implausible")
    return baud


def parse_connection(text: str) -> ConnectionSpec:
    """Parse a connection string; raise ConnectionStringError with the accepted forms."""
    s = text.strip()
    if not s:
        raise ConnectionStringError(f"empty connection string; {_USAGE}")
    scheme, _, rest = s.partition(":")
    scheme = scheme.lower()
    if scheme in ("udpin", "udpout", "udp"):
        host, sep, port = rest.rpartition(":")
        if not sep or not host:
            raise ConnectionStringError(f"{text!r}: missing HOST:PORT; {_USAGE}")
        try:
            socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
        except socket.gaierror:
            raise ConnectionStringError(f"{text!r}: unknown host {host!r}") from None
        kind = "udpout" if scheme == "udpout" else "udpin"
        return ConnectionSpec(kind, host=host, port=_port(port, text))
    if scheme == "serial" or s.startswith("/") or s.upper().startswith("COM"):
        body = rest if scheme == "serial" else s
        if not body:
            raise ConnectionStringError(f"{text!r}: missing serial device; {_USAGE}")
        device, sep, baud = body.rpartition(":")
        if sep and baud.isdigit():
            return ConnectionSpec("serial", device=device, baud=_baud(baud, text))
        return ConnectionSpec("serial", device=body)
    raise ConnectionStringError(f"unknown connection string {text!r}; {_USAGE}")


def check_udp_port_free(host: str, port: int) -> None:
    """Raise LinkOpenError if HOST:PORT is already bound.

    pymavlink binds ``udpin`` with SO_REUSEADDR, so on Linux a second listener would silently
    share the port with the first and see only some of the packets. A plain bind without
    SO_REUSEADDR tells the two cases apart.
    """
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((host, port))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise LinkOpenError(
                errno.EADDRINUSE,
                f"UDP port {host}:{port} is already in use (another ground station or "
                "emulator listens there); close it or pick another port",
            ) from None
        if exc.errno == errno.EADDRNOTAVAIL:
            raise LinkOpenError(exc.errno, f"{host} is not an address of this machine") from None
        raise LinkOpenError(exc.errno, f"cannot bind {host}:{port}: {exc.strerror}") from None
    finally:
        probe.close()


def open_link(spec: ConnectionSpec) -> Any:
    """Open the pymavlink connection for ``spec`` (a ``mavutil.mavfile``), or LinkOpenError."""
    if spec.kind == "udpin":
        check_udp_port_free(spec.host, spec.port)
    try:
        return mavutil.mavlink_connection(
            spec.url(),
            baud=spec.baud,
            source_system=GCS_SYSTEM_ID,
            source_component=GCS_COMPONENT_ID,
            autoreconnect=False,
            dialect=DIALECT,
        )
    except OSError as exc:
        raise LinkOpenError(exc.errno or errno.EIO, f"cannot open {spec}: {exc}") from None
    except Exception as exc:  # pyserial raises SerialException (an OSError subclass or not)
        raise LinkOpenError(errno.EIO, f"cannot open {spec}: {exc}") from None
