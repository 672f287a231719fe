"""FlightControl's compiled sample gives exactly the recorded golden samples, for every option.

The per-sample arithmetic (controller, tilt compensation, decoupling feedforward, both
allocations, servo model) runs in one numba kernel for speed. Its oracle is recorded data, not
a code copy: ``golden/flight_kernel.npz`` (``python -m tests.control.record_flight_golden``;
first recorded from the Python form of the sample the kernel replaced, bit for bit equal). Same
design, same inputs: every Actuation field and every internal must equal the recording, and
refused inputs must leave the state untouched.

"Equal" is bit for bit for the PID, which uses no linear algebra. The RST designs (the
Diophantine's ``np.linalg.solve``, and the adaptive RST's re-solve with ``det``/``inv`` in the
kernel) go through OpenBLAS/LAPACK, whose kernels are picked per CPU at run time: on the
machine that recorded the file every case is bit for bit equal, on an AMD EPYC (OpenBLAS's
Haswell/Zen kernels) the same code differs in the last bits of the design, up to 3e-8 relative
in the samples of F-Hybrid and RST and 7.5e-5 in those of the adaptive RST (it identifies
nonsense here and amplifies them). Those are compared within :data:`RTOL`; a change of the
sample's arithmetic moves them by far more. (Within one machine everything stays bit for bit:
tests/control/test_batch_flight.py and the speedup determinism tests compare two runs there.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint
from simulator import load_params
from tests.control import record_flight_golden as golden

RERECORD = (
    "a deliberate change of the sample re-records it: "
    ".venv/bin/python -m tests.control.record_flight_golden (and says so in the commit)"
)


#: Relative tolerance per controller against a recording made on another CPU (see above).
RTOL = {"pid": 0.0, "fhybrid": 1e-6, "rst": 1e-6, "arst": 1e-3}
ATOL = 1e-12  # rad/s, rad, N m, N: far below anything physical


def _differ(now: np.ndarray, want: np.ndarray, rtol: float) -> np.ndarray:
    """Indices of the rows (or values) of ``now`` that are not ``want`` within ``rtol``
    (``rtol`` 0: bit for bit, NaN equal to NaN)."""
    now, want = np.atleast_2d(now), np.atleast_2d(want)
    if rtol == 0.0:
        ok = (now == want) | (np.isnan(now) & np.isnan(want))
    else:
        ok = np.isclose(now, want, rtol=rtol, atol=ATOL, equal_nan=True)
    return np.flatnonzero(~np.all(ok, axis=1))


@pytest.fixture(scope="module")
def recorded():
    return np.load(golden.GOLDEN)


@pytest.mark.parametrize("preset", golden.PRESETS)
@pytest.mark.parametrize("controller", golden.CONTROLLERS)
@pytest.mark.parametrize("options", golden.OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_compiled_sample_is_bit_identical_to_the_recording(recorded, preset, controller, options):
    p = load_params(preset)
    geo = Geometry.from_sim_params(p)
    assert geo.rotor_inertia_kg_m2 > 0.0 and geo.servo_tau_s > 0.0  # every term is exercised
    name = golden.case_name(preset, controller, options)
    rows, internals = golden.run_case(preset, controller, options)
    want = recorded[f"{name}/samples"]
    rtol = RTOL[controller]
    differ = _differ(rows, want, rtol)
    assert not len(differ), (
        f"{name}: sample {differ[0]} differs (w_ref 3, alpha, torque 3, thrust, saturated):\n"
        f"  now      {rows[differ[0]].tolist()}\n  recorded {want[differ[0]].tolist()}\n" + RERECORD
    )
    keys = sorted(internals)
    assert keys == list(recorded[f"{name}/internal_names"]), RERECORD
    values = np.array([internals[k] for k in keys])
    assert not len(_differ(values, recorded[f"{name}/internal_values"], rtol)), RERECORD
    saturated = int(rows[:, 8].sum())
    assert saturated > 0  # the saturation branches were compared
    if controller in ("fhybrid", "rst"):
        # ... and the free ones (ARST, fed measurements that do not answer its commands,
        # identifies nonsense and saturates throughout, and the PID's rate loop answers these
        # random 0.3 rad/s rates with full torque; the closed-loop golden trajectories of
        # benchmarks/golden_trajectory.py and tests/control/test_pid.py cover free samples)
        assert saturated < golden.SAMPLES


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
