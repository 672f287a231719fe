"""End-to-end harness: start the real ``trirotor-sitl`` process on free ports.

Every e2e test gets its own ports (never the defaults 14550/14540), so several suites can run
on one machine at once. The process is the installed console script's module
(``python -m autopilot``), started exactly as a user would start it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from trirotor_sitl import free_udp_ports

REPO = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    """A UDP port that nothing on 127.0.0.1 is bound to right now."""
    return free_udp_ports(1)[0]


@dataclass
class SitlProcess:
    """A running emulator and the ports its clients should use."""

    proc: subprocess.Popen
    gcs_port: int  # the vehicle sends to 127.0.0.1:gcs_port (a client listens: udpin)
    api_port: int  # second output, for MAVSDK (udpin://0.0.0.0:api_port)
    listen_port: int  # the vehicle listens here (a client sends first: udpout)
    workdir: Path
    args: list[str] = field(default_factory=list)
    log_path: Path | None = None

    def output(self) -> str:
        if self.log_path and self.log_path.exists():
            return self.log_path.read_text(errors="replace")
        return ""

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        return self.proc.returncode


MAV_STATE_BOOT = 1
START_TIMEOUT_S = 240.0  # only a hung process takes this long to be reported
CLIENT_RCVBUF = 4 << 20  # bytes; the kernel caps it at net.core.rmem_max


def _roomy(conn) -> None:
    """Ask for a 4 MiB receive buffer on a pymavlink UDP connection (best effort: the kernel
    caps it at rmem_max). With the default 208 KiB a client that is not read for ~1.5 s (while
    the next client connects, or on a loaded machine) overflows and the kernel drops datagrams,
    the vehicle's reply among them: that was defect 12's lost COMMAND_ACK."""
    sock = getattr(conn, "port", None)
    if isinstance(sock, socket.socket):
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, CLIENT_RCVBUF)


def drain(conn) -> int:
    """Read and discard everything queued on ``conn`` now; returns how many messages."""
    n = 0
    while conn.recv_msg() is not None:
        n += 1
    return n


def barrier(conn, timeout: float = 10.0) -> None:
    """Wait until the vehicle has handled everything ``conn`` sent before: a PING's reply comes
    back only after the frames ahead of it on the same socket were processed (an event, not a
    sleep). Raises TimeoutError."""
    seq = barrier.seq = (getattr(barrier, "seq", 0) + 1) & 0xFFFFFFFF
    stamp = int(time.time() * 1e6)
    deadline = time.monotonic() + timeout
    next_send = 0.0
    while time.monotonic() < deadline:
        if time.monotonic() >= next_send:  # resent in case a datagram was lost
            conn.mav.ping_send(stamp, seq, 0, 0)
            next_send = time.monotonic() + 1.0
        m = conn.recv_match(type="PING", blocking=True, timeout=0.2)
        if m is not None and m.seq == seq and m.time_usec == stamp:
            return
    raise TimeoutError("no PING reply: the vehicle is not answering")


def sim_time_s(conn, timeout: float = 5.0) -> float:
    """The vehicle's simulated time (s), from the next ATTITUDE it sends."""
    m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=timeout)
    if m is None:
        raise TimeoutError("no ATTITUDE")
    return m.time_boot_ms / 1000.0


def wait_sim_time(conn, seconds: float, timeout: float = 60.0) -> None:
    """Wait until ``seconds`` of the vehicle's simulated time have passed (a loaded machine can
    make that take longer than the same wall time; a sleep would then assert too early). The
    backlog is drained first: the start is the time of a fresh sample, not of an old one."""
    drain(conn)
    t0 = sim_time_s(conn)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sim_time_s(conn) >= t0 + seconds:
            return
    raise TimeoutError(f"{seconds} s of simulated time did not pass within {timeout} s")


def wait_heartbeat(
    port: int,
    timeout: float = 20.0,
    listen: bool = True,
    ready: bool = True,
    alive: Callable[[], bool] | None = None,
):
    """Open a pymavlink connection on ``port`` and wait for the vehicle's HEARTBEAT.

    ``ready=True`` skips the MAV_STATE_BOOT heartbeat the vehicle sends while it is still
    loading, so the caller starts once the loop runs. ``alive()`` False (the process exited)
    ends the wait at once.
    """
    from pymavlink import mavutil

    url = f"udpin:127.0.0.1:{port}" if listen else f"udpout:127.0.0.1:{port}"
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    _roomy(conn)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if alive is not None and not alive():
            break
        if not listen:
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcComponent() == 1:
            if ready and msg.system_status == MAV_STATE_BOOT:
                continue
            return conn
    conn.close()
    raise TimeoutError(f"no HEARTBEAT on port {port} within {timeout} s")


def gcs_connection(sitl: SitlProcess, ready: bool = True):
    """A QGC-like pymavlink client (255/190) on the vehicle's first output port."""
    return wait_heartbeat(sitl.gcs_port, listen=True, ready=ready)


def command(conn, cmd: int, *params: float, confirmation: int = 0, timeout: float = 3.0):
    """COMMAND_LONG to the vehicle (unused params NaN, as MAVSDK sends them); returns the ACK.

    What queued up on ``conn`` before is read first, so the socket has room for the ACK."""
    p = list(params) + [float("nan")] * (7 - len(params))
    drain(conn)
    conn.mav.command_long_send(1, 1, cmd, confirmation, *p)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if ack is not None and ack.command == cmd:
            return ack
    raise TimeoutError(f"no COMMAND_ACK for {cmd}")


def start_sitl(
    tmp_path: Path,
    *extra: str,
    speedup: str = "1",
    params_file: Path | None = None,
    wait: bool = True,
    gcs_port: int | None = None,
    api_port: int | None = None,
    listen_port: int | None = None,
) -> SitlProcess:
    """Start ``python -m autopilot`` with its outputs on free ports."""
    ports = free_udp_ports(3)
    gcs_port = gcs_port or ports[0]
    api_port = api_port or ports[1]
    listen_port = listen_port or ports[2]
    workdir = tmp_path
    workdir.mkdir(parents=True, exist_ok=True)
    params_file = params_file or (workdir / "params.toml")
    args = [
        sys.executable,
        "-m",
        "autopilot",
        "--out",
        f"udp:127.0.0.1:{gcs_port}",
        "--out",
        f"udp:127.0.0.1:{api_port}",
        "--listen",
        f"udp:127.0.0.1:{listen_port}",
        "--speedup",
        speedup,
        "--params",
        str(params_file),
        *extra,
    ]
    log_path = workdir / f"sitl-{gcs_port}.log"
    log = open(log_path, "w")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        args, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env
    )
    sitl = SitlProcess(proc, gcs_port, api_port, listen_port, workdir, args, log_path)
    if wait:
        # Wait for the event (the loop runs, or the process died), not for a time: a first
        # start after a source change compiles the kernels (7 s idle, 35 s on a loaded
        # machine), and a fixed 30 s limit made that a flake.
        alive = lambda: proc.poll() is None  # noqa: E731
        try:
            if "--signing-key" in extra:  # unsigned senders get nothing: watch an --out
                conn = wait_heartbeat(gcs_port, timeout=START_TIMEOUT_S, alive=alive)
            else:
                conn = wait_heartbeat(
                    listen_port, timeout=START_TIMEOUT_S, listen=False, alive=alive
                )
            conn.close()
        except TimeoutError:
            sitl.stop()
            raise RuntimeError(f"trirotor-sitl did not start:\n{sitl.output()}") from None
    return sitl


@pytest.fixture
def sitl_factory(tmp_path: Path) -> Iterator:
    """Call ``sitl_factory(*extra_args, speedup=...)`` to start emulators; all stop at teardown."""
    started: list[SitlProcess] = []

    def factory(*extra: str, sub: str | None = None, **kw) -> SitlProcess:
        d = tmp_path / (sub or f"sitl{len(started)}")
        s = start_sitl(d, *extra, **kw)
        started.append(s)
        return s

    yield factory
    for s in started:
        with contextlib.suppress(Exception):
            s.stop()


@pytest.fixture
def sitl(sitl_factory) -> SitlProcess:
    """One emulator in real time with default settings."""
    return sitl_factory()


def pytest_collection_modifyitems(config, items) -> None:
    """Every end-to-end test starts a real emulator (seconds each): all are ``slow``, so
    ``pytest -m "not slow"`` is the quick inner loop.

    The slow tests run first (a stable sort: otherwise in collection order). With ``-n`` (one
    test at a time per worker: ``--maxschedchunk=1`` in pyproject.toml) the workers then end
    on short tests instead of one worker finishing a 3-minute flight alone while the others
    idle."""
    for item in items:
        if item.get_closest_marker("e2e") is not None:
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
