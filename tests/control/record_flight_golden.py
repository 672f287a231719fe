"""Record the golden samples of FlightControl that tests/control/test_flight_kernel.py checks.

    .venv/bin/python -m tests.control.record_flight_golden          # golden/flight_kernel.npz
    .venv/bin/python -m tests.control.record_flight_golden --check  # exit 1 if it would change

For every preset x controller x option set, 400 samples of varied inputs (attitude and altitude
targets, held altitude, yaw rate, direct thrust, jolts beyond the tilt cap with fast rates, the
adaptation frozen from sample 150 to 250): every Actuation field and, at the end, every
internal. The first recording was made from the Python form of the sample (the oracle the
compiled kernel replaced, once kept as a code copy in reference_flight.py) and equalled the
compiled one bit for bit. A deliberate change of what a sample computes re-records this file and
says so in its commit.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint

GOLDEN = Path(__file__).resolve().parent / "golden" / "flight_kernel.npz"
PRESETS = ("realistic", "paper")
CONTROLLERS = ("fhybrid", "arst", "rst", "pid")
OPTIONS: tuple[dict[str, bool], ...] = (
    {},
    {"decouple": False},
    {"tail_gyro_yaw": True},
    {"servo_split": True},
    {"servo_split": True, "tail_gyro_yaw": True},
)
SAMPLES = 400
SEED = 3


def case_name(preset: str, controller: str, options: dict[str, bool]) -> str:
    return f"{preset}-{controller}-{','.join(options) or 'default'}"


def inputs(rng: np.random.Generator, n: int) -> Iterator[tuple[int, Measurement, Setpoint]]:
    """A varied run: attitude and altitude targets, held altitude, yaw-rate, direct thrust
    (and back to the altitude loop), with tilts up to ~70 deg (the tilt cap) and fast rates
    (large feedforward, saturation)."""
    alt = 2.0
    euler = np.array([0.0, 0.0, 0.3])
    for k in range(n):
        euler = np.clip(euler + rng.normal(0.0, 0.01, 3), -0.4, 0.4) * (1.0, 1.0, 1.0)
        rates = rng.normal(0.0, 0.3, 3)
        e = euler.copy()
        if k % 37 == 0:  # a jolt: beyond the tilt cap, fast rates (saturation)
            e[:2] = rng.uniform(-1.2, 1.2, 2)
            rates = rng.normal(0.0, 5.0, 3)
        alt += rng.normal(0.0, 0.01)
        meas = Measurement(e, rates, alt, 0.0)
        phase = (k // 25) % 5
        e_sp = tuple(float(v) for v in rng.uniform(-0.1, 0.1, 3))
        if phase == 0:
            sp = Setpoint(e_sp, altitude_m=float(alt + rng.uniform(-1, 1)))
        elif phase == 1:
            sp = Setpoint(e_sp)  # hold the last altitude target
        elif phase == 2:
            sp = Setpoint(e_sp, yaw_rate_rad_s=float(rng.uniform(-2, 2)))
        elif phase == 3:
            sp = Setpoint(e_sp, thrust_n=float(rng.uniform(0.0, 30.0)))
        else:
            sp = Setpoint(e_sp, yaw_rate_rad_s=0.5)  # back from direct thrust
        yield k, meas, sp


def run_case(
    preset: str, controller: str, options: dict[str, bool]
) -> tuple[np.ndarray, dict[str, float]]:
    """One case: rows (w_ref 3, alpha, torque 3, thrust, saturated) and the final internals."""
    from simulator import load_params  # the nominal airframe the design is made for

    p = load_params(preset)
    design = ControlDesign.from_sim_params(p, ts_s=0.01)
    geo = Geometry.from_sim_params(p)
    fc = FlightControl(design, geo, controller=controller, **options)
    fc.reset(Measurement((0.0, 0.0, 0.3), (0.0, 0.0, 0.0), 2.0, 0.0), alpha_rad=0.05)
    rows = np.empty((SAMPLES, 9))
    for k, meas, sp in inputs(np.random.default_rng(SEED), SAMPLES):
        if k == 150:
            fc.freeze_adaptation(True)
        if k == 250:
            fc.freeze_adaptation(False)
        a = fc.step(meas, sp)
        rows[k, 0:3] = a.w_ref_rad_s
        rows[k, 3] = a.alpha_rad
        rows[k, 4:7] = a.torque_nm
        rows[k, 7] = a.thrust_n
        rows[k, 8] = float(a.saturated)
    return rows, fc.internals()


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for preset in PRESETS:
        for controller in CONTROLLERS:
            for options in OPTIONS:
                name = case_name(preset, controller, options)
                rows, internals = run_case(preset, controller, options)
                keys = sorted(internals)
                out[f"{name}/samples"] = rows
                out[f"{name}/internal_names"] = np.array(keys)
                out[f"{name}/internal_values"] = np.array([internals[k] for k in keys])
    return out


def main(argv: list[str]) -> int:
    data = record()
    if "--check" in argv:
        old = np.load(GOLDEN)
        same = sorted(old.files) == sorted(data) and all(
            np.array_equal(old[k], v) for k, v in data.items()
        )
        print("golden samples unchanged" if same else "golden samples differ")
        return 0 if same else 1
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(GOLDEN, **data)
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size} bytes, {len(data) // 3} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
