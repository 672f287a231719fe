"""What a CTL_* parameter change costs the loop: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_redesign.py [--repeats 7] [--burst 60]

- per controller: the wall time of one redesign (design from the parameters, the controller's
  construction: for F-Hybrid the robust projection's vertex loops), median of ``--repeats``;
- a burst: ``--burst`` CTL_* PARAM_SETs (two parameters alternating, as a parameter file
  loaded by a ground station) between two control samples, then one sample: how many redesigns
  ran and the wall time of the sample that ran them (coalesced: one).
The load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def _load() -> str:
    if not os.path.exists("/proc/loadavg"):
        return "?"
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--burst", type=int, default=60)
    a = ap.parse_args()

    from autopilot.config import build_config
    from autopilot.control.controllers import CONTROLLER_NAMES
    from autopilot.runtime import Runtime

    rt = Runtime(build_config({"out": ["udp:127.0.0.1:9"]}))
    try:
        v, store = rt.vehicle, rt.store
        print(f"CTL_* redesign cost (load average {_load()}; median of {a.repeats})")
        for k, name in enumerate(CONTROLLER_NAMES):
            store.set("CTL_TYPE", float(k))
            v.apply_pending_redesign()  # warm: fills the caches (fuzzy surface) reused later
            assert v.controller_name == name, (v.controller_name, name)
            ts = []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                v.rebuild_controller()
                ts.append(time.perf_counter() - t0)
            print(f"  {name:8s} one redesign: {statistics.median(ts) * 1e3:7.1f} ms")
        store.set("CTL_TYPE", 0)
        v.apply_pending_redesign()
        before = v.redesigns
        t0 = time.perf_counter()
        for i in range(a.burst):
            name = "CTL_POLE_SLOW" if i % 2 == 0 else "CTL_ADAPT_G0"
            store.set(name, (6.0 + 0.01 * i) if i % 2 == 0 else (1.0 + 0.001 * i))
        t_sets = time.perf_counter() - t0
        t0 = time.perf_counter()
        v.apply_pending_redesign()  # what the next control sample does first
        t_sample = time.perf_counter() - t0
        print(
            f"  burst of {a.burst} CTL_* sets: {t_sets * 1e3:.1f} ms to accept them, then "
            f"{v.redesigns - before} redesign in the next sample ({t_sample * 1e3:.1f} ms); "
            f"one redesign per set would cost about {a.burst} times that"
        )
    finally:
        rt.close()


if __name__ == "__main__":
    main()
