"""Cost of the ULog flight log in the control loop (prints, never asserts).

    .venv/bin/python benchmarks/bench_ulog.py [RUNS]

Builds the real runtime (``--speedup max``, no client), arms on the ground (forced, idle
thrust) and runs 20 simulated seconds; the flight logger samples at 50 Hz. Prints the median
over RUNS (default 5) of the per-sample cost (us: packing every topic into the buffer; the
file is written by a separate thread), the share of the loop's wall time it takes, and the
bytes logged per simulated second. With the machine's load beside it.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path


def one_run(seconds: float = 20.0) -> tuple[float, float, float]:
    from autopilot.config import build_config
    from autopilot.runtime import Runtime

    with tempfile.TemporaryDirectory() as d:
        rt = Runtime(
            build_config({"out": ["udp:127.0.0.1:9"], "speedup": "max", "quiet": True, "log": d})
        )
        try:
            rt.scheduler.run(until_s=1.0)
            res = rt.vehicle.arm(force=True)
            assert res.ok, res.text
            t0 = time.perf_counter()
            rt.scheduler.run(until_s=1.0 + seconds)
            wall = time.perf_counter() - t0
            costs = list(rt.px4.logger.sample_cost_s)
            rt.vehicle.disarm(force=True)
            rt.scheduler.run(until_s=1.2 + seconds)
            size = sum(p.stat().st_size for p in Path(d).glob("*/*.ulg"))
        finally:
            rt.close()
    return statistics.median(costs) * 1e6, sum(costs) / wall, size / seconds


def main(argv: list[str]) -> None:
    runs = int(argv[0]) if argv else 5
    results = [one_run() for _ in range(runs)]
    us = statistics.median(r[0] for r in results)
    share = statistics.median(r[1] for r in results)
    rate = statistics.median(r[2] for r in results)
    load = Path("/proc/loadavg").read_text().split()[:3]
    print(f"command: .venv/bin/python benchmarks/bench_ulog.py {runs}")
    print(f"ULog sample (50 Hz, 12 topics): median {us:.1f} us per sample over {runs} runs")
    print(f"share of the loop's wall time at --speedup max: {share * 100:.2f} %")
    print(f"log size: {rate / 1024:.1f} KiB per simulated second")
    print(f"load average: {' '.join(load)}")


if __name__ == "__main__":
    main(sys.argv[1:])
