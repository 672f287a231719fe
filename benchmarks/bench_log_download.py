"""Log download time with real clients: MAVProxy's ``log download`` and MAVSDK's log_files.

    .venv/bin/python benchmarks/bench_log_download.py [--runs 3] [--kib 365] [--repo PATH]
                                                      [--clients mavproxy,mavsdk]

Each run starts trirotor-sitl in real time with a log folder that holds one finished log of
``--kib`` KiB (seeded random bytes: the service sends files, it does not read them), connects
the client on the ground-station port (MAVProxy, ``udpin``) or the API port (MAVSDK), lists
the logs and downloads log 0, and checks the bytes. Prints per run the wall time from the
download command to the file being complete, MAVProxy's own count of re-requests, and the
machine's load; then the medians. ``--repo`` measures another checkout (before/after); the
clients are this checkout's.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pexpect

from trirotor_sitl import free_udp_ports

HERE = Path(__file__).resolve().parents[1]
FINISHED = re.compile(r"Finished downloading \S+ \((\d+) bytes ([\d.]+) seconds.*?(\d+) retries")


def _start(repo: Path, work: Path, raw: bytes) -> tuple[subprocess.Popen, int, int]:
    (work / "logs" / "2026-01-01").mkdir(parents=True)
    (work / "logs" / "2026-01-01" / "00_00_00.ulg").write_bytes(raw)
    gcs, api = free_udp_ports(2)
    py = repo / ".venv" / "bin" / "python"
    args = [
        str(py if py.exists() else sys.executable),
        "-m",
        "autopilot",
        "--out",
        f"udp:127.0.0.1:{gcs}",
        "--out",
        f"udp:127.0.0.1:{api}",
        "--params",
        str(work / "params.toml"),
        "--log",
        str(work / "logs"),
    ]
    log = open(work / "sitl.log", "w")
    proc = subprocess.Popen(args, cwd=repo, stdout=log, stderr=subprocess.STDOUT)
    return proc, gcs, api


def _mavproxy(port: int, work: Path, raw: bytes) -> tuple[float, int]:
    exe = str(Path(sys.executable).with_name("mavproxy.py"))
    child = pexpect.spawn(
        exe,
        [f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={work}", "--nowait"],
        encoding="utf-8",
        timeout=120,
        cwd=str(work),
        env={"PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin", "HOME": str(work)},
    )
    try:
        child.expect("online system 1")
        child.sendline("set param_ftp 0")
        child.expect(r"Received \d+ parameters")
        child.sendline("log list")
        child.expect(r"Log 0  numLogs 1 lastLog 0 size (\d+)", timeout=30)
        target = work / "mavproxy.bin"
        t0 = time.monotonic()
        child.sendline(f"log download 0 {target}")
        child.expect(FINISHED.pattern, timeout=300)
        wall = time.monotonic() - t0
        retries = int(child.match.group(3))
        if target.read_bytes() != raw:
            raise RuntimeError("MAVProxy's download differs from the vehicle's file")
        return wall, retries
    finally:
        child.close(force=True)


async def _mavsdk(port: int, work: Path, raw: bytes) -> float:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync
    from mavsdk.plugins.log_files import LogFilesResult

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await m.__aenter__()
    try:
        await m.add_any_connection(f"udpin://0.0.0.0:{port}")
        system = await m.first_autopilot(timeout_s=60)
        logs = LogFilesAsync(system)
        entries = await logs.get_entries()
        target = work / "mavsdk.bin"
        t0 = time.monotonic()
        last = None
        async for result, _progress in logs.download_log_file(entries[0], str(target)):
            last = result  # progress updates; the last one says how the download ended
        wall = time.monotonic() - t0
        if last != LogFilesResult.SUCCESS:
            raise RuntimeError(f"MAVSDK's download ended with {last}")
        if target.read_bytes() != raw:
            raise RuntimeError("MAVSDK's download differs from the vehicle's file")
        return wall
    finally:
        await m.__aexit__(None, None, None)


def one_run(repo: Path, client: str, raw: bytes) -> tuple[float, int | None]:
    work = Path(tempfile.mkdtemp(prefix="logdl-"))
    proc, gcs, api = _start(repo, work, raw)
    try:
        if client == "mavproxy":
            return _mavproxy(gcs, work, raw)
        return asyncio.run(_mavsdk(api, work, raw)), None
    finally:
        proc.terminate()
        proc.wait(30)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--kib", type=int, default=365)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repo", type=Path, default=HERE)
    ap.add_argument("--clients", default="mavproxy,mavsdk")
    a = ap.parse_args(argv)
    raw = random.Random(a.seed).randbytes(a.kib * 1024)
    clients = [c.strip() for c in a.clients.split(",") if c.strip()]
    bad = set(clients) - {"mavproxy", "mavsdk"}
    if bad:
        ap.error(f"unknown client(s): {', '.join(sorted(bad))} (mavproxy, mavsdk)")
    print(f"repo {a.repo}; one log of {len(raw)} bytes; load {os.getloadavg()[0]:.2f}")
    for client in clients:
        walls, retries = [], []
        for i in range(a.runs):
            wall, n = one_run(a.repo, client, raw)
            walls.append(wall)
            extra = ""
            if n is not None:
                retries.append(n)
                extra = f", {n} re-requests"
            print(
                f"run {i + 1} {client:8s}: {wall:6.2f} s, {len(raw) / wall / 1000:6.1f} kB/s"
                f"{extra}, load {os.getloadavg()[0]:.2f}",
                flush=True,
            )
        med = statistics.median(walls)
        extra = f", {statistics.median(retries):.0f} re-requests" if retries else ""
        print(f"median {client:8s}: {med:6.2f} s, {len(raw) / med / 1000:6.1f} kB/s{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
