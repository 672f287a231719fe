"""The seeded tumble of tests/autopilot/test_vehicle_robustness.py, per controller variant and
disturbance level: where the vehicle is when the loss-of-control monitor first trips, and how
the recovery ends (docs/CONTROL.md, "The seeded tumble").

The flight is the test's: realistic preset, noise-free, seed 0; arm in ALTCTL, climb 4 s at 0.9
stick, hold 2 s at 0.5; then a body-x disturbance torque until the first trip (at most 1 s),
off again, and 4 s more at 0.5 stick. Prints one line per (variant, torque): the trip count,
time, roll, pitch and roll rate at the first trip, the lowest and the last altitude.

    .venv/bin/python benchmarks/tumble_sensitivity.py [--torque 0.8,0.9,0.95,1.0]

Variants: ``robust`` (F-Hybrid as shipped), ``plain`` (F-Hybrid with the vertex projection,
leakage and dead zone off: the plain MIT rule of CONTROL_SPEC), ``rst`` (the fixed RST), and
each robust layer alone off. Simulated time only: the figures do not depend on the load.
"""

from __future__ import annotations

import argparse
import math

from autopilot.control import ControlDesign
from autopilot.core import FlightMode, Severity
from autopilot.parameters import ParamStore
from autopilot.sim_io import headless_flight
from autopilot.vehicle import ManualInput

PLAIN = {"adapt_robust": False, "adapt_leak": 0.0, "adapt_dead_zone": 0.0}
VARIANTS = {
    "robust": ({}, 0),
    "plain": (PLAIN, 0),
    "rst": ({}, 2),
    "no vertex projection": ({"adapt_robust": False}, 0),
    "no leakage": ({"adapt_leak": 0.0}, 0),
    "no dead zone": ({"adapt_dead_zone": 0.0}, 0),
}


def _with_design(overrides: dict):
    """Make every ControlDesign.from_sim_params (the vehicle's redesign) take ``overrides``."""
    orig = ControlDesign.__dict__["from_sim_params"].__func__

    def patched(cls, p, ts_s=0.01, **kw):
        return orig(cls, p, ts_s=ts_s, **{**kw, **overrides})

    ControlDesign.from_sim_params = classmethod(patched)
    return lambda: setattr(ControlDesign, "from_sim_params", classmethod(orig))


def tumble(controller: int, torque_nm: float) -> dict:
    store = ParamStore()
    store.set("CTL_TYPE", controller)
    events: list[tuple[int, str]] = []
    flight = headless_flight(
        "realistic", seed=0, store=store, notify=lambda s, t: events.append((s, t))
    )
    v, sim = flight.vehicle, flight.bridge.sim

    def sticks(throttle):
        return lambda t: v.set_manual_input(ManualInput(0.0, 0.0, 0.0, throttle, t))

    def trips():
        return [t for s, t in events if s == Severity.CRITICAL]

    flight.run(1.0)
    assert v.set_mode(FlightMode.ALTCTL).ok and v.arm().ok
    flight.run(4.0, sticks(0.9))
    flight.run(2.0, sticks(0.5))
    store.set("SIM_DIST_L", torque_nm)
    for _ in range(100):
        flight.run(0.01, sticks(0.5))
        if trips():
            break
    tr = sim.truth()
    first = {
        "t_s": flight.time_s,
        "roll_deg": math.degrees(tr.euler_rad[0]),
        "pitch_deg": math.degrees(tr.euler_rad[1]),
        "p_deg_s": math.degrees(tr.omega_body_rad_s[0]),
    }
    store.set("SIM_DIST_L", 0.0)
    low = math.inf
    for _ in range(40):
        flight.run(0.1, sticks(0.5))
        low = min(low, sim.truth().altitude_m)
    return {
        "trips": len(trips()),
        "first": first,
        "min_alt_m": low,
        "end_alt_m": sim.truth().altitude_m,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--torque", default="0.8,0.9,0.95,1.0", help="SIM_DIST_L levels [N m]")
    ap.add_argument("--variant", action="append", choices=sorted(VARIANTS), default=None)
    args = ap.parse_args(argv)
    for name in args.variant or list(VARIANTS):
        overrides, ctl = VARIANTS[name]
        restore = _with_design(overrides)
        try:
            for tq in (float(x) for x in args.torque.split(",")):
                r = tumble(ctl, tq)
                f = r["first"]
                print(
                    f"{name:22s} L {tq:.2f} N m: trips {r['trips']}, first at {f['t_s']:.2f} s "
                    f"roll {f['roll_deg']:.0f} deg pitch {f['pitch_deg']:.0f} deg "
                    f"p {f['p_deg_s']:.0f} deg/s; lowest {r['min_alt_m']:.2f} m, "
                    f"end {r['end_alt_m']:.2f} m",
                    flush=True,
                )
        finally:
            restore()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
