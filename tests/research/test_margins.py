"""Margins of sampled loops against hand-computed ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ControlDesign
from autopilot.control.pid import PIDGains, pid_gains
from research.margins import pid_margins, pid_spectral_radius, rst_margins


@pytest.mark.parametrize("k", [0.5, 1.2])
def test_discrete_integrator_loop_by_hand(k):
    """L(z) = k / (z - 1): |L| = k / (2 sin(th/2)), arg L = -(pi + th)/2 on z = e^{j th}.

    Gain crossover th_c = 2 asin(k/2), PM = (pi - th_c)/2, delay margin PM / (th_c / Ts);
    phase crossover at th = pi, |L| = k/2, GM = -20 log10(k/2); Ms = max |(z-1)/(z-1+k)| =
    2/(2-k) at z = -1; the closed-loop pole is z = 1 - k."""
    ts = 0.1
    m = rst_margins(np.array([1.0, -1.0]), np.array([k]), np.array([1.0]), np.array([1.0]), ts)
    th_c = 2 * math.asin(k / 2)
    pm = (math.pi - th_c) / 2
    assert m["phase_margin_deg"] == pytest.approx(math.degrees(pm), abs=1e-3)
    assert m["crossover_rad_s"] == pytest.approx(th_c / ts, rel=1e-4)
    assert m["delay_margin_s"] == pytest.approx(pm / (th_c / ts), rel=1e-4)
    # the phase crossover sits at Nyquist, the grid's last point
    assert m["gain_margin_db"] == pytest.approx(-20 * math.log10(k / 2), abs=1e-3)
    assert m["ms"] == pytest.approx(2 / (2 - k), rel=1e-6)
    assert m["spectral_radius"] == pytest.approx(abs(1 - k), abs=1e-12)


def test_nominal_rst_reproduces_the_audited_margins():
    """Issue 10 item 6, computed independently by the audit: Ts 0.2 s roll PM 34.7 deg, GM
    5.7 dB, Ms 2.24, delay margin 135 ms (paper preset's tau_m 0.027 s)."""
    from simulator import load_params

    p = load_params("paper")
    d = ControlDesign.from_sim_params(p, ts_s=0.2)
    ch = d.channels[0]
    m = rst_margins(ch.A, ch.B, ch.R, ch.S, 0.2)
    assert m["phase_margin_deg"] == pytest.approx(34.7, abs=0.05)
    assert m["gain_margin_db"] == pytest.approx(5.7, abs=0.05)
    assert m["ms"] == pytest.approx(2.24, abs=0.005)
    assert m["delay_margin_s"] == pytest.approx(0.135, abs=0.0005)


def test_pid_loop_poles_are_the_placed_pair():
    """P-P cascade on a near-ideal actuator: the closed loop's poles are the placed z0 pair."""
    d = ControlDesign.from_vehicle(0.785, (0.3105, 0.2112, 0.2215), 0.03, ts_s=0.01)
    g = pid_gains(d)
    pp = PIDGains(g.angle_p, g.rate_p, 0.0, 0.0)
    k = 1 / 0.3105
    rho = pid_spectral_radius(pp, 1 / k, k, 1e-7, 0.01)
    assert rho == pytest.approx(math.exp(-6.0 * 0.01), abs=1e-4)
    m = pid_margins(g, 1 / k, k, 0.03, 0.01)
    assert m["spectral_radius"] < 1.0 and m["phase_margin_deg"] > 30.0
