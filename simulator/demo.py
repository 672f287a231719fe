"""trirotor-sim-demo: open-loop scenarios of the physics model, printed as a table.

No controller runs here: the rotors and tail are held at fixed commands, so what you see is the
plant itself. ``hover`` starts airborne at the full hover trim (rotor speeds, tail tilt and the
trim roll) and stays put; ``takeoff`` spins up on the ground to 4 % above the hover speeds,
lifts off and climbs; ``motor-loss`` is the hover with rotor 1 at 70 % thrust from t = 1 s, so
the craft rolls left (the paper's Sec 3.1 roll mechanism) and falls away.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from simulator import ParamsError, Simulation, hover_trim, load_params

SCENARIOS = ("hover", "takeoff", "motor-loss")


def _row(sim: Simulation) -> str:
    t = sim.truth()
    e = np.degrees(t.euler_rad)
    w = t.rotor_speed_rad_s
    return (
        f"{t.time_s:6.2f} {t.altitude_m:8.3f} {-t.velocity_ned_m_s[2]:7.3f} "
        f"{t.position_ned_m[0]:7.3f} {t.position_ned_m[1]:7.3f} "
        f"{e[0]:7.2f} {e[1]:7.2f} {e[2]:7.2f} "
        f"{w[0]:6.1f} {w[1]:6.1f} {w[2]:6.1f} "
        f"{math.degrees(t.alpha_rad):6.2f} {t.battery_voltage_v:6.2f} {t.battery_current_a:6.2f} "
        f"{'yes' if t.on_ground else 'no':>6}"
    )


HEADER = (
    "   t_s    alt_m  climb    n_m     e_m    roll    pitch    yaw     w1     w2     w3 "
    "alpha   Vbat   Ibat ground"
)


def run(
    preset: str, scenario: str, duration_s: float, params_path: str | None, out=sys.stdout
) -> int:
    """Run one open-loop scenario and print it as a table to out; returns the exit code."""
    p = load_params(preset, path=params_path)
    trim = hover_trim(p)
    sim = Simulation(p, seed=0, noise=False)
    w_cmd = trim.w_rad_s.copy()
    if scenario == "takeoff":
        sim.reset(on_ground=True)
        w_cmd = trim.w_rad_s * 1.04
    else:
        sim.reset(
            position_ned_m=(0.0, 0.0, -10.0),
            euler_rad=(trim.roll_rad, 0.0, 0.0),
            on_ground=False,
            motors_at_hover=True,
        )
    print(
        f"# preset {p.name}: m {p.mass_kg} kg, I {p.inertia_kg_m2} kg m^2, l {p.arm_length_m} m; "
        f"hover trim w {np.round(trim.w_rad_s, 1).tolist()} rad/s, "
        f"alpha {math.degrees(trim.alpha_rad):.2f} deg, "
        f"roll {math.degrees(trim.roll_rad):.2f} deg; "
        f"tau_m {p.motor_time_constant_s * 1e3:.1f} ms",
        file=out,
    )
    print(f"# scenario {scenario}, open loop (no controller), {duration_s:g} s", file=out)
    print(HEADER, file=out)
    dt = 0.01
    n = round(duration_s / dt)
    every = max(1, round(0.25 / dt))
    print(_row(sim), file=out)
    for k in range(1, n + 1):
        if scenario == "motor-loss" and abs(sim.time_s - 1.0) < 0.5 * dt:
            sim.set_motor_efficiency(0, 0.7)
            print("# rotor 1 now at 70 % thrust", file=out)
        sim.step(w_cmd, trim.alpha_rad, dt)
        if k % every == 0:
            print(_row(sim), file=out)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (trirotor-sim-demo); returns the exit code."""
    ap = argparse.ArgumentParser(prog="trirotor-sim-demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="realistic", choices=("realistic", "paper"))
    ap.add_argument("--scenario", default="hover", choices=SCENARIOS)
    ap.add_argument("--duration", type=float, default=3.0, help="simulated seconds (default 3)")
    ap.add_argument("--params", default=None, help="TOML file overriding the preset")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.duration) and 0.0 < a.duration <= 3600.0):
        ap.error("--duration must be in (0, 3600] s")
    try:
        return run(a.preset, a.scenario, a.duration, a.params)
    except (ParamsError, ValueError) as e:
        print(f"trirotor-sim-demo: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
