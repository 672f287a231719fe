"""The paper's Sec 3.1 control mechanisms hold as sign tests on the full model (from hover)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator import hover_trim

from .conftest import hovering


def _run(p, w_scale, d_alpha: float = 0.0, duration_s: float = 0.3):
    sim = hovering(p)
    t = hover_trim(p)
    start = sim.truth()
    w = t.w_rad_s * np.asarray(w_scale, dtype=float)
    for _ in range(round(duration_s / 0.01)):
        sim.step(w, t.alpha_rad + d_alpha, 0.01)
    end = sim.truth()
    return start, end


@pytest.fixture(params=["realistic", "paper"])
def preset(request, realistic, paper):
    return realistic if request.param == "realistic" else paper


def test_slowing_rotor1_rolls_left_and_rotor2_rolls_right(preset):
    s, e = _run(preset, (0.97, 1.0, 1.0))
    assert e.euler_rad[0] - s.euler_rad[0] < -math.radians(0.05)
    assert e.omega_body_rad_s[0] < 0.0
    s, e = _run(preset, (1.0, 0.97, 1.0))
    assert e.euler_rad[0] - s.euler_rad[0] > math.radians(0.05)
    assert e.omega_body_rad_s[0] > 0.0


def test_front_rotors_down_and_rear_up_pitches_nose_down_and_the_reverse_nose_up(preset):
    s, e = _run(preset, (0.98, 0.98, 1.02))
    assert e.euler_rad[1] - s.euler_rad[1] < -math.radians(0.05)
    s, e = _run(preset, (1.02, 1.02, 0.98))
    assert e.euler_rad[1] - s.euler_rad[1] > math.radians(0.05)


def test_equal_speed_increase_climbs_without_rotating(preset):
    s, e = _run(preset, (1.03, 1.03, 1.03), duration_s=0.5)
    assert e.altitude_m - s.altitude_m > 0.05
    assert -e.velocity_ned_m_s[2] > 0.1
    # thrust and drag torques scale together with w^2, so the trim still balances them
    # (only the short spin-up reaction torque turns the craft, a fraction of a degree)
    assert np.max(np.abs(e.euler_rad[:2] - s.euler_rad[:2])) < math.radians(0.5)


def test_tail_tilt_yaws_the_craft(preset):
    # N = -l F3 sin(alpha) + ...: more tilt yaws left (negative r), less tilt yaws right
    s, e = _run(preset, (1.0, 1.0, 1.0), d_alpha=math.radians(5.0))
    assert e.omega_body_rad_s[2] < 0.0
    assert e.euler_rad[2] - s.euler_rad[2] < -math.radians(0.1)
    s, e = _run(preset, (1.0, 1.0, 1.0), d_alpha=-math.radians(5.0))
    assert e.omega_body_rad_s[2] > 0.0
    assert e.euler_rad[2] - s.euler_rad[2] > math.radians(0.1)


def test_unpaired_rotor_torque_yaws_the_craft_without_tail_trim(realistic):
    # tail straight: the rear rotor's CCW drag torque has no partner -> yaw right (+r)
    _, e = _run(realistic, (1.0, 1.0, 1.0), d_alpha=-hover_trim(realistic).alpha_rad)
    assert e.omega_body_rad_s[2] > 0.0
