"""The batch form gives the same result as N single runs."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import Simulation, hover_trim, load_params
from simulator.batch import BatchSimulation


def test_batch_equals_single_runs_bit_for_bit():
    base = load_params("realistic")
    plist = [
        base,
        base.replace(mass_kg=1.0),
        base.replace(**{"inertia_kg_m2": (0.014, 0.013, 0.025)}),
    ]
    n = len(plist)
    rng = np.random.default_rng(0)
    euler = rng.uniform(-0.1, 0.1, (n, 3))
    pos = np.array([[0.0, 0.0, -10.0]] * n)
    batch = BatchSimulation(plist, n, seed=1)
    batch.reset(position_ned_m=pos, euler_rad=euler, on_ground=False, motors_at_hover=True)
    batch.set_wind([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    singles = []
    for k, p in enumerate(plist):
        s = Simulation(p, noise=False)
        s.reset(position_ned_m=pos[k], euler_rad=euler[k], on_ground=False, motors_at_hover=True)
        s.set_wind([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]][k], 0.0)
        singles.append(s)
    w_ref = np.array([hover_trim(p).w_rad_s for p in plist])
    alpha = np.array([hover_trim(p).alpha_rad for p in plist])
    for step in range(100):
        w = w_ref * (1.0 + 0.01 * np.sin(0.1 * step + np.arange(3)))
        batch.step(w, alpha, 0.01)
        for k, s in enumerate(singles):
            s.step(w[k], alpha[k], 0.01)
    xs = batch.state_matrix()
    for k, s in enumerate(singles):
        np.testing.assert_array_equal(xs[k], s.state_vector())
    assert batch.time_s == pytest.approx(1.0)
    # the vehicles really differ: heavier one spins faster, winds carry them apart
    assert batch.rotor_speed_rad_s[1, 0] > batch.rotor_speed_rad_s[0, 0] + 10.0
    assert batch.position_ned_m[0, 0] > 0.1 and batch.position_ned_m[1, 1] > 0.1


def test_batch_refuses_bad_shapes_and_values():
    p = load_params("realistic")
    b = BatchSimulation(p, 4)
    with pytest.raises(ValueError, match="shape"):
        b.step(np.zeros((3, 3)), np.zeros(4), 0.01)
    with pytest.raises(ValueError, match="finite"):
        b.step(np.full((4, 3), np.nan), np.zeros(4), 0.01)
    with pytest.raises(ValueError, match="multiple"):
        b.step(np.zeros((4, 3)), np.zeros(4), 0.0015)
    with pytest.raises(ValueError, match="positive integer"):
        BatchSimulation(p, 0)
    with pytest.raises(ValueError, match="physics_dt_s"):
        BatchSimulation([p, p.replace(physics_dt_s=5e-4)], 2)
    assert np.all(b.on_ground)


def test_batch_faults_match_single_runs():
    p = load_params("realistic")
    t = hover_trim(p)
    b = BatchSimulation(p, 2)
    b.reset(position_ned_m=(0, 0, -10.0), on_ground=False, motors_at_hover=True)
    b.set_servo_stuck([0.2, np.nan])
    b.set_motor_efficiency([[1.0, 0.5, 1.0], [1.0, 1.0, 1.0]])
    b.set_disturbance_torque([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    w = np.tile(t.w_rad_s, (2, 1))
    b.step(w, np.array([-0.3, -0.3]), 0.5)
    s0 = Simulation(p, noise=False)
    s0.reset(position_ned_m=(0, 0, -10.0), on_ground=False, motors_at_hover=True)
    s0.set_servo_stuck(0.2)
    s0.set_motor_efficiency(1, 0.5)
    s0.step(t.w_rad_s, -0.3, 0.5)
    s1 = Simulation(p, noise=False)
    s1.reset(position_ned_m=(0, 0, -10.0), on_ground=False, motors_at_hover=True)
    s1.set_disturbance_torque((0.01, 0.0, 0.0))
    s1.step(t.w_rad_s, -0.3, 0.5)
    np.testing.assert_array_equal(b.state_matrix()[0], s0.state_vector())
    np.testing.assert_array_equal(b.state_matrix()[1], s1.state_vector())
    assert b.alpha_rad[0] == 0.2 and b.alpha_rad[1] != 0.2
    with pytest.raises(ValueError, match="servo limit"):
        b.set_servo_stuck([3.0, np.nan])
