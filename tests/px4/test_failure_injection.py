"""Failure injection at the sensor seam and in the plant (no MAVLink here)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot import failure_injection as fi
from autopilot.parameters import ParamStore
from autopilot.px4_params import register_params
from simulator import Simulation, load_params


@pytest.fixture
def setup():
    store = ParamStore()
    register_params(store)
    sim = Simulation(load_params("realistic"), seed=1, noise=True)
    sim.reset(on_ground=True)
    inj = fi.FailureInjector(sim, store, seed=3)
    inj.install()
    return store, sim, inj


def test_refused_until_enabled_and_unsupported_named(setup):
    store, _sim, inj = setup
    assert inj.inject(fi.GYRO, fi.OFF, 0)[0] == fi.DENIED
    store.set("SYS_FAILURE_EN", 1)
    assert inj.inject(fi.BATTERY, fi.OFF, 0)[0] == fi.UNSUPPORTED
    res, text = inj.inject(fi.MOTOR, fi.STUCK, 1)
    assert res == fi.UNSUPPORTED and "motor stuck" in text
    assert inj.inject(fi.GYRO, fi.DELAYED, 0)[0] == fi.UNSUPPORTED
    assert inj.inject(fi.GYRO, fi.OFF, 2)[0] == fi.DENIED  # one gyro only
    assert inj.inject(fi.MOTOR, fi.OFF, 4)[0] == fi.DENIED
    assert inj.inject(fi.GYRO, 9, 0)[0] == fi.DENIED


def test_sensor_faults_change_what_readers_see(setup):
    store, sim, inj = setup
    store.set("SYS_FAILURE_EN", 1)
    good = sim.sensors()
    assert inj.inject(fi.GYRO, fi.OFF, 0)[0] == fi.ACCEPTED
    assert np.all(sim.sensors().gyro_rad_s == 0.0)
    inj.inject(fi.GYRO, fi.OK, 0)
    assert np.any(sim.sensors().gyro_rad_s != 0.0)  # noise is back

    inj.inject(fi.BARO, fi.WRONG, 0)
    assert sim.sensors().baro_alt_m == pytest.approx(good.baro_alt_m + 20.0, abs=1.0)
    inj.inject(fi.BARO, fi.OK, 0)

    inj.inject(fi.ACCEL, fi.STUCK, 0)
    first = sim.sensors().accel_m_s2.copy()
    sim.step(np.zeros(3), 0.0, 0.01)
    assert np.array_equal(sim.sensors().accel_m_s2, first)
    inj.inject(fi.ACCEL, fi.GARBAGE, 0)
    assert np.abs(sim.sensors().accel_m_s2).max() > 20.0

    inj.inject(fi.GPS, fi.INTERMITTENT, 0)
    fixes = [sim.sensors().gps_fix for _ in range(4 * fi.INTERMITTENT_BLOCK)]
    assert 0 in fixes and 3 in fixes

    inj.inject(fi.MAG, fi.SLOW, 0)
    mags = [tuple(sim.sensors().mag_gauss) for _ in range(3 * fi.SLOW_DIVIDER)]
    assert 2 <= len(set(mags)) <= 4  # a new value every SLOW_DIVIDER samples


def test_motor_off_is_a_plant_fault(setup):
    store, sim, inj = setup
    store.set("SYS_FAILURE_EN", 1)
    assert inj.inject(fi.MOTOR, fi.OFF, 2)[0] == fi.ACCEPTED
    assert list(sim.motor_efficiency()) == [1.0, 0.0, 1.0]
    inj.inject(fi.MOTOR, fi.OK, 0)
    assert list(sim.motor_efficiency()) == [1.0, 1.0, 1.0]
    assert inj.inject(fi.SERVO, fi.STUCK, 0)[0] == fi.ACCEPTED
    assert inj.describe() == ["servo stuck"]


def test_garbage_is_reproducible_from_the_seed():
    def run():
        store = ParamStore()
        register_params(store)
        store.set("SYS_FAILURE_EN", 1)
        sim = Simulation(load_params("realistic"), seed=1, noise=False)
        sim.reset(on_ground=True)
        inj = fi.FailureInjector(sim, store, seed=5)
        inj.install()
        inj.inject(fi.GYRO, fi.GARBAGE, 0)
        return [sim.sensors().gyro_rad_s.copy() for _ in range(5)]

    assert all(np.array_equal(a, b) for a, b in zip(run(), run(), strict=True))
