"""Control-tick lateness under a COMMAND_LONG flood (issue 11: bounded service).

    .venv/bin/python benchmarks/bench_flood.py [--runs 3] [--rate 10000] [--seconds 5]
                                               [--repo PATH]

Each run starts trirotor-sitl in real time at 400 Hz control (CTL_RATE_HZ = 400), arms it in
OFFBOARD hold (a client streams SET_ATTITUDE_TARGET at 50 Hz, hover thrust), and then for
``--seconds``: nothing more (idle) or, from another process and socket, ``--rate``
COMMAND_LONG per second (REQUEST_MESSAGE, a valid command the vehicle must answer). The
emulator stops itself (``--duration``) right after, and its summary line gives the control tick
lateness (p50/p99/max over every tick of the run, most of them inside the window). Prints
each run and the medians, idle vs flood, with the machine's load. ``--repo`` measures another
checkout (before/after).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as M

SUMMARY = re.compile(
    r"lateness ms p50 (?P<p50>[\d.]+) p99 (?P<p99>[\d.]+) max (?P<max>[\d.]+) over "
    r"(?P<n>\d+) ticks, (?P<re>\d+) re-anchors; frames in (?P<fin>\d+), dropped (?P<drop>\d+)"
)
SETUP_S = 4.0  # simulated seconds to arm and enter OFFBOARD before the window


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _flood(port: int, rate: float, seconds: float, ready) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = M.MAVLink(None, srcSystem=240, srcComponent=190)
    nan = float("nan")
    pkt = mav.command_long_encode(1, 1, 512, 0, 0, nan, nan, nan, nan, nan, nan).pack(mav)
    ready.wait()
    burst = max(1, int(rate / 1000))  # every millisecond
    t0 = time.perf_counter()
    n = 0
    while (now := time.perf_counter()) < t0 + seconds:
        due = int((now - t0) * rate)
        while n < due:
            for _ in range(burst):
                try:
                    sock.sendto(pkt, ("127.0.0.1", port))
                except OSError:
                    pass
                n += 1
        time.sleep(0.0005)
    sock.close()


def one_run(repo: Path, flood_rate: float, seconds: float) -> dict:
    work = Path(tempfile.mkdtemp(prefix="flood-"))
    cfg = work / "sitl.toml"
    cfg.write_text("[params]\nCTL_RATE_HZ = 400\n")
    listen, flood_port = _port(), _port()
    py = repo / ".venv" / "bin" / "python"
    args = [
        str(py if py.exists() else sys.executable),
        "-m",
        "autopilot",
        "--config",
        str(cfg),
        "--out",
        f"udp:127.0.0.1:{_port()}",
        "--listen",
        f"udp:127.0.0.1:{listen}",
        "--listen",
        f"udp:127.0.0.1:{flood_port}",
        "--duration",
        str(SETUP_S + seconds + 1.0),
    ]
    proc = subprocess.Popen(args, cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ready = mp.Event()
    flooder = None
    if flood_rate > 0:
        flooder = mp.Process(target=_flood, args=(flood_port, flood_rate, seconds, ready))
        flooder.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.0)
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = M.MAVLink(None)
    rx.robust_parsing = True
    addr = ("127.0.0.1", listen)
    t_sim = 0.0
    armed_offboard = False
    last_sp = 0.0
    nan = float("nan")
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        now = time.monotonic()
        if now - last_sp >= 0.02:  # setpoints at 50 Hz, hover, level
            last_sp = now
            sock.sendto(
                mav.set_attitude_target_encode(0, 1, 1, 0x07, [1, 0, 0, 0], 0, 0, 0, 0.5).pack(mav),
                addr,
            )
            sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), addr)
        try:
            data = sock.recv(65535)
        except (BlockingIOError, OSError):
            time.sleep(0.002)
            continue
        for m in rx.parse_buffer(data) or []:
            t = m.get_type()
            if t == "ATTITUDE":
                t_sim = m.time_boot_ms / 1000
            if t == "HEARTBEAT" and m.get_srcComponent() == 1:
                offboard = (m.custom_mode >> 16) & 0xFF == 6
                armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                if not armed:
                    sock.sendto(
                        mav.command_long_encode(
                            1, 1, 400, 0, 1, 21196, nan, nan, nan, nan, nan
                        ).pack(mav),
                        addr,
                    )
                elif not offboard:
                    sock.sendto(
                        mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, nan, nan, nan, nan).pack(
                            mav
                        ),
                        addr,
                    )
                elif not armed_offboard and t_sim < SETUP_S:
                    armed_offboard = True
        if t_sim >= SETUP_S and not ready.is_set():
            ready.set()
    out = proc.communicate(timeout=60)[0].decode(errors="replace")
    if flooder is not None:
        ready.set()
        flooder.join(30)
    sock.close()
    m = SUMMARY.search(out)
    if m is None:
        raise RuntimeError(out[-2000:])
    r = {k: float(v) for k, v in m.groupdict().items()}
    r["offboard"] = armed_offboard
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--rate", type=float, default=10000.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[1])
    a = ap.parse_args(argv)
    print(f"repo {a.repo}; 400 Hz control, OFFBOARD hold; load {os.getloadavg()[0]:.2f}")
    res: dict[str, list[dict]] = {"idle": [], "flood": []}
    for i in range(a.runs):
        for label, rate in (("idle", 0.0), ("flood", a.rate)):
            r = one_run(a.repo, rate, a.seconds)
            res[label].append(r)
            print(
                f"run {i + 1} {label:5s}: lateness p50 {r['p50']:.3f} p99 {r['p99']:.3f} max "
                f"{r['max']:.3f} ms over {int(r['n'])} ticks, {int(r['re'])} re-anchors, frames "
                f"in {int(r['fin'])}, offboard {r['offboard']}, load {os.getloadavg()[0]:.2f}"
            )
    for label in ("idle", "flood"):
        rs = res[label]
        print(
            f"median {label:5s}: p50 {statistics.median(r['p50'] for r in rs):.3f} ms, p99 "
            f"{statistics.median(r['p99'] for r in rs):.3f} ms, max "
            f"{statistics.median(r['max'] for r in rs):.3f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
