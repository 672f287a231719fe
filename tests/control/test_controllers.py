"""F-Hybrid (RST + MIT + fuzzy) and the adaptive-RST baseline on linear plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ControlDesign, make_controller
from autopilot.control.polynomials import schur_stable, zoh_axis_model

from .plants import LinearPlant, rst_closed_loop, rst_loop_poly, theta_polys

PAPER_I = (0.3105, 0.2112, 0.2215)


PLAIN = {"adapt_robust": False, "adapt_leak": 0.0, "adapt_dead_zone": 0.0}
"""CONTROL_SPEC's plain MIT (no vertex projection, leakage or dead zone): what the tests of
the MIT rule itself use; the robust defaults have their own tests."""


def design(ts=0.01, **kw):
    return ControlDesign.from_vehicle(0.785, PAPER_I, 0.03, ts_s=ts, **kw)


def run(ctrl, plant, uc_of_k, n):
    ys, us = np.empty((n, 4)), np.empty((n, 4))
    for k in range(n):
        y = plant.output()
        u = ctrl.step(y, uc_of_k(k)).copy()
        plant.push(y, u)
        ys[k], us[k] = y, u
    return ys, us


def nominal_plant(d, y0):
    return LinearPlant([c.A for c in d.channels], [c.B for c in d.channels], y0)


@pytest.mark.parametrize("name", ["fhybrid", "arst"])
@pytest.mark.parametrize("ts", [0.2, 0.01])
def test_perfect_model_gives_the_designed_response(name, ts):
    d = design(ts)
    y0 = np.radians([2.5, -2.0, 4.7, 0.0])
    y0[3] = 0.3
    ctrl = make_controller(name, d)
    ctrl.reset(y0)
    n = int(5 / ts)
    ys, _ = run(ctrl, nominal_plant(d, y0), lambda k: np.zeros(4), n)
    for c, ch in enumerate(d.channels):
        ref = rst_closed_loop(ch.A, ch.B, ch.theta, ch.A0[1], y0[c], np.zeros(n), n)
        np.testing.assert_allclose(ys[:, c], ref, atol=1e-9 * abs(y0[c]))
    if name == "fhybrid":
        # e = y - ym = 0 throughout, so the parameters never move
        np.testing.assert_allclose(
            ctrl.parameters(), [c.theta for c in d.channels], rtol=1e-9, atol=1e-10
        )
        assert max(abs(v) for k, v in ctrl.internals().items() if k.endswith("e_mit")) < 1e-12


CASES = {
    # the paper's own scenario: regulation to 0 from a tilted start (audit item 1: the filters
    # used to start at a "y held at y0 forever" equilibrium, off by up to 155 % at k < 8)
    "regulation": (math.radians(2.5), 0.0, lambda k: 0.0),
    "tracking": (0.0, 0.0, lambda k: 0.05 if k >= 5 else 0.0),
    # held at a non-zero level (reference = attitude), then a step: both pre-histories non-zero
    "held_then_step": (math.radians(3.0), math.radians(3.0), lambda k: 0.1 if k >= 4 else 0.0524),
}


@pytest.mark.parametrize("integral", [False, True])
@pytest.mark.parametrize("ts", [0.2, 0.01])
@pytest.mark.parametrize("case", sorted(CASES))
def test_mit_sensitivities_match_finite_differences(case, ts, integral):
    """phi(k) = d y(k) / d theta_i of the design closed loop, for every parameter, every k,
    against central differences of an independent closed-loop simulation."""
    d = design(ts, integral=integral)
    ch = d.channels[0]
    y0, uc0, ref = CASES[case]
    n = 40 if ts == 0.2 else 150
    uc = np.array([ref(k) for k in range(n)])
    ctrl = make_controller("fhybrid", d)
    ctrl.freeze(True)  # theta stays nominal: phi is the derivative at the nominal design
    ctrl.reset(np.array([y0, 0, 0, 0]), uc0=np.array([uc0, 0, 0, 0]))
    plant = nominal_plant(d, np.array([y0, 0, 0, 0]))
    base = ch.theta
    assert base.shape == ((8,) if integral else (7,))
    phis = np.empty((n, base.shape[0]))
    ys = np.empty(n)
    for k in range(n):
        y = plant.output()
        u = ctrl.step(y, np.array([uc[k], 0, 0, 0])).copy()
        phis[k] = ctrl.sensitivities()[0]
        ys[k] = y[0]
        plant.push(y, u)
    # the independent loop reproduces the kernel's trajectory at the nominal theta
    R, S, T = theta_polys(base, ch.A0, integral)
    np.testing.assert_allclose(
        rst_loop_poly(ch.A, ch.B, R, S, T, y0, uc0, uc, n), ys, atol=1e-12, rtol=1e-9
    )
    for i in range(base.shape[0]):
        # small h: at 100 Hz with integral action S ~ 1e3 and the loop is curved enough that
        # h = 1e-6 |theta| already costs 2e-5 of truncation error (it shrinks as h^2)
        h = 1e-7 * max(abs(base[i]), 1.0)
        tp, tm = base.copy(), base.copy()
        tp[i] += h
        tm[i] -= h
        yp = rst_loop_poly(ch.A, ch.B, *theta_polys(tp, ch.A0, integral), y0, uc0, uc, n)
        ymm = rst_loop_poly(ch.A, ch.B, *theta_polys(tm, ch.A0, integral), y0, uc0, uc, n)
        fd = (yp - ymm) / (2 * h)
        scale = np.abs(fd).max()
        if scale == 0.0:  # t0, t1 when the reference never moves
            assert np.abs(phis[:, i]).max() == 0.0
            continue
        np.testing.assert_allclose(phis[:, i], fd, atol=1e-5 * scale, err_msg=f"param {i}")


def mismatched_plant(d, factor, tau, y0):
    A, B = [], []
    for c, ch in enumerate(d.channels):
        a, b = zoh_axis_model(ch.gain_k * factor[c], tau, d.ts_s)
        A.append(a)
        B.append(b)
    return LinearPlant(A, B, y0)


def test_mit_adaptation_reduces_model_following_error():
    """Plant gain 40 % low: adapting (g0 = 1) beats the frozen nominal RST on sum (y - ym)^2.

    Measured: about 8x less at g0 = 0.5-2; at g0 >= 5 the projection starts refusing steps and
    the error grows, as the paper's Remark 6 says of gains above its range."""
    n = 600
    uc = lambda k: np.array([0.05 if (k // 150) % 2 else -0.05, 0, 0, 0])  # noqa: E731
    errs = {}
    for gain in (1e-9, 1.0):
        d = design(0.01, adapt_gain=gain, **PLAIN)
        ctrl = make_controller("fhybrid", d)
        ctrl.reset(np.zeros(4))
        plant = mismatched_plant(d, (0.6, 1, 1, 1), 0.03, np.zeros(4))
        e2 = 0.0
        for k in range(n):
            y = plant.output()
            u = ctrl.step(y, uc(k)).copy()
            plant.push(y, u)
            e2 += ctrl.internals()["phi.e_mit"] ** 2
        errs[gain] = e2
    assert errs[1.0] < 0.3 * errs[1e-9]


def test_projection_keeps_parameters_in_band_and_loop_stable():
    d = design(0.01, adapt_gain=50.0, **PLAIN)
    ctrl = make_controller("fhybrid", d)
    ctrl.reset(np.zeros(4))
    plant = mismatched_plant(d, (0.3, 2.5, 0.5, 1.8), 0.06, np.zeros(4))
    nominal = np.array([c.theta for c in d.channels])
    for k in range(800):
        y = plant.output()
        uc = np.full(4, 0.05 if (k // 100) % 2 else -0.05)
        u = ctrl.step(y, uc).copy()
        plant.push(y, u)
        th = ctrl.parameters()
        width = d.adapt_band * np.abs(nominal)
        width[:, 6] = d.adapt_band * np.abs(nominal[:, 5])
        assert np.all(np.abs(th - nominal) <= width * (1 + 1e-12))
        for c, ch in enumerate(d.channels):
            R = np.r_[1.0, th[c, :2]]
            S = th[c, 2:5]
            poly = np.polyadd(np.polymul(ch.A, R), np.polymul(ch.B, S))
            assert np.max(np.abs(np.roots(poly))) < d.radius
            assert schur_stable(poly, d.radius)
    assert np.all(np.isfinite(plant.output()))


def test_fuzzy_gains_follow_the_error():
    d = design(0.01)
    ctrl = make_controller("fhybrid", d)
    ctrl.reset(np.radians([0.0, 8.0, 0.0, 0.0]))
    g = ctrl.internals()
    assert g["phi.G_R"] == pytest.approx(0.667, abs=1e-3)
    assert g["phi.G_S"] == pytest.approx(0.5, abs=1e-3)
    # theta error uc - y = -8 deg: mostly BN, where Table 2 row BN at de = ZR is MP
    assert g["theta.G_R"] != pytest.approx(g["phi.G_R"], abs=1e-3) or g["theta.G_T"] != 0.5


def test_yaw_error_goes_the_short_way_round():
    d = design(0.01)
    for name in ("fhybrid", "arst"):
        ctrl = make_controller(name, d)
        y0 = np.array([0, 0, math.radians(179.0), 0])
        ctrl.reset(y0, uc0=y0)
        u = ctrl.step(y0, np.array([0, 0, math.radians(-179.0), 0]))
        # +2 deg the short way: positive yaw torque, same as a +2 deg step from zero
        ref = make_controller(name, d)
        ref.reset(np.zeros(4))
        u_ref = ref.step(np.zeros(4), np.array([0, 0, math.radians(2.0), 0]))
        assert u[2] == pytest.approx(u_ref[2], rel=1e-6)
        assert u[2] > 0


@pytest.mark.parametrize("name", ["fhybrid", "arst"])
def test_yaw_measurement_wrap_is_continuous(name):
    """Drifting through +-180 deg gives the same torques as the same motion far from it."""
    d = design(0.01)
    seq = np.radians([179.5, 179.8, 180.4, 181.0, 180.2, 179.6])
    outs = []
    for offset in (0.0, -math.pi):
        ctrl = make_controller(name, d)
        y0 = np.array([0, 0, seq[0] + offset, 0])
        ctrl.reset(y0, uc0=y0)
        us = []
        for psi in seq:
            meas = math.remainder(psi + offset, 2 * math.pi)  # what a sensor reports
            sp = math.remainder(seq[0] + offset, 2 * math.pi)
            us.append(ctrl.step(np.array([0, 0, meas, 0]), np.array([0, 0, sp, 0]))[2])
        outs.append(us)
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("name", ["fhybrid", "arst"])
def test_non_finite_input_refused_and_state_kept(name):
    d = design(0.01)
    ctrl = make_controller(name, d)
    ctrl.reset(np.zeros(4))
    before = ctrl.internals()
    with pytest.raises(ValueError, match="not finite"):
        ctrl.step(np.array([np.nan, 0, 0, 0]), np.zeros(4))
    with pytest.raises(ValueError, match="not finite"):
        ctrl.step(np.zeros(4), np.array([0, np.inf, 0, 0]))
    assert ctrl.internals() == before
    with pytest.raises(ValueError):
        ctrl.reset(np.zeros(3))
    with pytest.raises(ValueError):
        ctrl.reset(np.array([0, 0, np.nan, 0]))


def test_unknown_controller_name():
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("lqr", design())


@pytest.mark.parametrize("structured", [False, True])
def test_rls_converges_on_known_plant(structured):
    # dead zone off: with it the estimates stop once the prediction error is < 1e-7
    d = design(0.2, rls_structured=structured, rls_dead_zone=0.0, rls_prior="scalar")
    true_gain = (0.7, 1.3, 0.8, 1.2)
    tau = 0.03
    plant = mismatched_plant(d, true_gain, tau, np.zeros(4))
    ctrl = make_controller("arst", d)
    ctrl.reset(np.zeros(4))
    rng = np.random.default_rng(7)
    levels = rng.uniform(-0.1, 0.1, (40, 4))
    for k in range(400):
        y = plant.output()
        u = ctrl.step(y, levels[k // 10]).copy()
        plant.push(y, u)
    est = ctrl.estimates()
    for c in range(4):
        # the design model started 20-30 % off in B
        first = d.channels[c].B
        assert np.abs(first - plant.B[c]).max() > 0.15 * np.abs(plant.B[c]).max()
        # the motor pole exp(-Ts/tau) = 0.0013 decays within one sample and barely shows in
        # the data (the slowest direction for RLS), hence the absolute bound on A
        np.testing.assert_allclose(est[c, :3], plant.A[c][1:], atol=2e-3)
        np.testing.assert_allclose(est[c, 3:], plant.B[c], atol=1e-3 * plant.B[c].max())
    # and the controller re-solved for the true plant: closed loop poles at the design
    ch = d.channels[0]
    it = ctrl.internals()
    R = [1.0, it["phi.r0"], it["phi.r1"]]
    S = [it["phi.s0"], it["phi.s1"], it["phi.s2"]]
    poly = np.polyadd(np.polymul(plant.A[0], R), np.polymul(plant.B[0], S))
    np.testing.assert_allclose(poly, ch.Ac, atol=1e-3)


@pytest.mark.parametrize("name", ["fhybrid", "arst"])
def test_frozen_adaptation_keeps_parameters(name):
    d = design(0.01, **PLAIN)
    ctrl = make_controller(name, d)
    ctrl.reset(np.zeros(4))
    ctrl.freeze(True)
    plant = mismatched_plant(d, (0.5, 1.5, 0.7, 1.3), 0.05, np.zeros(4))
    before = ctrl.internals()
    for k in range(200):
        y = plant.output()
        u = ctrl.step(y, np.full(4, 0.05 if (k // 50) % 2 else -0.05)).copy()
        plant.push(y, u)
    after = ctrl.internals()
    for key in before:
        if key.split(".")[1] in ("r0", "r1", "s0", "s1", "s2", "t0", "t1", "a1", "b0"):
            assert after[key] == before[key], key
    ctrl.freeze(False)
    for _ in range(50):
        y = plant.output()
        u = ctrl.step(y, np.full(4, 0.05)).copy()
        plant.push(y, u)
    moved = [k for k in before if k.endswith(".r0") and ctrl.internals()[k] != before[k]]
    assert moved  # adaptation resumes


def test_adaptation_keeps_unit_dc_gain_and_bounded_low_frequency_gain():
    """Every channel's plant is a double integrator (A(1) = 0), so the closed loop's steady gain
    is T(1)/S(1). Independent MIT steps used to let S(1) (a small difference of large
    coefficients) drift to 2.5x nominal in flight: a steady gain of 0.4 and setpoint steps
    that crept in over seconds. The adaptation keeps T(1) = S(1) exactly and S(1) within the
    projection band of its nominal value, whatever the plant error."""
    d = design(0.01, adapt_gain=20.0, **PLAIN)
    ctrl = make_controller("fhybrid", d)
    ctrl.reset(np.zeros(4))
    plant = mismatched_plant(d, (0.3, 2.5, 0.5, 1.8), 0.06, np.zeros(4))
    nominal = np.array([c.theta for c in d.channels])
    s1_nominal = nominal[:, 2:5].sum(axis=1)
    moved = False
    for k in range(800):
        y = plant.output()
        uc = np.array([0.05 if (k // 100) % 2 else -0.05, 0.03, -0.04, 0.5 * ((k // 200) % 2)])
        plant.push(y, ctrl.step(y, uc).copy())
        th = ctrl.parameters()
        moved = moved or not np.allclose(th, nominal)
        for c, ch in enumerate(d.channels):
            s_one = th[c, 2:5].sum()
            t_one = (th[c, 5] + th[c, 6]) * (1.0 + ch.A0[1])
            assert t_one == pytest.approx(s_one, rel=1e-9, abs=1e-15)
            assert abs(s_one - s1_nominal[c]) <= d.adapt_band * abs(s1_nominal[c]) * (1 + 1e-9)
    assert moved  # the test would be empty if nothing adapted


def test_tracked_step_reaches_the_setpoint_on_a_mismatched_plant():
    """Unit DC gain survives adaptation: a roll step on a plant with 40 % less control gain
    ends on the setpoint (no integral action is needed for that on an integrating plant)."""
    d = design(0.01)
    ctrl = make_controller("fhybrid", d)
    ctrl.reset(np.zeros(4))
    plant = mismatched_plant(d, (0.6, 1, 1, 1), 0.03, np.zeros(4))
    target = math.radians(10)
    for _ in range(500):
        y = plant.output()
        plant.push(y, ctrl.step(y, np.array([target, 0, 0, 0])).copy())
    assert plant.output()[0] == pytest.approx(target, rel=1e-3)


def test_rls_prior_is_the_uncertainty_sets_spread():
    """P0 = diag(sigma^2), sigma_i = the largest deviation of coefficient i over the vertex plants
    (gain x[0.7, 1.45], lag x[0.5, 2]); the scalar P0 = 100 I is CONTROL_SPEC's option."""
    from autopilot.control.controllers import _vertex_plants

    d = design(0.01)
    ctrl = make_controller("arst", d)
    ch = d.channels[1]
    nom = np.r_[ch.A[1:], ch.B]
    sig = np.max([np.abs(np.r_[A[1:], B] - nom) for A, B in _vertex_plants(d, ch)], axis=0)
    p = ctrl._x[1, 6:42].reshape(6, 6)
    np.testing.assert_allclose(np.diag(p), sig**2, rtol=1e-12)
    assert sig[3] >= 0.45 * ch.B[0] * (1 - 1e-9)  # at least the gain spread (lag adds more)
    scalar = make_controller("arst", design(0.01, rls_prior="scalar"))
    np.testing.assert_array_equal(np.diag(scalar._x[1, 6:42].reshape(6, 6)), np.full(6, 100.0))


def test_robust_projection_protects_every_vertex_plant():
    """The default (robust) projection: after every accepted step the closed loop with each
    vertex plant of the uncertainty set decays at least as fast as the nominal design's slowest
    vertex loop; plain MIT on the same run leaves that bound (the audit's robust case: r0, r1,
    s2 pinned on the box, the true loop unstable)."""
    from autopilot.control.controllers import _vertex_plants
    from autopilot.control.polynomials import spectral_radius

    worst_over = {}
    for robust in (True, False):
        d = design(0.01, adapt_gain=20.0, adapt_robust=robust, adapt_leak=0.0, adapt_dead_zone=0.0)
        ref = make_controller("fhybrid", design(0.01))
        bound = ref.vertex_radius
        ctrl = make_controller("fhybrid", d)
        ctrl.reset(np.zeros(4))
        plant = mismatched_plant(d, (0.6, 1.4, 0.7, 1.3), 0.06, np.zeros(4))
        over = 0.0
        for k in range(600):
            y = plant.output()
            uc = np.full(4, 0.05 if (k // 100) % 2 else -0.05)
            plant.push(y, ctrl.step(y, uc).copy())
            if k % 20:
                continue
            th = ctrl.parameters()
            for c, ch in enumerate(d.channels):
                R, S = np.r_[1.0, th[c, :2]], th[c, 2:5]
                rho = max(spectral_radius(A, B, R, S) for A, B in _vertex_plants(d, ch))
                over = max(over, rho - bound[c])
        worst_over[robust] = over
    assert worst_over[True] <= 1e-8
    assert worst_over[False] > 1e-4  # the test would be empty if plain MIT stayed inside


def test_leakage_pulls_theta_back_to_nominal():
    """sigma-modification: with no error (perfect model, e = 0) a displaced theta decays to the
    nominal design at the leak rate."""
    d = design(0.01, adapt_leak=0.5, adapt_dead_zone=0.0, adapt_robust=False)
    ctrl = make_controller("fhybrid", d)
    ctrl.reset(np.zeros(4))
    nominal = ctrl.parameters()
    ctrl._x[0, 6] = 0.1 * nominal[0, 5]  # t1 (nominally 0; T only, the loop stays stable)
    plant = nominal_plant(d, np.zeros(4))
    for _ in range(200):  # 2 s
        y = plant.output()
        plant.push(y, ctrl.step(y, np.zeros(4)).copy())
    off = ctrl.parameters()[0, 6] / (0.1 * nominal[0, 5])
    assert off == pytest.approx((1 - 0.01 * 0.5) ** 200, rel=0.05)
