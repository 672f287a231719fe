"""Figures for the emulated flight controller (trirotor-sitl). Prints, never asserts.

    .venv/bin/python benchmarks/bench_sitl.py            # everything (about 2 minutes)
    .venv/bin/python benchmarks/bench_sitl.py startup rtf latency lateness breakdown

- startup:   process start -> first HEARTBEAT (MAV_STATE_BOOT) and -> first STANDBY heartbeat
- rtf:       --speedup max over 60 simulated seconds with a client receiving the telemetry,
             with TEL_WALL_CAP=1 (default: nominal rates per wall second) and 0 (rates in
             simulated time: every 50 Hz ATTITUDE of the 60 s is encoded and sent)
- latency:   COMMAND_LONG -> COMMAND_ACK round trip seen by a UDP client (real time, 100 Hz)
- lateness:  control tick lateness at 400 Hz in real time (p50/p99/max), next to a bare
             select() loop measured the same way, which is the machine's own floor
- breakdown: microseconds per 100 Hz control tick, by stage (in-process)
"""

from __future__ import annotations

import os
import re
import select
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
SUMMARY = re.compile(
    r"ran (?P<sim>[\d.]+) sim-s in (?P<wall>[\d.]+) wall-s \(real-time factor (?P<rtf>[\d.]+)\)"
    r"(?:.*lateness ms p50 (?P<p50>[\d.]+) p99 (?P<p99>[\d.]+) max (?P<max>[\d.]+))?"
)


def _udp():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    return s, s.getsockname()[1]


def _spawn(*args, config: str | None = None):
    argv = [PY, "-m", "autopilot", *args]
    if config is not None:
        f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
        f.write(config)
        f.close()
        argv += ["--config", f.name]
    return subprocess.Popen(
        argv,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )


def _decoder():
    from pymavlink.dialects.v20 import common

    mav = common.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    return mav


def _time_to_ready(sock, mav, t0: float) -> tuple[float, float] | None:
    """Seconds from ``t0`` to the first HEARTBEAT and to the first one past MAV_STATE_BOOT."""
    first = None
    while time.perf_counter() - t0 < 30:
        r, _, _ = select.select([sock], [], [], 0.5)
        if not r:
            continue
        for m in mav.parse_buffer(sock.recv(65535)) or []:
            if m.get_type() != "HEARTBEAT":
                continue
            if first is None:
                first = time.perf_counter() - t0
            if m.system_status != 1:  # not MAV_STATE_BOOT: the loop is running
                return first, time.perf_counter() - t0
    return None


def bench_startup(runs: int = 5) -> None:
    boot, ready = [], []
    for _ in range(runs):
        sock, port = _udp()
        mav = _decoder()
        t0 = time.perf_counter()
        p = _spawn("--out", f"udp:127.0.0.1:{port}", "--duration", "30", "--quiet")
        try:
            times = _time_to_ready(sock, mav, t0)
        finally:
            p.terminate()
            p.wait()
            sock.close()
        if times is None:
            sys.exit("trirotor-sitl sent no ready HEARTBEAT within 30 s")
        boot.append(times[0])
        ready.append(times[1])
    print(
        f"start -> first HEARTBEAT (boot)   median {statistics.median(boot):.3f} s "
        f"(min {min(boot):.3f}, max {max(boot):.3f}, {runs} runs)"
    )
    print(
        f"start -> first STANDBY HEARTBEAT  median {statistics.median(ready):.3f} s "
        f"(min {min(ready):.3f}, max {max(ready):.3f})"
    )


def _frames_in(data: bytes) -> int:
    """MAVLink 2 frames in one datagram (the vehicle packs a tick's telemetry into one):
    walk the length bytes, no decoding."""
    n = i = 0
    while i + 12 <= len(data) and data[i] == 0xFD:
        i += 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        n += 1
    return n


def _run_to_end(p, sock) -> tuple[str, int]:
    frames = 0
    out = []
    while p.poll() is None:
        r, _, _ = select.select([sock, p.stdout], [], [], 0.5)
        if sock in r:
            while True:
                try:
                    frames += _frames_in(sock.recv(65535, socket.MSG_DONTWAIT))
                except BlockingIOError:
                    break
        if p.stdout in r:
            line = p.stdout.readline()
            if line:
                out.append(line)
    out.extend(p.stdout.readlines())
    return "".join(out), frames


def bench_rtf(runs: int = 3) -> None:
    for cap in (1, 0):
        rtfs, walls, frames_all = [], [], []
        for _ in range(runs):
            sock, port = _udp()
            t0 = time.perf_counter()
            p = _spawn(
                "--out",
                f"udp:127.0.0.1:{port}",
                "--speedup",
                "max",
                "--duration",
                "60",
                config=f"[params]\nTEL_WALL_CAP = {cap}\n",
            )
            text, frames = _run_to_end(p, sock)
            total = time.perf_counter() - t0
            sock.close()
            m = SUMMARY.search(text)
            if m is None:
                print("run failed:\n" + text)
                return
            rtfs.append(float(m["rtf"]))
            walls.append(total)
            frames_all.append(frames)
        label = "nominal rates per wall-s" if cap else "rates in simulated time"
        print(
            f"--speedup max, 60 sim-s, telemetry {label} (TEL_WALL_CAP={cap}): loop RTF "
            f"median {statistics.median(rtfs):.0f}x (min {min(rtfs):.0f}, max {max(rtfs):.0f});"
            f" whole process incl. start {60 / statistics.median(walls):.0f}x; "
            f"client received {statistics.median(frames_all):.0f} frames"
        )


def bench_latency(samples: int = 300) -> None:
    from pymavlink.dialects.v20 import common

    sock, port = _udp()
    p = _spawn("--out", f"udp:127.0.0.1:{port}", "--duration", "120", "--quiet")
    mav = _decoder()
    enc = common.MAVLink(None, 255, 190)
    vehicle = None
    try:
        t0 = time.perf_counter()
        while vehicle is None and time.perf_counter() - t0 < 30:
            data, addr = sock.recvfrom(65535)
            for m in mav.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT" and m.system_status != 1:
                    vehicle = addr
        rtt = []
        rng = np.random.default_rng(0)
        for _ in range(samples):
            frame = enc.command_long_encode(1, 1, 511 + 1, 0, 30, 0, 0, 0, 0, 0, 0).pack(enc)
            enc.seq = (enc.seq + 1) & 255
            t_send = time.perf_counter()
            sock.sendto(frame, vehicle)
            got = False
            while not got and time.perf_counter() - t_send < 1.0:
                r, _, _ = select.select([sock], [], [], 0.2)
                if not r:
                    continue
                data = sock.recv(65535)
                t_rx = time.perf_counter()
                for m in mav.parse_buffer(data) or []:
                    if m.get_type() == "COMMAND_ACK" and m.command == 512:
                        rtt.append(t_rx - t_send)
                        got = True
            time.sleep(float(rng.uniform(0.005, 0.03)))  # random phase against the ticks
        a = np.array(rtt) * 1e3
        print(
            f"COMMAND_LONG -> COMMAND_ACK round trip ({len(a)} of {samples}): median "
            f"{np.median(a):.3f} ms, p90 {np.percentile(a, 90):.3f}, max {a.max():.3f} ms"
        )
    finally:
        p.terminate()
        p.wait()
        sock.close()


def _bare_loop(period_s: float, n: int) -> np.ndarray:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    late = []
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        dl = t0 + k * period_s
        while True:
            now = time.perf_counter()
            r = dl - now
            if r <= 0:
                break
            select.select([s], [], [], r)
        late.append(now - dl)
    s.close()
    return np.array(late) * 1e3


def bench_lateness(seconds: float = 20.0) -> None:
    cfg = "[params]\nCTL_RATE_HZ = 400\n"
    for extra, label in (((), "normal priority"), (("--realtime",), "--realtime (SCHED_FIFO)")):
        sock, port = _udp()
        p = _spawn("--out", f"udp:127.0.0.1:{port}", "--duration", str(seconds), *extra, config=cfg)
        text, _ = _run_to_end(p, sock)
        sock.close()
        m = SUMMARY.search(text)
        if m is None or m["p50"] is None:
            print("run failed:\n" + text)
            return
        print(
            f"400 Hz control, real time, {seconds:g} s, {label}: tick lateness p50 {m['p50']} "
            f"ms, p99 {m['p99']} ms, max {m['max']} ms"
        )
    base = _bare_loop(0.0025, int(seconds * 400 / 2))
    print(
        f"machine floor, bare select() loop at 400 Hz: p50 {np.median(base):.3f} ms, "
        f"p99 {np.percentile(base, 99):.3f} ms, max {base.max():.3f} ms "
        f"(load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)"
    )


def bench_breakdown(ticks: int = 3000) -> None:
    from autopilot.config import build_config
    from autopilot.control import Measurement
    from autopilot.core import FlightMode
    from autopilot.runtime import Runtime

    rt = Runtime(build_config({"out": ["udp:127.0.0.1:9"], "speedup": "max", "quiet": True}))
    rt.scheduler.run(until_s=0.5)
    v, sim = rt.vehicle, rt.sim
    v.set_mode(FlightMode.ALTCTL)
    v.arm()
    pc = time.perf_counter
    acc = np.zeros(5)
    for _ in range(ticks):
        t0 = pc()
        sens = sim.sensors()
        t1 = pc()
        est = v.estimator.update(sens, v.ts_s)
        v.est = est
        t2 = pc()
        sp = v._mode_setpoint(est)
        t3 = pc()
        act = v.fc.step(
            Measurement(
                est.euler_rad,
                est.omega_body_rad_s,
                -est.position_ned_m[2],
                -est.velocity_ned_m_s[2],
            ),
            sp,
        )
        t4 = pc()
        sim.step(act.w_ref_rad_s, act.alpha_rad, v.ts_s)
        t5 = pc()
        acc += (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)
        v.time_s += v.ts_s
    us = acc / ticks * 1e6
    names = (
        "sim.sensors",
        "estimator",
        "mode setpoint",
        "FlightControl.step",
        "sim.step (10 x 1 ms)",
    )
    print(
        "per 100 Hz control tick (us): "
        + ", ".join(f"{n} {x:.1f}" for n, x in zip(names, us, strict=True))
        + f"; total {us.sum():.1f} -> at most {0.01 / (us.sum() * 1e-6):.0f}x real time"
    )
    rt.close()


def main(argv: list[str]) -> None:
    which = argv or ["startup", "rtf", "latency", "lateness", "breakdown"]
    print(
        f"trirotor-sitl benchmarks, {time.strftime('%Y-%m-%d %H:%M:%S')}, Python "
        f"{sys.version.split()[0]}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"
    )
    for name in which:
        globals()[f"bench_{name}"]()


if __name__ == "__main__":
    main(sys.argv[1:])
