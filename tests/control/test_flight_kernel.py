"""FlightControl's compiled sample gives exactly what its Python form gave, for every option.

The per-sample arithmetic (controller, tilt compensation, decoupling feedforward, both
allocations, servo model) runs in one numba kernel for speed; the Python version it replaced is
kept as an oracle in reference_flight.py. Same design, same inputs: every Actuation field and
every internal must be equal bit for bit, and refused inputs must leave the state untouched.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint
from simulator import load_params
from tests.control.reference_flight import ReferenceFlightControl


def _inputs(rng: np.random.Generator, n: int):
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


OPTIONS = [
    {},
    {"decouple": False},
    {"tail_gyro_yaw": True},
    {"servo_split": True},
    {"servo_split": True, "tail_gyro_yaw": True},
]


@pytest.mark.parametrize("preset", ["realistic", "paper"])
@pytest.mark.parametrize("controller", ["fhybrid", "arst", "rst", "pid"])
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_compiled_sample_is_bit_identical_to_the_python_one(preset, controller, options):
    p = load_params(preset)
    design = ControlDesign.from_sim_params(p, ts_s=0.01)
    geo = Geometry.from_sim_params(p)
    assert geo.rotor_inertia_kg_m2 > 0.0 and geo.servo_tau_s > 0.0  # every term is exercised
    fc = FlightControl(design, geo, controller=controller, **options)
    ref = ReferenceFlightControl(design, geo, controller=controller, **options)
    m0 = Measurement((0.0, 0.0, 0.3), (0.0, 0.0, 0.0), 2.0, 0.0)
    fc.reset(m0, alpha_rad=0.05)
    ref.reset(m0, alpha_rad=0.05)
    saturated = 0
    for k, meas, sp in _inputs(np.random.default_rng(3), 400):
        if k == 150:
            fc.freeze_adaptation(True)
            ref.freeze_adaptation(True)
        if k == 250:
            fc.freeze_adaptation(False)
            ref.freeze_adaptation(False)
        a = fc.step(meas, sp)
        b = ref.step(meas, sp)
        assert np.array_equal(a.w_ref_rad_s, b.w_ref_rad_s), k
        assert a.alpha_rad == b.alpha_rad, k
        assert np.array_equal(a.torque_nm, b.torque_nm), k
        assert a.thrust_n == b.thrust_n, k
        assert a.saturated == b.saturated, k
        saturated += a.saturated
    assert fc.internals() == ref.internals()
    assert saturated > 0  # the saturation branches were compared
    if controller in ("fhybrid", "rst"):
        # ... and the free ones (ARST, fed measurements that do not answer its commands,
        # identifies nonsense and saturates throughout, and the PID's rate loop answers these
        # random 0.3 rad/s rates with full torque; the closed-loop golden trajectories of
        # benchmarks/golden_trajectory.py and tests/control/test_pid.py cover free samples)
        assert saturated < 400


def test_actuations_stay_valid_after_later_samples():
    """Each Actuation owns its arrays: the next sample does not overwrite a kept one."""
    p = load_params("realistic")
    fc = FlightControl(ControlDesign.from_sim_params(p), Geometry.from_sim_params(p))
    m = Measurement((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 0.0)
    first = fc.step(m, Setpoint((0.2, 0.0, 0.0), altitude_m=3.0))
    kept = (first.w_ref_rad_s.copy(), first.torque_nm.copy())
    fc.step(m, Setpoint((-0.3, 0.1, 0.5), thrust_n=2.0))
    assert np.array_equal(first.w_ref_rad_s, kept[0])
    assert np.array_equal(first.torque_nm, kept[1])


@pytest.mark.parametrize(
    "meas, sp",
    [
        (Measurement((0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), 1.0, 0.0), Setpoint((0, 0, 0))),
        (Measurement((0.0, math.inf, 0.0), (0.0, 0.0, 0.0), 1.0, 0.0), Setpoint((0, 0, 0))),
        (Measurement((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 0.0), Setpoint((0, 0, math.nan))),
        (
            Measurement((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 0.0),
            Setpoint((0, 0, 0), yaw_rate_rad_s=math.inf),
        ),
    ],
)
def test_a_refused_sample_changes_nothing(meas, sp):
    """A NaN rate (checked before the controller runs) or a NaN yaw target is refused with
    ValueError, and the next good sample gives what it would have given without the bad one."""
    p = load_params("realistic")
    design = ControlDesign.from_sim_params(p)
    geo = Geometry.from_sim_params(p)
    good = Measurement((0.05, -0.02, 0.1), (0.3, -0.2, 0.1), 1.5, 0.0)
    sp_good = Setpoint((0.1, 0.0, 0.2), altitude_m=2.0)
    fc = FlightControl(design, geo)
    clean = FlightControl(design, geo)
    for c in (fc, clean):
        c.reset(good)
        c.step(good, sp_good)
    with pytest.raises(ValueError, match="not finite"):
        fc.step(meas, sp)
    a = fc.step(good, Setpoint((0.1, 0.0, 0.2), yaw_rate_rad_s=0.3))
    b = clean.step(good, Setpoint((0.1, 0.0, 0.2), yaw_rate_rad_s=0.3))
    assert np.array_equal(a.w_ref_rad_s, b.w_ref_rad_s) and a.alpha_rad == b.alpha_rad
    assert fc.internals() == clean.internals()
