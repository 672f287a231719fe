"""ZOH model, Diophantine solve, closed-loop poles and the Schur-Cohn stability test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.design import ControlDesign, design_channel
from autopilot.control.polynomials import (
    DesignError,
    desired_polynomials,
    literal_axis_model,
    schur_stable,
    solve_diophantine,
    zoh_axis_model,
)

from .plants import LinearPlant


@pytest.mark.parametrize("ts", [0.2, 0.01, 0.0025])
def test_zoh_model_matches_continuous_step_response(ts):
    K, tau = 1 / 0.3105, 0.03
    A, B = zoh_axis_model(K, tau, ts)
    np.testing.assert_allclose(
        np.sort(np.roots(A).real), np.sort([math.exp(-ts / tau), 1, 1]), atol=1e-6
    )
    plant = LinearPlant([A], [B], np.zeros(1))
    n = 40
    for k in range(1, n + 1):
        plant.push(plant.output(), np.ones(1))
        t = k * ts
        exact = K * (t * t / 2 - tau * t + tau * tau * (1 - math.exp(-t / tau)))
        assert plant.output()[0] == pytest.approx(exact, rel=1e-9, abs=1e-15)


def test_zoh_zeros_outside_unit_circle_as_spec_says():
    _, B = zoh_axis_model(1.0, 0.03, 0.2)
    assert np.roots(B).real.min() == pytest.approx(-1.59, abs=0.01)


def test_literal_model_is_delayed_double_integrator():
    A, B = literal_axis_model(2.0, 0.2)
    np.testing.assert_allclose(A, [1, -2, 1, 0])
    np.testing.assert_allclose(B, [0, 0.04, 0.04])


@pytest.mark.parametrize(
    "ts,model", [(0.2, "zoh"), (0.01, "zoh"), (0.0025, "zoh"), (0.2, "paper_literal")]
)
def test_diophantine_identity_and_poles(ts, model):
    poles = (6.0, 6.0, 20.0, 20.0) if ts >= 0.1 else (6.0, 6.0, 25.0, 25.0)
    obs = None if ts >= 0.1 else 50.0
    ch = design_channel("phi", 1 / 0.3105, 0.03, ts, poles, obs, model)
    lhs = np.polyadd(np.polymul(ch.A, ch.R), np.polymul(ch.B, ch.S))
    np.testing.assert_allclose(lhs, ch.Ac, atol=1e-9 * np.abs(ch.S).max())
    want = [math.exp(-p * ts) for p in poles] + ([0.0] if obs is None else [math.exp(-obs * ts)])
    got = ch.poles()
    # repeated poles split by ~sqrt(eps) numerically: compare the polynomials' roots loosely
    np.testing.assert_allclose(np.sort(np.abs(got)), np.sort(want), atol=2e-4)
    # unit DC gain y/uc = B T / Ac
    assert np.sum(ch.B) * ch.t0 / np.sum(ch.Am) == pytest.approx(1.0)


def test_diophantine_rejects_common_factor():
    A = np.poly([1.0, 1.0, 0.5])
    B = np.poly([0.5, 0.2]) * 0.01  # shares the root 0.5 with A: not coprime
    Am, A0 = desired_polynomials((6, 6, 20, 20), None, 0.2)
    with pytest.raises(DesignError, match="ill-conditioned"):
        solve_diophantine(A, B, np.polymul(A0, Am))


def test_diophantine_rejects_bad_input():
    with pytest.raises(DesignError):
        solve_diophantine(np.array([1.0, np.nan, 0, 0]), np.ones(3), np.r_[1.0, np.zeros(5)])
    with pytest.raises(DesignError):
        solve_diophantine(np.ones(3), np.ones(3), np.ones(6))


def test_schur_cohn_agrees_with_roots():
    rng = np.random.default_rng(3)
    agree = 0
    for _ in range(400):
        roots = rng.uniform(-1.2, 1.2, 5) * np.exp(1j * 0)  # real roots
        if rng.random() < 0.5:
            z = rng.uniform(0, 1.2) * np.exp(1j * rng.uniform(0, np.pi))
            roots = np.r_[roots[:3], z, np.conj(z)]
        c = np.real(np.poly(roots))
        for radius in (0.95, 0.995, 1.0):
            want = bool(np.max(np.abs(roots)) < radius)
            assert schur_stable(c, radius) == want
            agree += 1
    assert agree == 1200


def test_design_validation():
    with pytest.raises(DesignError):
        ControlDesign.from_vehicle(-1.0, (1, 1, 1), 0.03)
    with pytest.raises(DesignError):
        ControlDesign.from_vehicle(1.0, (1, 1), 0.03)
    with pytest.raises(DesignError):
        ControlDesign.from_vehicle(1.0, (1, 1, float("nan")), 0.03)
    with pytest.raises(DesignError):
        ControlDesign.from_vehicle(1.0, (1, 1, 1), 0.03, poles_rad_s=(6, 6, 20))
    with pytest.raises(DesignError):
        ControlDesign.from_vehicle(1.0, (1, 1, 1), 0.03, model="bogus")


def test_default_rates_and_radius():
    d = ControlDesign.from_vehicle(0.785, (0.3105, 0.2112, 0.2215), 0.03, ts_s=0.2)
    assert d.radius == 0.95 and d.observer_rad_s is None
    d = ControlDesign.from_vehicle(0.9, (0.0115, 0.0115, 0.0215), 0.03)
    assert d.radius == 0.995 and d.observer_rad_s == 50.0 and d.poles_rad_s[2] == 25.0
    assert [c.name for c in d.channels] == ["phi", "theta", "psi", "h"]
    assert d.with_(ts_s=0.0025).channels[0].A[3] == pytest.approx(-math.exp(-0.0025 / 0.03))


@pytest.mark.parametrize("preset, ts", [("paper", 0.2), ("realistic", 0.01)])
def test_integral_design_keeps_margins_and_the_uncertainty_set_stable(preset, ts):
    """Integral action (Hr = q - 1) must not cost the loop its robustness. Squaring the
    deadbeat observer (A0 = q^2 at Ts = 0.2 s) gave Ms 3.88, PM 18 deg and an unstable vertex
    plant (closed-loop radius 1.146: 59/64 Monte-Carlo vehicles oscillated); the slow observer
    pair keeps every vertex of the uncertainty set stable (radius < 0.93) with Ms < 2.7, PM >
    25 deg, and a constant input torque leaves no steady error."""
    from research.margins import rst_margins, rst_spectral_radius
    from simulator import load_params

    p = load_params(preset)
    d = ControlDesign.from_sim_params(p, ts_s=ts, integral=True)
    plain = ControlDesign.from_sim_params(p, ts_s=ts)
    for ch, ch0 in zip(d.channels[:3], plain.channels[:3], strict=True):
        tau = d.tau_yaw if ch.name == "psi" else d.tau_m_s
        m = rst_margins(ch.A, ch.B, ch.R, ch.S, ts)
        assert m["ms"] < 2.7 and m["phase_margin_deg"] > 25.0, (ch.name, m)
        worst = max(
            rst_spectral_radius(*zoh_axis_model(ch.gain_k * g, tau * lag, ts), ch.R, ch.S)
            for g in (*d.robust_gain_range, 1.0)
            for lag in (*d.robust_lag_range, 1.0)
        )
        worst0 = max(
            rst_spectral_radius(*zoh_axis_model(ch0.gain_k * g, tau * lag, ts), ch0.R, ch0.S)
            for g in (*d.robust_gain_range, 1.0)
            for lag in (*d.robust_lag_range, 1.0)
        )
        # every vertex loop stable, with a decay margin (A0 = q^2 gave 1.146 at Ts = 0.2 s)
        assert worst < (0.93 if ts >= 0.1 else worst0 + 0.01), (ch.name, worst, worst0)
        # y/d = B R / (A R + B S): R(1) = 0, no steady error under a constant torque
        assert abs(np.polyval(ch.R, 1.0)) < 1e-12
        # the reference model is unchanged: y/uc = B (t0 q + t1) / Am
        assert ch.t0 == pytest.approx(ch0.t0) and np.allclose(ch.Am, ch0.Am)
