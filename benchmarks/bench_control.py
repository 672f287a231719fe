"""Cost of the control hot path on this machine (prints figures; asserts nothing).

    .venv/bin/python benchmarks/bench_control.py

Measures: one F-Hybrid step for all four channels (phi, theta, psi, h), one ARST step, one
fuzzy-surface lookup, skfuzzy's compute() for the same supervisor (and the speed-up), one
allocation, and one FlightControl.step (controller + decoupling + allocation) per controller.
"""

from __future__ import annotations

import math
import time

import numpy as np

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint, fuzzy
from autopilot.control.allocation import allocate_kernel
from autopilot.control.controllers import make_controller


def per_call(fn, n: int, repeat: int = 5) -> float:
    """Best-of-repeat mean seconds per call."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    design = ControlDesign.from_vehicle(
        0.9, (0.0115, 0.0115, 0.0215), 0.027, ts_s=0.01, tau_yaw_s=0.05
    )
    geo = Geometry(0.305, 1.1e-5, 1.8e-7, 850.0, math.radians(60), 7.5e-5, 0.05)
    rng = np.random.default_rng(0)
    ys = rng.normal(0, 0.02, (1024, 4))
    uc = np.zeros(4)
    print(f"{'item':44s} {'cost':>12s}")
    for name in ("fhybrid", "arst"):
        ctrl = make_controller(name, design)
        ctrl.reset(np.zeros(4))
        i = [0]

        def step(ctrl=ctrl, i=i):
            ctrl.step(ys[i[0] & 1023], uc)
            i[0] += 1

        step()
        t = per_call(step, 20000)
        print(f"{name + ' step, 4 channels':44s} {t * 1e6:9.2f} us")
    s = fuzzy.load_surface()
    out = np.empty(3)
    es = rng.uniform(-10, 10, 1024)
    ds = rng.uniform(-5, 5, 1024)
    j = [0]

    def look():
        k = j[0] & 1023
        fuzzy.lookup_gains(s.gains, s.e0, s.e_step, s.d0, s.d_step, es[k], ds[k], out)
        j[0] += 1

    look()
    t_lut = per_call(look, 50000)
    print(f"{'fuzzy lookup (numba kernel, from Python)':44s} {t_lut * 1e6:9.2f} us")
    t_lut_m = per_call(lambda: s.lookup(1.0, 0.5), 20000)
    print(f"{'fuzzy lookup (FuzzySurface.lookup method)':44s} {t_lut_m * 1e6:9.2f} us")
    from skfuzzy import control as ctrl_mod

    sim = ctrl_mod.ControlSystemSimulation(fuzzy.build_system(), cache=False)
    k = [0]

    def direct():
        sim.input["e"] = float(es[k[0] & 1023])
        sim.input["de"] = float(ds[k[0] & 1023])
        sim.compute()
        k[0] += 1

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        t_sk = per_call(direct, 40, repeat=3)
    print(f"{'skfuzzy ControlSystemSimulation.compute()':44s} {t_sk * 1e3:9.2f} ms")
    print(f"{'  speed-up of the lookup over compute()':44s} {t_sk / t_lut:9.0f} x")
    g = geo.packed()
    buf = np.empty(9)
    t_al = per_call(lambda: allocate_kernel(8.8, 0.01, -0.02, 0.005, g, 0.05, 0.0, buf), 50000)
    print(f"{'allocation kernel':44s} {t_al * 1e6:9.2f} us")
    m = Measurement((0.01, -0.02, 0.3), (0.05, -0.02, 0.01), 5.0, 0.0)
    sp = Setpoint((0.0, 0.0, 0.3), altitude_m=5.0)
    for name in ("fhybrid", "arst"):
        fc = FlightControl(design, geo, controller=name)
        fc.reset(m)
        fc.step(m, sp)
        t = per_call(lambda fc=fc: fc.step(m, sp), 20000)
        print(f"{'FlightControl.step (' + name + ')':44s} {t * 1e6:9.2f} us")


if __name__ == "__main__":
    main()
