"""trirotor-fleet: N emulated vehicles at once, for swarm and multi-vehicle ground-station tests.

    trirotor-fleet --count 3 [trirotor-sitl options...]

Vehicle k (0..N-1) is ``trirotor-sitl --instance FIRST+k`` with the other options as given: its
own process, its own MAVLink system id (sysid + k) and every port moved by 10 k, exactly as
``--instance`` does (so ``--out udp:127.0.0.1:14550`` reaches a GCS on 14550, 14560, 14570 ...).
Each vehicle's console log is prefixed with ``[k]``. Ctrl-C or SIGTERM stops them all; the fleet
exits when every vehicle has, with the first non-zero exit status.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading

MAX_COUNT = 50


def _pump(k: int, stream, out) -> None:
    for line in iter(stream.readline, ""):
        out.write(f"[{k}] {line}")
        out.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="trirotor-fleet",
        description=__doc__.split("\n\n")[0],
        epilog="Every other option goes to each trirotor-sitl (see trirotor-sitl --help).",
    )
    ap.add_argument("--count", type=int, required=True, help=f"vehicles (1..{MAX_COUNT})")
    ap.add_argument("--first-instance", type=int, default=0, help="instance of vehicle 0")
    args, rest = ap.parse_known_args(argv)
    if not 1 <= args.count <= MAX_COUNT:
        ap.error(f"--count must be in 1..{MAX_COUNT}")
    if args.first_instance < 0:
        ap.error("--first-instance must be >= 0")
    if any(a == "--instance" or a.startswith("--instance=") for a in rest):
        ap.error("--instance is set per vehicle by the fleet; use --first-instance")
    procs: list[subprocess.Popen] = []
    pumps = []
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    for k in range(args.count):
        cmd = [sys.executable, "-m", "autopilot", *rest, "--instance", str(args.first_instance + k)]
        p = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            env=env,
        )
        procs.append(p)
        t = threading.Thread(target=_pump, args=(k, p.stdout, sys.stdout), daemon=True)
        t.start()
        pumps.append(t)

    stopping = []

    def stop(signum=None, frame=None) -> None:
        stopping.append(signum)
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    rc = 0
    for p in procs:
        code = p.wait()
        if stopping and code == -signal.SIGTERM:
            code = 0  # stopped by the fleet (Ctrl-C, SIGTERM, or another vehicle's failure)
        if code and not rc:
            rc = code
            stop()  # one vehicle failed (bad option, port in use): stop the others too
    for t in pumps:
        t.join(timeout=2)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
