"""trirotor-fleet: N vehicles, each with its own system id and ports, seen by pymavlink."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.e2e


def _free_base(count: int) -> int:
    """A UDP port p such that p + 10 k is free for every vehicle k."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + 10 * count > 65000:
            continue
        socks = []
        try:
            for k in range(count):
                t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(t)
                t.bind(("127.0.0.1", base + 10 * k))
            return base
        except OSError:
            continue
        finally:
            for t in socks:
                t.close()
    raise RuntimeError("no free port range")


def test_fleet_of_three_distinct_sysids_on_their_own_ports(tmp_path):
    from pymavlink import mavutil

    n = 3
    base = _free_base(n)
    proc = subprocess.Popen(
        [sys.executable, "-m", "trirotor_sitl.fleet", "--count", str(n),
         "--out", f"udp:127.0.0.1:{base}", "--speedup", "2"],
        stdout=open(tmp_path / "fleet.log", "w"), stderr=subprocess.STDOUT, cwd=tmp_path,
    )  # fmt: skip
    conns = [
        mavutil.mavlink_connection(f"udpin:127.0.0.1:{base + 10 * k}", source_system=255)
        for k in range(n)
    ]
    try:
        seen: dict[int, int] = {}
        deadline = time.monotonic() + 120
        while len(seen) < n:
            assert time.monotonic() < deadline, (tmp_path / "fleet.log").read_text()
            assert proc.poll() is None, (tmp_path / "fleet.log").read_text()
            for k, c in enumerate(conns):
                m = c.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
                if m is not None and m.get_srcComponent() == 1 and m.system_status != 1:
                    seen[k] = m.get_srcSystem()  # past MAV_STATE_BOOT: that vehicle's loop runs
        assert seen == {0: 1, 1: 2, 2: 3}  # vehicle k on port base + 10 k is sysid 1 + k
    finally:
        for c in conns:
            c.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) in (0, -signal.SIGTERM)
    log = (tmp_path / "fleet.log").read_text()
    assert "[0] " in log and "[2] " in log


def test_fleet_refuses_bad_counts_and_instance():
    for argv in (["--count", "0"], ["--count", "2", "--instance", "3"]):
        r = subprocess.run(
            [sys.executable, "-m", "trirotor_sitl.fleet", *argv], capture_output=True, text=True
        )
        assert r.returncode == 2 and "trirotor-fleet: error" in r.stderr
