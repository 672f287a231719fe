"""pytest plugin for scripted mission tests against the emulator: ``pytest -p trirotor_sitl``.

It gives every test that asks for it a running ``trirotor-sitl`` on free UDP ports (so tests
run in parallel, also under pytest-xdist ``-n 2``: every worker starts its own instances), with
the connection strings of the usual clients, and the emulator's console log attached to the
report of a failing test::

    def test_takeoff(sitl):
        conn = sitl.pymavlink()                      # QGC-like client, ready heartbeat seen
        upload_plan(conn, "examples/square.plan")
        ...
        wait_mode(conn, "MISSION")
        wait_landed(conn)

Options (command line, or per test ``@pytest.mark.sitl(speedup=..., seed=..., preset=...,
params={...}, args=[...])``): ``--sitl-speedup`` (default 10), ``--sitl-seed``,
``--sitl-preset``, ``--sitl-param NAME=VALUE`` (repeatable), ``--sitl-timeout`` (start).

The fixture's object (:class:`Sitl`) has ``pymavlink_url`` (``udpin:127.0.0.1:PORT``, the
vehicle sends there), ``mavsdk_url`` (``udpin://0.0.0.0:PORT``, a second output of its own),
``mavproxy_master`` (``udpout:127.0.0.1:PORT``, the vehicle's listening port; a client that
sends first), ``log_path``, ``output()`` and ``stop()``. Importing this module imports nothing
of the emulator: it is started as its own process, the way a user starts it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

__all__ = ["Sitl", "free_udp_ports", "start_sitl", "upload_plan", "wait_landed", "wait_mode"]

MAV_STATE_BOOT = 1
MAV_LANDED_STATE_ON_GROUND = 1
_LOG_KEY = pytest.StashKey[list]()


def free_udp_ports(n: int) -> list[int]:
    """n distinct UDP ports free on 127.0.0.1 right now (bound together, then released)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@dataclass
class Sitl:
    """A running emulator and how to reach it."""

    proc: subprocess.Popen
    gcs_port: int
    api_port: int
    listen_port: int
    log_path: Path
    args: list[str] = field(default_factory=list)
    _conns: list = field(default_factory=list)

    @property
    def pymavlink_url(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def mavsdk_url(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    @property
    def mavproxy_master(self) -> str:
        return f"udpout:127.0.0.1:{self.listen_port}"

    def output(self) -> str:
        """The emulator's console log so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def pymavlink(self, timeout: float = 30.0, ready: bool = True):
        """A pymavlink connection (sysid 255, compid 190) on :attr:`pymavlink_url`, returned
        once the vehicle's heartbeat (past MAV_STATE_BOOT when ``ready``) is seen."""
        from pymavlink import mavutil

        conn = mavutil.mavlink_connection(
            self.pymavlink_url, source_system=255, source_component=190
        )
        self._conns.append(conn)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"trirotor-sitl exited ({self.proc.returncode})")
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is None or msg.get_srcComponent() != 1:
                continue
            if ready and msg.system_status == MAV_STATE_BOOT:
                continue
            conn.target_system = msg.get_srcSystem()
            conn.target_component = 1
            return conn
        raise TimeoutError(f"no HEARTBEAT on {self.pymavlink_url} within {timeout} s")

    def stop(self, timeout: float = 10.0) -> int | None:
        for c in self._conns:
            with contextlib.suppress(Exception):
                c.close()
        self._conns.clear()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        return self.proc.returncode


def start_sitl(
    workdir: Path,
    speedup: str | float = 10,
    seed: int | None = None,
    preset: str | None = None,
    params: dict | None = None,
    args: list[str] | tuple[str, ...] = (),
    timeout: float = 60.0,
) -> Sitl:
    """Start ``python -m autopilot`` on free ports in ``workdir``; returns once its loop runs
    (a ready heartbeat answered on the listening port)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    gcs, api, listen = free_udp_ports(3)
    argv = [
        sys.executable,
        "-m",
        "autopilot",
        "--out",
        f"udp:127.0.0.1:{gcs}",
        "--out",
        f"udp:127.0.0.1:{api}",
        "--listen",
        f"udp:127.0.0.1:{listen}",
        "--speedup",
        str(speedup),
        "--params",
        str(workdir / "params.toml"),
    ]
    if seed is not None:
        argv += ["--seed", str(int(seed))]
    if preset is not None:
        argv += ["--preset", preset]
    if params:
        cfg = workdir / "sitl-params.toml"
        lines = ["[params]"] + [f"{k} = {json.dumps(v)}" for k, v in params.items()]
        cfg.write_text("\n".join(lines) + "\n")
        argv += ["--config", str(cfg)]
    argv += list(args)
    log_path = workdir / f"trirotor-sitl-{gcs}.log"
    log = open(log_path, "w")  # the child writes it for its lifetime
    proc = subprocess.Popen(
        argv,
        cwd=workdir,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    log.close()
    s = Sitl(proc, gcs, api, listen, log_path, argv)
    try:
        _wait_ready(s, timeout)
    except Exception:
        s.stop()
        raise RuntimeError(f"trirotor-sitl did not start:\n{s.output()}") from None
    return s


def _wait_ready(s: Sitl, timeout: float) -> None:
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(s.mavproxy_master, source_system=254, source_component=190)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if s.proc.poll() is not None:
                raise RuntimeError("exited")
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # a GCS heartbeat: the vehicle answers
            m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcComponent() == 1 and m.system_status != MAV_STATE_BOOT:
                return
        raise TimeoutError
    finally:
        conn.close()


# --- helpers for test scripts (pymavlink connections) ------------------------------------------


def wait_mode(conn, mode: str, timeout: float = 30.0) -> None:
    """Wait until the vehicle's HEARTBEAT reports flight mode ``mode`` (pymavlink's PX4 names:
    MANUAL, ALTCTL, POSCTL, MISSION, LOITER, RTL, LAND, TAKEOFF, OFFBOARD ...)."""
    deadline = time.monotonic() + timeout
    seen = None
    while time.monotonic() < deadline:
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if m is None or m.get_srcComponent() != 1:
            continue
        seen = conn.flightmode
        if seen == mode:
            return
    raise AssertionError(f"mode {mode} not reached within {timeout} s (last {seen})")


def wait_landed(conn, timeout: float = 120.0, disarmed: bool = True) -> None:
    """Wait for EXTENDED_SYS_STATE landed_state ON_GROUND (and, by default, disarmed)."""
    deadline = time.monotonic() + timeout
    landed = False
    while time.monotonic() < deadline:
        m = conn.recv_match(type=["EXTENDED_SYS_STATE", "HEARTBEAT"], blocking=True, timeout=0.5)
        if m is None or m.get_srcComponent() != 1:
            continue
        if m.get_type() == "EXTENDED_SYS_STATE":
            landed = m.landed_state == MAV_LANDED_STATE_ON_GROUND
        elif landed and (not disarmed or not (m.base_mode & 128)):
            return
    raise AssertionError(f"not landed{' and disarmed' if disarmed else ''} within {timeout} s")


def upload_plan(conn, path: str | Path, timeout: float = 10.0) -> int:
    """Upload the mission of a QGroundControl ``.plan`` file (its SimpleItems) with the
    MAVLink mission protocol; returns the number of items. Complex items (surveys) are
    refused with a ValueError naming them."""
    from pymavlink import mavutil

    plan = json.loads(Path(path).read_text())
    items = plan.get("mission", {}).get("items", [])
    out = []
    for k, it in enumerate(items):
        if it.get("type") != "SimpleItem":
            raise ValueError(f"{path}: item {k} is a {it.get('type')!r}; only SimpleItems")
        p = [(math.nan if v is None else float(v)) for v in it["params"]]
        out.append((it["command"], it.get("frame", 3), int(it.get("autoContinue", True)), p))
    mav = conn.mav
    ts, tc = conn.target_system, conn.target_component
    mav.mission_count_send(ts, tc, len(out), mavutil.mavlink.MAV_MISSION_TYPE_MISSION)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(
            type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
            blocking=True,
            timeout=0.5,
        )
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            if m.type != mavutil.mavlink.MAV_MISSION_ACCEPTED:
                raise AssertionError(f"mission upload refused: MISSION_ACK type {m.type}")
            return len(out)
        seq = m.seq
        cmd, frame, auto, p = out[seq]
        mav.mission_item_int_send(
            ts, tc, seq, frame, cmd, 0, auto, p[0], p[1], p[2], p[3],
            round(p[4] * 1e7) if frame in (0, 3, 5, 6, 10, 11) and math.isfinite(p[4]) else 0,
            round(p[5] * 1e7) if frame in (0, 3, 5, 6, 10, 11) and math.isfinite(p[5]) else 0,
            p[6] if math.isfinite(p[6]) else 0.0,
            mavutil.mavlink.MAV_MISSION_TYPE_MISSION,
        )  # fmt: skip
        deadline = time.monotonic() + timeout
    raise AssertionError(f"mission upload of {path} timed out")


# --- pytest wiring -----------------------------------------------------------------------------


def pytest_addoption(parser) -> None:
    g = parser.getgroup("trirotor-sitl", "trirotor-sitl emulator for mission tests")
    g.addoption("--sitl-speedup", default="10", help="simulation speed (default 10; 'max')")
    g.addoption("--sitl-seed", type=int, default=None, help="random seed of the emulator")
    g.addoption("--sitl-preset", default=None, help="vehicle preset: paper or realistic")
    g.addoption(
        "--sitl-param", action="append", default=[], metavar="NAME=VALUE", help="a parameter"
    )
    g.addoption("--sitl-timeout", type=float, default=60.0, help="start timeout [s]")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers",
        "sitl(speedup, seed, preset, params, args): options of this test's trirotor-sitl",
    )


def _param_value(text: str):
    name, sep, val = text.partition("=")
    if not sep or not name.strip():
        raise pytest.UsageError(f"--sitl-param {text!r}: expected NAME=VALUE")
    try:
        return name.strip(), json.loads(val)
    except ValueError:
        raise pytest.UsageError(f"--sitl-param {text!r}: VALUE must be a number") from None


@pytest.fixture
def sitl(request, tmp_path) -> Iterator[Sitl]:
    """A running trirotor-sitl on free ports for this test (stopped after it)."""
    cfg = request.config
    opts = {
        "speedup": cfg.getoption("--sitl-speedup"),
        "seed": cfg.getoption("--sitl-seed"),
        "preset": cfg.getoption("--sitl-preset"),
        "params": dict(_param_value(t) for t in cfg.getoption("--sitl-param")),
        "args": [],
    }
    mark = request.node.get_closest_marker("sitl")
    if mark is not None:
        for k, v in mark.kwargs.items():
            if k not in opts:
                raise pytest.UsageError(f"@pytest.mark.sitl: unknown option {k!r}")
            opts[k] = {**opts["params"], **v} if k == "params" else v
    s = start_sitl(tmp_path / "sitl", timeout=cfg.getoption("--sitl-timeout"), **opts)
    request.node.stash.setdefault(_LOG_KEY, []).append(s)
    try:
        yield s
    finally:
        s.stop()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.failed:
        for s in item.stash.get(_LOG_KEY, []):
            rep.sections.append((f"trirotor-sitl log ({s.log_path.name})", s.output()[-20000:]))
