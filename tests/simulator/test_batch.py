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


def test_euler_readout_is_euler_from_quat_bit_for_bit():
    """BatchSimulation.euler_rad (one compiled call) gives frames.euler_from_quat's bits for
    every vehicle: random attitudes over several blocks, and attitudes at and near the pitch
    singularity (where the asin argument is clamped)."""
    from simulator import layout as L
    from simulator import vkernel as VK
    from simulator.frames import euler_from_quat

    rng = np.random.default_rng(11)
    n = 2 * VK.W + 7
    q = rng.normal(size=(n, 4))
    h = np.sqrt(0.5)
    q[:8] = [
        [h, 0.0, h, 0.0],
        [h, 0.0, -h, 0.0],
        [0.5, 0.5, 0.5, -0.5],
        [0.5, -0.5, 0.5, 0.5],
        [h, 1e-9, h, 1e-9],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0, 0.0],
    ]
    q /= np.linalg.norm(q, axis=1)[:, None]
    batch = BatchSimulation(load_params("paper"), n)
    batch._put(VK.R_X + L.X_QW, q)
    want = np.array([euler_from_quat(v) for v in q])
    got = batch.euler_rad
    assert got.shape == (n, 3)
    assert np.array_equal(got, want)


def test_step_recorded_is_the_steps_one_by_one():
    """step_recorded(w, a, dt, count) == count step() calls, reading time_s, euler_rad and
    on_ground after each: the same bits, also for a vehicle that falls onto the ground."""
    p = load_params("paper")
    n = 3
    t = hover_trim(p)
    sims = []
    for _ in range(2):
        s = BatchSimulation(p, n)
        s.reset(
            position_ned_m=[[0.0, 0.0, -10.0], [0.0, 0.0, -0.05], [0.0, 0.0, -5.0]],
            euler_rad=[[0.05, -0.02, 0.3], [0.0, 0.0, 0.0], [-0.04, 0.03, -1.0]],
            on_ground=False,
            motors_at_hover=True,
        )
        sims.append(s)
    w = np.array([t.w_rad_s * 1.01, np.zeros(3), t.w_rad_s * 0.99])
    alpha = np.array([t.alpha_rad, 0.0, -t.alpha_rad])
    times, euler, ground = sims[0].step_recorded(w, alpha, 0.005, 40)
    one = sims[1]
    for j in range(40):
        one.step(w, alpha, 0.005)
        assert times[j] == one.time_s
        assert np.array_equal(euler[j], one.euler_rad)
        assert np.array_equal(ground[j], one.on_ground)
    assert np.array_equal(sims[0].state_matrix(), one.state_matrix())
    assert ground[-1].tolist() == [False, True, False]  # the ground branch was recorded
    with pytest.raises(ValueError, match="count"):
        sims[0].step_recorded(w, alpha, 0.005, 0)
    with pytest.raises(ValueError, match="w_ref_rad_s"):
        sims[0].step_recorded(-w, alpha, 0.005, 2)
