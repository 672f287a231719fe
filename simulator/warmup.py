"""Compile every physics kernel into numba's on-disk cache ahead of time.

    python -m simulator.warmup

A fresh checkout compiles the kernels on first use (several seconds, see
benchmarks/bench_physics.py); after this has run once, importing and stepping a Simulation
takes about half a second. Setup scripts can call it so the emulator's first start is fast.
"""

from __future__ import annotations

import sys
import time


def warm() -> float:
    """Run every kernel once (fast and reference integrators, batch, outputs); returns the
    wall time it took [s]."""
    t0 = time.perf_counter()
    import numpy as np

    from simulator import Simulation, hover_trim, load_params
    from simulator import layout as L
    from simulator.batch import BatchSimulation
    from simulator.kernel import derivative

    for overrides in ({}, {"integrator": "rk4", "physics_dt_s": 1e-4}):
        p = load_params("realistic", overrides=overrides)
        t = hover_trim(p)
        sim = Simulation(p, seed=0)
        sim.reset(
            (0.0, 0.0, -10.0), euler_rad=(t.roll_rad, 0, 0), on_ground=False, motors_at_hover=True
        )
        sim.step(t.w_rad_s, t.alpha_rad, 0.01)
        sim.truth()
        sim.sensors()
    b = BatchSimulation(load_params("realistic"), 2)
    b.step(np.zeros((2, 3)), np.zeros(2), 0.001)
    b.euler_rad  # noqa: B018 - compiles the Euler readout
    dx = np.empty(L.NX)
    derivative(sim.state_vector(), sim.input_vector(), b._p[0], dx)
    return time.perf_counter() - t0


def main() -> int:
    """Entry point of python -m simulator.warmup."""
    print(f"simulator kernels ready in {warm():.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
