"""The cascaded PID baseline (angle P -> rate PID) on exact sampled linear plants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from autopilot.control import ControlDesign, FlightControl, Geometry, make_controller
from autopilot.control.pid import PIDController, PIDGains, pid_gains

PAPER_I = (0.3105, 0.2112, 0.2215)


def design(ts=0.01):
    return ControlDesign.from_vehicle(0.785, PAPER_I, 0.03, ts_s=ts)


class AxisPlant:
    """Roll axis ``I thetadd = u + d`` with the actuator lag ``tau`` (0: none), exact under ZOH."""

    def __init__(self, inertia, tau, ts, y0=0.0):
        if tau > 0:
            a = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], float)
            b = np.array([0, 0, 1 / (inertia * tau)])
        else:
            a = np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]], float)
            b = np.array([0, 1 / inertia, 0])
        self.bd = np.array([0, 1 / inertia, 0])  # disturbance torque enters the acceleration
        m = np.zeros((5, 5))
        m[:3, :3] = a * ts
        m[:3, 3] = b * ts
        m[:3, 4] = self.bd * ts
        e = expm(m)
        self.phi, self.gu, self.gd = e[:3, :3], e[:3, 3], e[:3, 4]
        self.x = np.array([y0, 0.0, 0.0])

    def step(self, u, d=0.0):
        self.x = self.phi @ self.x + self.gu * u + self.gd * d


def fly(ctrl, plant, n, uc=lambda k: 0.0, d=lambda k: 0.0):
    ys, us = np.empty(n), np.empty(n)
    for k in range(n):
        y = np.array([plant.x[0], 0, 0, 0])
        rates = np.array([plant.x[1], 0, 0, 0])
        u = float(ctrl.step(y, np.array([uc(k), 0, 0, 0]), rates)[0])
        plant.step(u, d(k))
        ys[k], us[k] = y[0], u
    return ys, us


@pytest.mark.parametrize("ts", [0.2, 0.01])
def test_gains_place_the_rst_dominant_pair_on_the_sampled_double_integrator(ts):
    d = design(ts)
    g = pid_gains(d)
    k2 = g.rate_p
    k1 = g.angle_p * g.rate_p
    # closed loop of x = (angle, rate) under v = -k1 angle - k2 rate, ZOH
    m = np.array([[1 - ts * ts * k1 / 2, ts - ts * ts * k2 / 2], [-ts * k1, 1 - ts * k2]])
    z0 = math.exp(-d.poles_rad_s[0] * ts)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(m).real), [z0, z0], atol=1e-6)
    # and the kernel flies exactly that loop (P-P: no integrator, no D)
    ctrl = PIDController(d, gains=PIDGains(g.angle_p, g.rate_p, 0.0, 0.0))
    ctrl.reset(np.array([0.05, 0, 0, 0]))
    plant = AxisPlant(PAPER_I[0], 0.0, ts, y0=0.05)
    ys, _ = fly(ctrl, plant, 30)
    x = np.array([0.05, 0.0])
    for k in range(30):
        assert ys[k] == pytest.approx(x[0], abs=1e-12)
        x = m @ x


def test_integral_action_removes_a_constant_torque_offset():
    d = design(0.01)
    plant = AxisPlant(PAPER_I[0], 0.03, 0.01)
    ys, us = fly(PIDController(d), plant, 2000, d=lambda k: 0.02 if k >= 100 else 0.0)
    assert abs(ys[-100:]).max() < 1e-6  # zero steady error under 0.02 N m
    assert us[-1] == pytest.approx(-0.02, rel=1e-4)  # the integrator holds the torque
    # without the integrator the same loop keeps an offset d / (I k1)
    g = pid_gains(d)
    p_only = PIDController(d, gains=PIDGains(g.angle_p, g.rate_p, 0.0, g.rate_d))
    ys0, _ = fly(p_only, AxisPlant(PAPER_I[0], 0.03, 0.01), 2000, d=lambda k: 0.02)
    offset = 0.02 / (PAPER_I[0] * g.angle_p * g.rate_p)
    assert ys0[-1] == pytest.approx(offset, rel=1e-3)


def test_anti_windup_clamps_the_integral_term():
    d = design(0.01)
    ctrl = PIDController(d, int_limit=0.5)
    plant = AxisPlant(PAPER_I[0], 0.03, 0.01)
    big = 1.0  # needs 1/0.3105 = 3.2 rad/s^2 of integral, the clamp gives 0.5
    worst = 0.0
    for k in range(1500):
        y = np.array([plant.x[0], 0, 0, 0])
        u = float(ctrl.step(y, np.zeros(4), np.array([plant.x[1], 0, 0, 0]))[0])
        plant.step(u, big if k < 1000 else 0.0)
        worst = max(worst, abs(ctrl.internals()["phi.integral"]))
    assert worst == pytest.approx(0.5, rel=1e-12)
    # after the disturbance goes the loop recovers within a few seconds (no wound-up state)
    assert abs(plant.x[0]) < 1e-3


def test_reference_feed_forward_cuts_the_ramp_lag():
    d = design(0.01)
    ramp = lambda k: 0.2 * k * 0.01  # noqa: E731 - 0.2 rad/s
    lag = {}
    for ff in (0.0, 1.0):
        ys, _ = fly(PIDController(d, ff=ff), AxisPlant(PAPER_I[0], 0.03, 0.01), 300, uc=ramp)
        lag[ff] = ramp(299) - ys[-1]
    assert abs(lag[1.0]) < 0.1 * abs(lag[0.0])


def test_flight_control_selects_it_and_refuses_bad_input():
    from simulator import load_params

    p = load_params("realistic")
    d = ControlDesign.from_sim_params(p, ts_s=0.01)
    fc = FlightControl(d, Geometry.from_sim_params(p), controller="pid")
    assert fc.name == "pid" and fc.internals()["phi.integral"] == 0.0
    ctrl = make_controller("pid", d)
    ctrl.reset(np.zeros(4))
    before = ctrl.internals()
    with pytest.raises(ValueError, match="not finite"):
        ctrl.step(np.array([np.nan, 0, 0, 0]), np.zeros(4))
    with pytest.raises(ValueError, match="not finite"):
        ctrl.step(np.zeros(4), np.zeros(4), np.array([0, np.inf, 0, 0]))
    assert ctrl.internals() == before
    with pytest.raises(ValueError):
        PIDController(d, int_limit=-1.0)


def test_controller_names_agree_everywhere():
    """CTL_TYPE's enum, the config's names and the CLI's choices follow CONTROLLER_NAMES."""
    from autopilot import config
    from autopilot.control import CONTROLLER_NAMES
    from autopilot.parameters import DEFAULT_DEFS

    assert config.CONTROLLERS == CONTROLLER_NAMES
    ctl = next(p for p in DEFAULT_DEFS if p.name == "CTL_TYPE")
    assert tuple(n for _, n in ctl.choices) == CONTROLLER_NAMES
    assert ctl.max == len(CONTROLLER_NAMES) - 1
