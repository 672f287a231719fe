"""The integral design's observer pair at Ts = 0.2 s (docs/CONTROL.md, "Integral action at
Ts = 0.2 s"): margins, the uncertainty set's worst closed-loop radius and the torque rejection
for each choice of ``A0 = (q - e^{-p0 Ts})^2`` (and the first pass's deadbeat ``q^2``).

    .venv/bin/python benchmarks/integral_observer_scan.py [--preset paper] [--ts 0.2]

Per attitude axis of the nominal preset: phase / gain margin and Ms of the nominal loop (loop
broken at the plant input, research.margins), the largest closed-loop radius over the vertex
plants (gain x{0.7, 1, 1.45}, actuator lag x{0.5, 1, 2}: ControlDesign's robust ranges), and
the mean |angle| over 4.5-5 s after a 0.005 N m input-torque step, on the nominal plant and on
the worst vertex (linear, sampled).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy import signal

from autopilot.control.design import ControlDesign
from autopilot.control.polynomials import zoh_axis_model
from research.margins import rst_margins, rst_spectral_radius

TORQUE_NM = 0.005


def _torque_error(A, B, R, S, ts: float) -> float:
    """Mean |y| [deg] over 4.5-5 s after a TORQUE_NM step at the plant input (y/d = B R / Ac)."""
    n = round(5.0 / ts) + 1
    den = np.polyadd(np.polymul(A, R), np.polymul(B, S))
    _, y = signal.dlti(np.polymul(B, R), den, dt=ts).step(n=n)
    y = np.degrees(np.squeeze(y)) * TORQUE_NM
    t = np.arange(n) * ts
    return float(np.abs(y[t >= 4.5 - 1e-9]).mean())


def main(argv: list[str] | None = None) -> int:
    from simulator import load_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--ts", type=float, default=0.2)
    args = ap.parse_args(argv)
    p = load_params(args.preset)
    ts = args.ts
    choices: list[float | None] = [None, 6.0, 4.0, 3.0, 2.5, 2.0, 1.5]
    for p0 in choices:
        d = ControlDesign.from_sim_params(p, ts_s=ts, integral=True, integral_observer_rad_s=p0)
        if p0 is None and d.observer_rad_s is None:
            # the first pass's rule: the deadbeat observer squared
            d = d.with_(integral_observer_rad_s=1e9)
            label = "q^2 (deadbeat)"
        elif p0 is None:
            label = f"default {d.observer_rad_s:g}"
        else:
            label = f"{p0:g} rad/s"
        cells = []
        for ch in d.channels[:3]:
            tau = d.tau_yaw if ch.name == "psi" else d.tau_m_s
            m = rst_margins(ch.A, ch.B, ch.R, ch.S, ts)
            worst, err_worst = 0.0, 0.0
            for g in (*d.robust_gain_range, 1.0):
                for lag in (*d.robust_lag_range, 1.0):
                    Av, Bv = zoh_axis_model(ch.gain_k * g, tau * lag, ts)
                    rho = rst_spectral_radius(Av, Bv, ch.R, ch.S)
                    worst = max(worst, rho)
                    if rho < 1.0:
                        err_worst = max(err_worst, _torque_error(Av, Bv, ch.R, ch.S, ts))
                    else:
                        err_worst = math.inf
            err = _torque_error(ch.A, ch.B, ch.R, ch.S, ts)
            gm = m["gain_margin_db"]
            cells.append(
                f"{ch.name}: PM {m['phase_margin_deg']:.1f} GM "
                f"{'-' if gm is None else f'{gm:.1f}'} Ms {m['ms']:.2f} worst-vertex "
                f"{worst:.3f} err {err:.5f} (vertex {err_worst:.4f})"
            )
        print(f"{label:16s} " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
