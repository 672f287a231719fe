"""research.sweep.fly with the batched controllers is the per-vehicle flight, bit for bit.

``fly(..., batched=False)`` steps one FlightControl per vehicle (the sweep's path before the
batch); the default steps every vehicle in one compiled call per control tick
(autopilot.control.batch). Every output array must be equal, for every controller, with and
without integral action, and when a vehicle's samples are refused.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from research import sweep
from simulator.batch import BatchSimulation

CASES = [(c, i) for c in ("fhybrid", "rst", "arst") for i in (False, True)] + [
    ("pid", False),
    ("pid", True),  # "integral" is dropped for the PID (research.paper.INTEGRAL_CAPABLE)
]


def _fly(controller, integral, batched, n=3, seed=5, duration=1.2):
    base, params, e0, tq, _ = sweep.draw("paper", n, seed, sweep.Spread())
    dopts = {"integral": True} if integral else None
    return sweep.fly(
        controller, base, params, e0, tq, 0.2, duration, 0.005, design_options=dopts,
        batched=batched,
    )  # fmt: skip


def _assert_same(a, b):
    assert set(a) == set(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize(("controller", "integral"), CASES)
def test_batched_fly_is_the_per_vehicle_fly(controller, integral):
    a = _fly(controller, integral, batched=True)
    b = _fly(controller, integral, batched=False)
    _assert_same(a, b)
    assert not a["refused"].any()


@pytest.mark.parametrize("from_s", [0.0, 0.4])
@pytest.mark.parametrize("controller", ["fhybrid", "arst", "pid"])
def test_refused_vehicle_dies_alone_in_both_paths(monkeypatch, controller, from_s):
    """Vehicle 1's gyro reads NaN from ``from_s`` on: its samples are refused (in both
    paths), it gets zero rotor speed and falls; the others fly on exactly as before."""
    rates = BatchSimulation.omega_body_rad_s.fget

    def broken_gyro(self):
        om = rates(self)
        if self.time_s >= from_s - 1e-9:
            om[1] = math.nan
        return om

    clean = _fly(controller, False, batched=True)
    monkeypatch.setattr(BatchSimulation, "omega_body_rad_s", property(broken_gyro))
    a = _fly(controller, False, batched=True)
    b = _fly(controller, False, batched=False)
    _assert_same(a, b)
    assert a["refused"].tolist() == [False, True, False]
    keep = [0, 2]
    assert np.array_equal(a["euler_deg"][:, keep], clean["euler_deg"][:, keep])
    assert not np.array_equal(a["euler_deg"][:, 1], clean["euler_deg"][:, 1])
    summ, per = sweep.summarise(a)
    assert summ["crashed"] >= 1 and per[1]["crashed"]


def test_sweep_json_is_the_per_vehicle_sweep_json(tmp_path, monkeypatch):
    """trirotor-sweep (in this process) writes the same sweep.json with either path."""
    argv = ["--n", "3", "--seed", "2", "--duration", "1.0", "--workers", "0", "--integral"]
    assert sweep.main([*argv, "--out", str(tmp_path / "a")]) == 0
    fly = sweep.fly
    monkeypatch.setattr(sweep, "fly", lambda *a, **k: fly(*a, **k, batched=False))
    assert sweep.main([*argv, "--out", str(tmp_path / "b")]) == 0
    ja = json.loads((tmp_path / "a" / "sweep.json").read_text())
    jb = json.loads((tmp_path / "b" / "sweep.json").read_text())
    assert ja.pop("command").endswith("a") and jb.pop("command").endswith("b")
    assert ja == jb and set(ja["summary"]) == {"fhybrid", "arst", "rst", "pid"}
