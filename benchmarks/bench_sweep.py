"""Monte-Carlo campaign throughput: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_sweep.py fly [--n 64] [--controller fhybrid] [--runs 5]
    .venv/bin/python benchmarks/bench_sweep.py cli [--base /path/to/other/checkout] [--runs 5]
    .venv/bin/python benchmarks/bench_sweep.py profile [--n 64] [--controller fhybrid]

``fly``: research.sweep.fly in this process, the batched controllers (one compiled call per
control tick for every vehicle) against one FlightControl per vehicle (``batched=False``),
runs interleaved (A B A B ...); prints the median wall time and the campaign throughput in
simulated vehicle-seconds per wall-second, and checks that both paths gave the same arrays.

``cli``: the wall time of ``trirotor-sweep --n 64 --seed 0 --controller fhybrid --workers 0``
(in one process, so the figure is the computation, not a Dask cluster's start) in this checkout
and, with ``--base``, in another one (e.g. the commit before the batch: ``git worktree add
/tmp/base COMMIT``), interleaved, each with its own numba cache (``CHECKOUT/.cache/numba``) and
an untimed first run to warm it; prints the medians and whether the sweep.json files are equal.

``profile``: where one batched ``fly`` spends its time: setup, the control ticks (state
readout + controller), the physics kernel, the Euler-angle readout of the record, the rest.

The load average is printed with every figure (the machine is shared); a figure is a median,
never the best run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def load() -> str:
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "n/a"


def _campaign(preset: str, n: int, seed: int):
    from research import sweep

    return sweep.draw(preset, n, seed, sweep.Spread())


def bench_fly(a) -> None:
    from research import sweep

    base, params, e0, tq, _ = _campaign(a.preset, a.n, a.seed)
    dopts = {"integral": True} if a.integral else None

    def run(batched: bool):
        t0 = time.perf_counter()
        c0 = time.process_time()
        out = sweep.fly(
            a.controller, base, params, e0, tq, a.ts, a.duration, 0.005,
            design_options=dopts, batched=batched,
        )  # fmt: skip
        cpu[batched].append(time.process_time() - c0)
        return time.perf_counter() - t0, out

    # warm: compile or load every kernel both paths use
    sweep.fly(a.controller, base, params[:1], e0[:1], tq[:1], a.ts, a.ts, 0.005, batched=True)
    sweep.fly(a.controller, base, params[:1], e0[:1], tq[:1], a.ts, a.ts, 0.005, batched=False)
    times: dict[bool, list[float]] = {True: [], False: []}
    cpu: dict[bool, list[float]] = {True: [], False: []}
    loads = [load()]
    same = True
    for _ in range(a.runs):
        dt, ref = run(False)
        times[False].append(dt)
        dt, out = run(True)
        times[True].append(dt)
        same = same and all(np.array_equal(out[k], ref[k]) for k in out)
        loads.append(load())
    vs = a.n * a.duration
    print(
        f"research.sweep.fly, {a.controller}{' integral' if a.integral else ''}, "
        f"{a.preset} preset, N = {a.n}, {a.duration:g} s at Ts {a.ts:g} s, recording every 5 ms; "
        f"{a.runs} interleaved runs each, median"
    )
    for batched, label in ((False, "one FlightControl per vehicle"), (True, "batched")):
        m = statistics.median(times[batched])
        print(
            f"  {label:30s} {m:7.3f} s  {vs / m:8.1f} vehicle-s/s  "
            f"(min {min(times[batched]):.3f}, max {max(times[batched]):.3f}); "
            f"CPU {statistics.median(cpu[batched]):.3f} s"
        )
    m0, m1 = statistics.median(times[False]), statistics.median(times[True])
    c0, c1 = statistics.median(cpu[False]), statistics.median(cpu[True])
    print(f"  speed-up {m0 / m1:.2f}x wall, {c0 / c1:.2f}x CPU; results bit-identical: {same}")
    print(f"  load average during the runs: {' | '.join(loads)}")


def bench_cli(a) -> None:
    trees = [REPO] + ([Path(b).resolve() for b in a.base] if a.base else [])
    argv = [
        "--n", str(a.n), "--seed", str(a.seed), "--preset", a.preset, "--controller",
        a.controller, "--workers", "0",
    ]  # fmt: skip
    if a.integral:
        argv.append("--integral")
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))

    def run(tree: Path, out: Path) -> tuple[float, float]:
        """Wall time and CPU time (user + system) of one run [s]."""
        env = dict(os.environ, TRIROTOR_CACHE_DIR=str(tree / ".cache" / "numba"))
        env.pop("NUMBA_CACHE_DIR", None)
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "research.sweep", *argv, "--out", str(out)],
            cwd=tree,
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)

    for t in trees:  # warm each checkout's cache (untimed)
        run(t, tmp / "warm")
    times: dict[Path, list[float]] = {t: [] for t in trees}
    cpu: dict[Path, list[float]] = {t: [] for t in trees}
    loads = [load()]
    for r in range(a.runs):
        for j, t in enumerate(trees):
            wall, c = run(t, tmp / f"t{j}-r{r}")
            times[t].append(wall)
            cpu[t].append(c)
        loads.append(load())
    print(f"trirotor-sweep {' '.join(argv)} --out DIR: {a.runs} interleaved runs each, median")
    for t in trees:
        m = statistics.median(times[t])
        print(
            f"  {t!s:30s} {m:7.2f} s wall  {a.n * 5.0 / m:8.1f} vehicle-s/s  "
            f"(min {min(times[t]):.2f}, max {max(times[t]):.2f}); "
            f"CPU {statistics.median(cpu[t]):.2f} s"
        )
    if len(trees) > 1:
        m = [statistics.median(times[t]) for t in trees]
        c = [statistics.median(cpu[t]) for t in trees]
        print(f"  {trees[1]} / {trees[0]}: {m[1] / m[0]:.2f}x wall, {c[1] / c[0]:.2f}x CPU")

        def js(j: int) -> dict:
            d = json.loads((tmp / f"t{j}-r0" / "sweep.json").read_text())
            d.pop("command")
            return d

        equal = all(js(j) == js(0) for j in range(1, len(trees)))
        print(f"  sweep.json equal across checkouts: {equal}")
    print(f"  load average during the runs: {' | '.join(loads)}")


def bench_profile(a) -> None:
    """The batched fly's loop, stage by stage: the same calls fly makes, timed (the physics
    kernel and the Euler readout inside BatchSimulation.step_recorded through timing
    wrappers, which add well under a microsecond per call)."""
    import simulator.batch as SB
    from autopilot.control import ControlDesign, Geometry, Setpoint
    from autopilot.control.batch import BatchFlightControl
    from simulator import vkernel as VK

    acc: dict[str, float] = {}

    def timed(name, f):
        def g(*args):
            t = time.perf_counter()
            out = f(*args)
            acc[name] += time.perf_counter() - t
            return out

        return g

    SB.VK.advance_blocks = timed("physics kernel", VK.advance_blocks)
    SB._euler_rows = timed("euler readout", SB._euler_rows)
    base, params, e0, tq, _ = _campaign(a.preset, a.n, a.seed)
    names = ("setup", "control ticks", "physics kernel", "euler readout", "other")
    parts: dict[str, list[float]] = {k: [] for k in names}
    walls = []
    for r in range(a.runs + 1):
        for k in names:
            acc[k] = 0.0
        t0 = time.perf_counter()
        design = ControlDesign.from_sim_params(base, ts_s=a.ts)
        bfc = BatchFlightControl(design, Geometry.from_sim_params(base), a.n, a.controller)
        sim = SB.BatchSimulation(params, a.n)
        sim.reset((0.0, 0.0, -10.0), (1.0, 0.0, 0.0), e0, on_ground=False, motors_at_hover=True)
        sim.set_disturbance_torque(tq)
        sp = Setpoint((0.0, 0.0, 0.0), altitude_m=10.0)
        w, alpha = np.zeros((a.n, 3)), np.zeros(a.n)
        acc["setup"] = time.perf_counter() - t0
        n_sub = round(a.ts / 0.005)
        eul, ground = [], []
        for k in range(round(a.duration / a.ts)):
            t1 = time.perf_counter()
            e, om = sim.euler_rad, sim.omega_body_rad_s
            h, climb = -sim.position_ned_m[:, 2], -sim.velocity_ned_m_s[:, 2]
            if k == 0:
                bfc.reset(e, om, h, climb, sp=sp)
            bfc.step(e, om, h, climb, sp)
            bfc.rotor_commands(w, alpha)
            acc["control ticks"] += time.perf_counter() - t1
            _, ek, gk = sim.step_recorded(w, alpha, 0.005, n_sub)
            eul.append(ek)
            ground.append(gk)
        np.degrees(np.concatenate(eul))
        np.concatenate(ground)
        wall = time.perf_counter() - t0
        acc["other"] = wall - sum(acc[k] for k in names[:-1])
        if r:  # the first run warms
            walls.append(wall)
            for k in names:
                parts[k].append(acc[k])
    print(
        f"batched fly, {a.controller}, {a.preset} preset, N = {a.n}, {a.duration:g} s at "
        f"Ts {a.ts:g} s, recording every 5 ms; median of {a.runs} runs: "
        f"{statistics.median(walls) * 1e3:.1f} ms"
    )
    total = statistics.median(walls)
    for k, v in parts.items():
        m = statistics.median(v)
        print(f"  {k:15s} {m * 1e3:8.1f} ms  {100 * m / total:5.1f} %")
    print("  (control ticks include the state readout; other: step_recorded's checks, input")
    print("  writes, rollback copies and ground readout, and the loop)")
    print(f"  load average: {load()}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("fly", "cli", "profile"))
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--controller", default="fhybrid")
    ap.add_argument("--integral", action="store_true")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--preset", choices=("paper", "realistic"), default="paper")
    ap.add_argument("--ts", type=float, default=None, help="default 0.2 (paper), 0.01 (realistic)")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--base", action="append", default=[], help="another checkout (cli mode)")
    a = ap.parse_args()
    if a.ts is None:
        a.ts = 0.2 if a.preset == "paper" else 0.01
    {"fly": bench_fly, "cli": bench_cli, "profile": bench_profile}[a.mode](a)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
