"""Ground contact: rest, take-off, landing without passing through or bouncing."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import Simulation, hover_trim


def test_rests_on_the_ground_with_idle_and_sub_hover_rotors(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(on_ground=True)
    t = hover_trim(realistic)
    for cmd in (np.zeros(3), 0.9 * t.w_rad_s):
        for _ in range(100):
            sim.step(cmd, t.alpha_rad, 0.01)
            tr = sim.truth()
            assert tr.on_ground
            assert tr.position_ned_m[2] == 0.0
            assert np.all(tr.velocity_ned_m_s == 0.0)
    # resting accelerometer reads the reaction to gravity: (0, 0, -g) in FRD
    np.testing.assert_allclose(
        sim.truth().specific_force_body_m_s2, [0.0, 0.0, -realistic.gravity_m_s2], atol=1e-12
    )


def test_takes_off_when_thrust_exceeds_weight(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(on_ground=True, euler_rad=(0.0, 0.0, 1.0))
    t = hover_trim(realistic)
    lifted_at = None
    for _ in range(200):
        sim.step(1.05 * t.w_rad_s, t.alpha_rad, 0.01)
        tr = sim.truth()
        if lifted_at is None and not tr.on_ground:
            lifted_at = sim.time_s
            # at lift-off the upward thrust has just passed the weight
            up = tr.thrust_n[0] + tr.thrust_n[1] + tr.thrust_n[2] * np.cos(tr.alpha_rad)
            assert up > realistic.mass_kg * realistic.gravity_m_s2
            # the ground held the attitude level and kept the yaw while the rotors spun up
            np.testing.assert_allclose(tr.euler_rad, [0.0, 0.0, 1.0], atol=1e-3)
    assert lifted_at is not None and lifted_at < 0.3
    assert sim.truth().altitude_m > 0.3


def test_lands_without_passing_through_or_bouncing(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(position_ned_m=(0.0, 0.0, -2.0), on_ground=False, motors_at_hover=True)
    t = hover_trim(realistic)
    touchdown = None
    for _ in range(600):
        sim.step(0.93 * t.w_rad_s, t.alpha_rad, 0.01)
        tr = sim.truth()
        assert tr.position_ned_m[2] <= 0.0  # never below the ground plane
        if tr.on_ground and touchdown is None:
            touchdown = sim.time_s
        if touchdown is not None:
            # once down it stays down: no bounce
            assert tr.on_ground
            assert tr.altitude_m == 0.0
            assert np.all(tr.velocity_ned_m_s == 0.0)
            assert np.all(tr.omega_body_rad_s == 0.0)
    assert touchdown is not None and 0.5 < touchdown < 5.0


def test_hard_drop_from_height_stops_at_the_plane(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(position_ned_m=(0.0, 0.0, -5.0), velocity_body_m_s=(0.0, 0.0, 8.0), on_ground=False)
    for _ in range(100):
        sim.step(np.zeros(3), 0.0, 0.01)
    tr = sim.truth()
    assert tr.on_ground and tr.position_ned_m[2] == 0.0 and tr.velocity_ned_m_s[2] == 0.0


def test_reset_refuses_contradictory_ground_states(realistic):
    sim = Simulation(realistic)
    with pytest.raises(ValueError, match="position_ned_m"):
        sim.reset(position_ned_m=(0.0, 0.0, -3.0), on_ground=True)
    with pytest.raises(ValueError, match="level"):
        sim.reset(euler_rad=(0.2, 0.0, 0.0), on_ground=True)
    with pytest.raises(ValueError, match="airborne"):
        sim.reset(position_ned_m=(0.0, 0.0, 0.0), on_ground=False)
    with pytest.raises(ValueError, match="finite"):
        sim.reset(position_ned_m=(0.0, float("nan"), -1.0), on_ground=False)
