"""Hover trim is a true equilibrium of the full model, and the trim roll is needed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator import hover_trim, load_params
from simulator import layout as L
from simulator.kernel import derivative
from simulator.params import pack

from .conftest import hovering, inputs, steady_state


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_derivative_vanishes_at_hover_trim(preset):
    p = load_params(preset)
    t = hover_trim(p)
    x = steady_state(p, t.w_rad_s, t.alpha_rad, euler=(t.roll_rad, 0.0, 0.0))
    u = inputs(t.w_rad_s, t.alpha_rad)
    dx = np.empty(L.NX)
    derivative(x, u, pack(p), dx)
    # translational and angular accelerations, rotor accelerations, current and servo rates
    assert np.max(np.abs(dx[L.X_VN : L.X_VD + 1])) < 1e-12
    assert np.max(np.abs(dx[L.X_P : L.X_R + 1])) < 1e-12
    assert np.max(np.abs(dx[L.X_W0 : L.X_W0 + 3])) < 1e-9
    assert np.max(np.abs(dx[L.X_I0 : L.X_I0 + 3])) < 1e-8
    assert dx[L.X_ALPHA] == 0.0


def test_trim_tail_angle_is_control_spec_alpha_trim(paper, realistic):
    # CONTROL_SPEC 1: alpha_trim = atan(km / (kf l)); the paper preset reproduces its 10.8 deg
    t = hover_trim(paper)
    assert math.degrees(t.alpha_rad) == pytest.approx(10.8, abs=1e-9)
    tr = hover_trim(realistic)
    assert tr.alpha_rad == pytest.approx(math.atan(realistic.km / (realistic.kf * 0.305)))


def test_trim_shares_weight_and_rolls_against_the_tail_side_force(paper):
    t = hover_trim(paper)
    w = paper.mass_kg * paper.gravity_m_s2
    f1, f2, f3 = t.thrust_n
    a = t.alpha_rad
    assert f1 == pytest.approx(f2)
    # vertical balance in body z includes the tail's cos(alpha) share
    assert f1 + f2 + f3 * math.cos(a) == pytest.approx(w * math.cos(t.roll_rad), rel=1e-12)
    # side force F3 sin(alpha) (to the right, +y) needs a roll to the left
    assert t.roll_rad < 0.0
    assert f3 * math.sin(a) == pytest.approx(-w * math.sin(t.roll_rad), rel=1e-12)
    assert math.degrees(t.roll_rad) == pytest.approx(-3.55, abs=0.05)
    # motors at their steady state: V = R i + Ke w and Kt i = beta w + km w^2
    m = paper.motor
    np.testing.assert_allclose(
        m.kt_nm_a * t.motor_current_a,
        m.friction_nm_s_rad * t.w_rad_s + paper.km * t.w_rad_s**2,
    )


def test_open_loop_hover_holds_position_for_five_seconds(realistic):
    sim = hovering(realistic)
    t = hover_trim(realistic)
    for _ in range(500):
        sim.step(t.w_rad_s, t.alpha_rad, 0.01)
    tr = sim.truth()
    assert sim.time_s == pytest.approx(5.0)
    np.testing.assert_allclose(tr.position_ned_m, [0.0, 0.0, -20.0], atol=1e-6)
    np.testing.assert_allclose(tr.omega_body_rad_s, 0.0, atol=1e-9)
    assert tr.euler_rad[0] == pytest.approx(t.roll_rad, abs=1e-9)
    np.testing.assert_allclose(tr.rotor_speed_rad_s, t.w_rad_s, rtol=1e-5)


def test_without_trim_roll_the_vehicle_drifts_sideways(realistic):
    t = hover_trim(realistic)
    x = steady_state(realistic, t.w_rad_s, t.alpha_rad, euler=(0.0, 0.0, 0.0))
    dx = np.empty(L.NX)
    derivative(x, inputs(t.w_rad_s, t.alpha_rad), pack(realistic), dx)
    # level, the tail's side force accelerates the craft to the right (east at yaw 0)
    expected = t.thrust_n[2] * math.sin(t.alpha_rad) / realistic.mass_kg
    assert dx[L.X_VE] == pytest.approx(expected, rel=1e-9)
    assert dx[L.X_VE] > 0.05


def test_trim_refuses_a_servo_limit_below_the_trim_angle():
    p = load_params("paper", overrides={"servo_limit_rad": math.radians(5.0)})
    with pytest.raises(ValueError, match="servo limit"):
        hover_trim(p)


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_closed_form_trim_matches_a_numerical_solve_of_the_full_model(preset):
    # independent check: solve (w1, w2, w3, alpha, phi) so that the kernel's translational and
    # angular accelerations vanish, starting from the naive guess (equal thrusts, level)
    from scipy.optimize import fsolve

    p = load_params(preset)
    pk = pack(p)
    w_naive = math.sqrt(p.mass_kg * p.gravity_m_s2 / (3 * p.kf))

    def residual(z):
        w, alpha, phi = z[:3], z[3], z[4]
        x = steady_state(p, w, alpha, euler=(phi, 0.0, 0.0))
        dx = np.empty(L.NX)
        derivative(x, inputs(w, alpha), pk, dx)
        return np.r_[dx[L.X_VE : L.X_VD + 1], dx[L.X_P : L.X_R + 1]]

    z, _info, ok, msg = fsolve(residual, [w_naive] * 3 + [0.0, 0.0], full_output=True, xtol=1e-13)
    assert ok == 1, msg
    t = hover_trim(p)
    np.testing.assert_allclose(z[:3], t.w_rad_s, rtol=1e-9)
    assert z[3] == pytest.approx(t.alpha_rad, abs=1e-9)
    assert z[4] == pytest.approx(t.roll_rad, abs=1e-9)
