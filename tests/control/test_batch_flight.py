"""BatchFlightControl: every row is a FlightControl, bit for bit, and refused rows die alone.

The oracle is FlightControl itself (whose compiled sample tests/control/test_flight_kernel.py
pins to recorded data): the same design, the same per-vehicle inputs, sample after sample,
must give exactly the same commands, torques, thrust and saturation flags.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint
from autopilot.control.batch import BatchFlightControl
from autopilot.control.flight import R_N
from simulator import load_params

N = 4
STEPS = 12


def _setup(preset: str, integral: bool):
    p = load_params(preset)
    ts = 0.2 if preset == "paper" else 0.01
    return ControlDesign.from_sim_params(p, ts_s=ts, integral=integral), Geometry.from_sim_params(p)


def _inputs(rng, k: int):
    """Per-vehicle measurements of sample k: small random attitudes, rates, heights."""
    e = rng.normal(0.0, 0.05, (N, 3)) + 0.01 * k
    om = rng.normal(0.0, 0.3, (N, 3))
    h = 10.0 + rng.normal(0.0, 0.2, N)
    climb = rng.normal(0.0, 0.3, N)
    return e, om, h, climb


def _reference(fcs, e, om, h, climb, sp, dead, first, reset_sp):
    """One sample of per-vehicle FlightControls as research.sweep flew them (reset first
    to ``reset_sp`` if ``first``): result rows (w_ref 3, alpha, torque 3, thrust, saturated),
    NaN for a refused vehicle."""
    out = np.full((N, R_N), np.nan)
    for i, fc in enumerate(fcs):
        if dead[i]:
            continue
        meas = Measurement(e[i], om[i], float(h[i]), float(climb[i]))
        if first:
            fc.reset(meas, sp=reset_sp)
        try:
            act = fc.step(meas, sp)
        except ValueError:
            dead[i] = True
            continue
        out[i, :3] = act.w_ref_rad_s
        out[i, 3] = act.alpha_rad
        out[i, 4:7] = act.torque_nm
        out[i, 7] = act.thrust_n
        out[i, 8] = 1.0 if act.saturated else 0.0
    return out


@pytest.mark.parametrize("preset", ["paper", "realistic"])
@pytest.mark.parametrize(
    ("controller", "integral"),
    [(c, i) for c in ("fhybrid", "rst", "arst") for i in (False, True)] + [("pid", False)],
)  # the PID has its own integrator (no integral design option)
def test_rows_are_flight_controls_bit_for_bit(preset, controller, integral):
    design, geo = _setup(preset, integral)
    fcs = [FlightControl(design, geo, controller=controller) for _ in range(N)]
    batch = BatchFlightControl(design, geo, N, controller=controller)
    rng = np.random.default_rng(7)
    dead = np.zeros(N, dtype=bool)
    sp = Setpoint((0.02, -0.01, 0.05), altitude_m=10.0)
    w = np.zeros((N, 3))
    alpha = np.zeros(N)
    for k in range(STEPS):
        e, om, h, climb = _inputs(rng, k)
        if k == 5:
            om[1, 2] = math.nan  # vehicle 1 refused from here on
        if k == 8:
            e[3, 0] = math.inf  # and vehicle 3
        want = _reference(fcs, e, om, h, climb, sp, dead, k == 0, sp)
        if k == 0:
            batch.reset(e, om, h, climb, sp=sp)
        stepped = batch.step(e, om, h, climb, sp)
        assert np.array_equal(stepped, ~dead)
        assert np.array_equal(~batch.alive, dead)
        got = batch.results()
        alive = ~dead
        assert np.array_equal(got[alive], want[alive]), f"sample {k}"
        batch.rotor_commands(w, alpha)
        assert np.array_equal(w[alive], want[alive, :3]) and np.all(w[dead] == 0.0)
    assert dead.tolist() == [False, True, False, True]
    for i in (0, 2):
        assert batch.steps[i] == fcs[i].steps == STEPS
        assert batch.saturated_steps[i] == fcs[i].saturated_steps
    assert batch.steps[1] == 5 and batch.steps[3] == 8


@pytest.mark.parametrize("controller", ["fhybrid", "arst"])
def test_options_and_frozen_adaptation_match(controller):
    """No decoupling (the rates are then not read, and a NaN rate is not a refusal), the
    servo split, the tail-gyro option, and frozen adaptation."""
    design, geo = _setup("realistic", False)
    opts = {"decouple": False, "servo_split": True, "tail_gyro_yaw": True}
    fcs = [FlightControl(design, geo, controller=controller, **opts) for _ in range(N)]
    batch = BatchFlightControl(design, geo, N, controller=controller, **opts)
    rng = np.random.default_rng(3)
    dead = np.zeros(N, dtype=bool)
    sp = Setpoint((0.0, 0.0, 0.0), altitude_m=None)  # hold each vehicle's height target
    for k in range(STEPS):
        e, om, h, climb = _inputs(rng, k)
        om[2] = math.nan
        if k == 6:
            for fc in fcs:
                fc.freeze_adaptation(True)
            batch.freeze_adaptation(True)
        want = _reference(fcs, e, om, h, climb, sp, dead, k == 0, None)
        if k == 0:
            batch.reset(e, om, h, climb)  # no setpoint: the current attitude and height
        batch.step(e, om, h, climb, sp)
        assert not dead.any() and batch.alive.all()
        assert np.array_equal(batch.results(), want), f"sample {k}"


def test_bad_input_refused():
    design, geo = _setup("paper", False)
    batch = BatchFlightControl(design, geo, 2)
    z3, z1 = np.zeros((2, 3)), np.zeros(2)
    with pytest.raises(ValueError, match="shape"):
        batch.step(np.zeros((3, 3)), z3, z1, z1, Setpoint((0, 0, 0)))
    with pytest.raises(ValueError, match="attitude and altitude"):
        batch.step(z3, z3, z1, z1, Setpoint((0, 0, 0), thrust_n=5.0))
    with pytest.raises(ValueError, match="not finite"):
        batch.step(z3, z3, z1, z1, Setpoint((0, math.nan, 0)))
    bad = z3.copy()
    bad[1, 1] = math.nan
    with pytest.raises(ValueError, match="vehicle 1"):
        batch.reset(bad, z3, z1, z1)
    with pytest.raises(ValueError, match="positive integer"):
        BatchFlightControl(design, geo, 0)
