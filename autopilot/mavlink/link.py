"""Transports: UDP out (send first), UDP listen (client sends first) and serial.

A link moves bytes only; it knows nothing of MAVLink. ``recv()`` never blocks, returns
``(data, address)`` pairs and swallows the transient socket errors a UDP link sees when nobody
listens at the other end (ICMP port unreachable comes back as ConnectionRefusedError).
"""

from __future__ import annotations

import errno
import socket
from typing import Protocol

from autopilot.link_spec import LinkSpec

Address = tuple[str, int] | str  # (host, port) for UDP, the device path for serial

_MAX_DATAGRAM = 65535
_MAX_RECV_PER_POLL = 256  # bounds one poll so a flood cannot stall the control loop
_SOCKET_BUFFER = 1 << 20  # bytes each way: a client's burst (a mission upload) is not dropped


class LinkError(RuntimeError):
    """A link could not be opened (bad address, port in use, missing device)."""


class Link(Protocol):
    name: str
    datagram: bool

    def fileno(self) -> int: ...
    def recv(self, limit: int = ...) -> list[tuple[bytes, Address]]: ...
    def send(self, data: bytes, address: Address) -> bool: ...
    def default_peers(self) -> list[Address]: ...
    def close(self) -> None: ...


class _UdpLink:
    datagram = True

    def __init__(self, name: str, sock: socket.socket) -> None:
        self.name = name
        self.sock = sock
        self.sock.setblocking(False)
        self.tx_errors = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def recv(self, limit: int = _MAX_RECV_PER_POLL) -> list[tuple[bytes, Address]]:
        """Up to ``limit`` datagrams that are waiting (none: an empty list)."""
        out: list[tuple[bytes, Address]] = []
        recvfrom = self.sock.recvfrom
        for _ in range(limit):
            try:
                data, addr = recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue  # ICMP from a port nobody listens on; the next datagram may be real
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.ECONNREFUSED):
                    break
                raise
            out.append((data, (addr[0], addr[1])))
        return out

    def send(self, data: bytes, address: Address) -> bool:
        try:
            self.sock.sendto(data, address)  # type: ignore[arg-type]
            return True
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            self.tx_errors += 1
            return False
        except OSError:
            self.tx_errors += 1  # network unreachable etc.: count, never stall the loop
            return False

    def close(self) -> None:
        self.sock.close()


class UdpOutLink(_UdpLink):
    """Sends to a fixed ``HOST:PORT`` from an ephemeral port; whoever answers is a peer too."""

    def __init__(self, host: str, port: int) -> None:
        try:
            target = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
        except OSError as exc:
            raise LinkError(f"cannot resolve --out udp:{host}:{port}: {exc}") from None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _SOCKET_BUFFER)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _SOCKET_BUFFER)
        try:
            sock.bind(("0.0.0.0", 0))
        except OSError as exc:
            sock.close()
            raise LinkError(f"cannot open UDP socket for {host}:{port}: {exc}") from None
        super().__init__(f"out udp:{host}:{port}", sock)
        self.target: Address = (target[0], target[1])

    def default_peers(self) -> list[Address]:
        return [self.target]


class UdpListenLink(_UdpLink):
    """Binds ``HOST:PORT``; clients that send first become peers at their own address."""

    def __init__(self, host: str, port: int) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _SOCKET_BUFFER)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _SOCKET_BUFFER)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise LinkError(f"cannot listen on udp:{host}:{port}: {exc.strerror or exc}") from None
        super().__init__(f"listen udp:{host}:{port}", sock)

    def default_peers(self) -> list[Address]:
        return []


class SerialLink:
    """A serial port through pyserial (a pty works too); one peer, the device itself."""

    datagram = False

    def __init__(self, device: str, baud: int = 57600) -> None:
        import serial  # lazy: most runs have no serial link

        try:
            self.port = serial.serial_for_url(device, baudrate=baud, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open serial {device}: {exc}") from None
        self.name = f"serial:{device}:{baud}"
        self.device = device
        self.tx_errors = 0
        self._serial_exc = serial.SerialException

    def fileno(self) -> int:
        return self.port.fileno()

    def recv(self, limit: int = 1) -> list[tuple[bytes, Address]]:
        """What the port holds now, as one chunk (``limit`` is for datagram links)."""
        try:
            n = self.port.in_waiting
            data = self.port.read(n or 1)
        except (self._serial_exc, OSError):
            return []
        return [(data, self.device)] if data else []

    def send(self, data: bytes, address: Address) -> bool:
        try:
            self.port.write(data)
            return True
        except Exception:
            self.tx_errors += 1
            return False

    def default_peers(self) -> list[Address]:
        return [self.device]

    def close(self) -> None:
        self.port.close()


def open_link(spec: LinkSpec) -> Link:
    """Open the transport a spec describes; raises LinkError with a user-facing reason."""
    if spec.kind == "out":
        return UdpOutLink(spec.host, spec.port)
    if spec.kind == "listen":
        return UdpListenLink(spec.host, spec.port)
    if spec.kind == "serial":
        return SerialLink(spec.device, spec.baud)
    raise LinkError(f"unknown link kind {spec.kind!r}")
