"""Physics step throughput: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_physics.py [--quick]

Figures: single-vehicle physics steps/s (full BLDC model, 1 ms fast integrator and the 1e-4 s
RK4 reference), batch vehicle-steps/s at several N (the vectorised kernel, median of the
repeats), the cost of one Simulation.step(dt=0.01)
call from Python (what the runtime pays 100 times per simulated second), truth()/sensors()
cost, and the import + first-step time with a cold and a warm numba cache (subprocesses).
The JIT is warmed before every timing. Each figure is the median of many short runs (never
the best moment); the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from simulator import Simulation, hover_trim, load_params
from simulator.batch import BatchSimulation
from simulator.kernel import advance
from simulator.simulation import initial_state


def bench_kernel(preset: str, integrator: str, dt: float, n: int, repeats: int) -> float:
    from simulator.params import pack

    p = load_params(preset, overrides={"integrator": integrator, "physics_dt_s": dt})
    t = hover_trim(p)
    x0 = initial_state(
        p, (0, 0, -100.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True
    )
    sim = Simulation(p, noise=False)
    sim.reset((0, 0, -100.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True)
    u = sim.input_vector()
    pk = pack(p)
    x = x0.copy()
    advance(x, u, pk, dt, 10)  # warm

    def run():
        xx = x0.copy()
        advance(xx, u, pk, dt, n)

    return n / _median(run, repeats)


def bench_step_call(n_calls: int, repeats: int) -> tuple[float, float, float]:
    p = load_params("realistic")
    t = hover_trim(p)
    sim = Simulation(p, seed=0, noise=True)
    sim.reset((0, 0, -100.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True)
    w = t.w_rad_s.copy()
    a = t.alpha_rad
    sim.step(w, a, 0.01)
    sim.truth()
    sim.sensors()

    def steps():
        for _ in range(n_calls):
            sim.step(w, a, 0.01)

    def truths():
        for _ in range(n_calls):
            sim._y_valid = False  # measure the full cost, not the cached one
            sim.truth()

    def sens():
        for _ in range(n_calls):
            sim.sensors()

    return (
        _median(steps, repeats) / n_calls,
        _median(truths, repeats) / n_calls,
        _median(sens, repeats) / n_calls,
    )


def _median(fn, repeats: int) -> float:
    """Median wall time [s] of repeats calls."""
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def bench_batch(n_vehicles: int, n_steps: int, repeats: int) -> float:
    """Vehicle-steps/s of BatchSimulation.step (the vectorised kernel), one core, median."""
    p = load_params("realistic")
    t = hover_trim(p)
    b = BatchSimulation(p, n_vehicles)
    b.reset((0, 0, -100.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True)
    w = np.tile(t.w_rad_s, (n_vehicles, 1))
    a = np.full(n_vehicles, t.alpha_rad)
    b.step(w, a, 1e-3)  # warm
    dt_call = n_steps * 1e-3
    return n_vehicles * n_steps / _median(lambda: b.step(w, a, dt_call), repeats)


def _batch_task(n_vehicles: int, n_steps: int, repeats: int) -> list[float]:
    """On a worker: the wall times [s] of ``repeats`` batch steps of n_vehicles x n_steps."""
    p = load_params("realistic")
    t = hover_trim(p)
    b = BatchSimulation(p, n_vehicles)
    b.reset((0, 0, -100.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True)
    w = np.tile(t.w_rad_s, (n_vehicles, 1))
    a = np.full(n_vehicles, t.alpha_rad)
    b.step(w, a, 1e-3)  # warm
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        b.step(w, a, n_steps * 1e-3)
        out.append(time.perf_counter() - t0)
    return out


def bench_batch_workers(client, workers: int, n_vehicles: int, n_steps: int, repeats: int):
    """Vehicle-steps/s of n_vehicles split over ``workers`` Dask workers, each stepping its
    share at the same time (the k-th repeats overlap); median over the repeats of the total
    vehicle-steps over the slowest worker's time."""
    share = [n_vehicles // workers + (1 if k < n_vehicles % workers else 0) for k in range(workers)]
    futs = [client.submit(_batch_task, m, n_steps, repeats, pure=False) for m in share if m]
    times = client.gather(futs)
    per_rep = [max(ts[r] for ts in times) for r in range(repeats)]
    return n_vehicles * n_steps / float(np.median(per_rep))


_FIRST_STEP = (
    "import time; t0 = time.perf_counter(); "
    "from simulator import Simulation, load_params, hover_trim; "
    "p = load_params('realistic'); t = hover_trim(p); s = Simulation(p, seed=0); "
    "s.reset((0, 0, -10.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True); "
    "s.step(t.w_rad_s, t.alpha_rad, 0.01); s.truth(); s.sensors(); "
    "print(time.perf_counter() - t0)"
)


def bench_first_step(cache_dir: str | None) -> float:
    """Process-internal import + first step + first readout time [s]."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_STEP], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (about 10 s)")
    ap.add_argument(
        "--workers",
        type=int,
        default=2,
        help="also measure the batch on this many Dask worker processes (default 2; 0 = not)",
    )
    a = ap.parse_args()
    rep = 8 if a.quick else 30
    load = (
        " ".join(open("/proc/loadavg").read().split()[:3])
        if os.path.exists("/proc/loadavg")
        else "?"
    )
    print(f"physics benchmark (one core; median of {rep}; load average {load})")
    f = bench_kernel("realistic", "fast", 1e-3, 20_000, rep)
    print(
        f"  single vehicle, full BLDC model, fast 1 ms step : {f:12,.0f} steps/s"
        f"  ({f * 1e-3:,.0f}x real time)"
    )
    f = bench_kernel("realistic", "rk4", 1e-4, 20_000, rep)
    print(
        f"  single vehicle, RK4 reference 1e-4 s step       : {f:12,.0f} steps/s"
        f"  ({f * 1e-4:,.1f}x real time)"
    )
    for n in (10, 100, 1000, 10000):
        steps = max(20, 200_000 // n)
        f = bench_batch(n, steps, rep)
        print(
            f"  batch N = {n:5d}, fast 1 ms step, 1 worker       : {f:12,.0f} vehicle-steps/s"
            " (median)"
        )
    if a.workers > 0:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(n_workers=a.workers, threads_per_worker=1, dashboard_address=None) as lc,
            Client(lc) as client,
        ):
            for n in (10, 100, 1000, 10000):
                steps = max(20, 200_000 // n)
                f = bench_batch_workers(client, a.workers, n, steps, rep)
                print(
                    f"  batch N = {n:5d}, fast 1 ms step, {a.workers} workers      : {f:12,.0f}"
                    " vehicle-steps/s (median)"
                )
    step_s, truth_s, sens_s = bench_step_call(500, rep)
    print(
        f"  Simulation.step(dt=0.01) from Python (10 substeps): {step_s * 1e6:8.1f} us/call"
        f"  ({step_s * 100 * 100:.2f} % of a core at 100 Hz)"
    )
    print(f"  Simulation.truth()                                : {truth_s * 1e6:8.1f} us/call")
    print(f"  Simulation.sensors() (with noise)                 : {sens_s * 1e6:8.1f} us/call")
    with tempfile.TemporaryDirectory() as d:
        cold = bench_first_step(d)
        warm_same_dir = bench_first_step(d)
    warm = bench_first_step(None)
    print(f"  import + first step, cold numba cache (compiles)  : {cold:8.2f} s")
    print(
        f"  import + first step, warm numba cache             : {warm:8.2f} s"
        f"  (fresh cache dir after one run: {warm_same_dir:.2f} s)"
    )


if __name__ == "__main__":
    main()
