"""Acknowledged means durable: SIGKILL the vehicle at random moments of a PARAM_SET loop.

    .venv/bin/python benchmarks/kill_params.py [--kills 50] [--seed 1] [--repo PATH]

Each round starts ``trirotor-sitl --params FILE`` (the same file every round), streams
PARAM_SETs at three parameters with strictly increasing values (pipelined, ~400/s, echoes read
as they come), and SIGKILLs the process at a random moment 0.3-2.0 s into the loop. Then the
file is read: every parameter must hold its last *acknowledged* value (the last PARAM_VALUE
echo received before the kill) or a later one it was sent; an older value is a lost
acknowledged write. Temporary files left by the kill are counted, and the next start must
remove them. ``--repo`` runs another checkout's emulator (a before/after comparison).
Prints one line per round and a summary.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from pymavlink.dialects.v20 import common as M

NAMES = (b"SIM_WIND_N", b"SIM_WIND_E", b"SIM_WIND_D")
LO, STEP = -9.5, 0.0001  # every value sent is LO + k STEP, k increasing (SIM_WIND_D: -10..10)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(repo: Path, params: Path, listen: int) -> subprocess.Popen:
    py = repo / ".venv" / "bin" / "python"
    args = [
        str(py if py.exists() else sys.executable),
        "-m",
        "autopilot",
        "--out",
        f"udp:127.0.0.1:{_free_port()}",
        "--listen",
        f"udp:127.0.0.1:{listen}",
        "--params",
        str(params),
        "--quiet",
    ]
    return subprocess.Popen(args, cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _wait_ready(sock: socket.socket, mav, listen: int, timeout: float = 60.0) -> bool:
    rx = M.MAVLink(None)
    rx.robust_parsing = True
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), ("127.0.0.1", listen))
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            try:
                data = sock.recv(65535)
            except (TimeoutError, BlockingIOError):
                continue
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT" and m.system_status != 1:  # past MAV_STATE_BOOT
                    return True
    return False


def _stale(params: Path) -> int:
    return len(list(params.parent.glob(f".{params.name}.*.tmp")))


def one_round(repo: Path, params: Path, rng: random.Random, k0: int) -> dict:
    listen = _free_port()
    stale_before = _stale(params)
    proc = _start(repo, params, listen)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sock.settimeout(0.05)
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = M.MAVLink(None)
    rx.robust_parsing = True
    try:
        if not _wait_ready(sock, mav, listen):
            raise RuntimeError(f"no heartbeat: {proc.stderr.read().decode()[-500:]}")
        stale_after_start = _stale(params)
        sent: dict[str, list[float]] = {n.decode(): [] for n in NAMES}
        acked: dict[str, float] = {}
        kill_at = time.monotonic() + rng.uniform(0.3, 2.0)
        sock.setblocking(False)
        k = k0
        while time.monotonic() < kill_at:
            name = NAMES[k % len(NAMES)]
            value = LO + (k // len(NAMES)) * STEP
            k += 1
            pkt = mav.param_set_encode(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32).pack(mav)
            sock.sendto(pkt, ("127.0.0.1", listen))
            sent[name.decode()].append(
                M.MAVLink_param_value_message(name, value, 9, 0, 0).param_value
            )
            _read_echoes(sock, rx, sent, acked)
            time.sleep(0.0025)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        sock.settimeout(0.2)  # what was sent before the kill is still in our socket
        _read_echoes(sock, rx, sent, acked, drain=True)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        sock.close()
    stored = tomllib.loads(params.read_text()).get("params", {}) if params.exists() else {}
    lost = []
    for name, v in acked.items():
        on_disk = stored.get(name)
        if on_disk is None or float(on_disk) < v - 1e-6:
            lost.append((name, v, on_disk))
    return {
        "sets": k - k0,
        "acked": len(acked),
        "lost": lost,
        "stale_before": stale_before,
        "stale_after_start": stale_after_start,
        "stale_now": _stale(params),
        "next_k": k,
    }


def _read_echoes(sock, rx, sent, acked, drain: bool = False) -> None:
    while True:
        try:
            data = sock.recv(65535)
        except (TimeoutError, BlockingIOError):
            return
        for m in rx.parse_buffer(data) or []:
            if m.get_type() == "PARAM_VALUE" and m.param_id in sent:
                v = float(m.param_value)
                if v > acked.get(m.param_id, -1e9):
                    acked[m.param_id] = v
        if not drain:
            return


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kills", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[1])
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    work = Path(tempfile.mkdtemp(prefix="kill-params-"))
    params = work / "params.toml"
    print(f"repo {a.repo}, {a.kills} kills, seed {a.seed}, load {os.getloadavg()[0]:.2f}")
    rounds_lost = values_lost = sets = stale_left = stale_not_removed = 0
    k = 0
    for i in range(a.kills):
        r = one_round(a.repo, params, rng, k)
        k = r["next_k"]
        sets += r["sets"]
        if r["lost"]:
            rounds_lost += 1
            values_lost += len(r["lost"])
        stale_left += r["stale_now"]
        if r["stale_before"] and r["stale_after_start"]:
            stale_not_removed += 1
        print(
            f"kill {i + 1:2d}: {r['sets']:4d} sets, {r['acked']} params acked, "
            f"lost {len(r['lost'])} {r['lost'] or ''}, temp files left by this kill "
            f"{r['stale_now']}, stale at start {r['stale_before']} -> {r['stale_after_start']}"
        )
    print(
        f"summary: {a.kills} kills, {sets} PARAM_SETs, rounds with a lost acknowledged write "
        f"{rounds_lost}, lost values {values_lost}, temp files left by kills {stale_left}, "
        f"starts that did not remove stale temp files {stale_not_removed}, "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 1 if rounds_lost or stale_not_removed else 0


if __name__ == "__main__":
    sys.exit(main())
