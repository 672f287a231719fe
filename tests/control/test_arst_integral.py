"""Integral action in the adaptive RST: the same fixed part Hr = q - 1 as the fixed RST and
F-Hybrid, the Diophantine re-solved with it after every RLS update (6x6 Sylvester system)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import ControlDesign, make_controller
from autopilot.control import kernels as K

from .test_pid import PAPER_I, AxisPlant


def fly(ctrl, plant, n, d=lambda k: 0.0):
    """Regulate the roll channel to 0 on ``plant``; (y, u) per sample."""
    ys, us = np.empty(n), np.empty(n)
    for k in range(n):
        y = np.array([plant.x[0], 0.0, 0.0, 0.0])
        u = float(ctrl.step(y, np.zeros(4))[0])
        plant.step(u, d(k))
        ys[k], us[k] = y[0], u
    return ys, us


@pytest.mark.parametrize("ts", [0.2, 0.01])
def test_the_re_solve_reproduces_the_integral_design(ts):
    d = ControlDesign.from_vehicle(0.785, PAPER_I, 0.03, ts_s=ts, integral=True)
    ctrl = make_controller("arst", d)
    for c, ch in enumerate(d.channels):
        rs = np.zeros(8)
        cond = K._resolve_rst_integral(*ch.A[1:], *ch.B, ctrl._cp[c], rs)
        assert cond < 1e8
        assert rs[:2] == pytest.approx(ch.Rp[1:], rel=1e-9, abs=1e-12)
        assert np.r_[rs[2:5], rs[7]] == pytest.approx(ch.S, rel=1e-9, abs=1e-12)
        assert rs[5] == pytest.approx(ch.t0, rel=1e-12) and rs[6] == 0.0
        # and the state it starts from is that design
        it = ctrl.internals()
        name = ("phi", "theta", "psi", "h")[c]
        assert it[f"{name}.s3"] == pytest.approx(ch.S[3])


def test_a_constant_torque_leaves_no_offset_with_integral_action():
    """Roll axis, plant inertia 25 % above the design, 0.02 N m from 1 s: the plain adaptive
    RST keeps an offset, the integral one none."""
    ts = 0.01
    plain = ControlDesign.from_vehicle(0.785, PAPER_I, 0.03, ts_s=ts)
    integ = plain.with_(integral=True)
    torque = lambda k: 0.02 if k >= 100 else 0.0  # noqa: E731
    heavy = 1.25 * PAPER_I[0]
    ys0, _ = fly(make_controller("arst", plain), AxisPlant(heavy, 0.03, ts), 3000, d=torque)
    ys1, us1 = fly(make_controller("arst", integ), AxisPlant(heavy, 0.03, ts), 3000, d=torque)
    assert abs(ys0[-100:]).min() > 5e-4  # rad: the offset without integral action
    assert abs(ys1[-100:]).max() < 1e-5
    assert us1[-1] == pytest.approx(-0.02, rel=1e-3)  # the integrator holds the torque
