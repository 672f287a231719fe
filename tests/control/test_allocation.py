"""Closed-form allocation, its saturation priorities, and FlightControl."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import (
    ControlDesign,
    FlightControl,
    Geometry,
    Measurement,
    Setpoint,
    allocate,
)

GEO = Geometry(0.305, 1.1e-5, 1.8e-7, 850.0, math.radians(60.0))
MASS = 0.9
G = 9.80665


def forces_and_moments(w, alpha, g=GEO):
    """Thrust and moments of rotor speeds and tail angle (CONTROL_SPEC §1, written again)."""
    F = g.kf * np.asarray(w) ** 2
    l, b = g.arm_length_m, g.arm_length_m * math.sin(math.pi / 3)
    d = (-1.0, 1.0, 1.0)
    col = F[0] + F[1] + F[2] * math.cos(alpha)
    L = b * (F[0] - F[1])
    # the tilted tail's reaction torque has a pitch part -d3 km w3^2 sin(alpha)
    M = (
        l / 2 * (F[0] + F[1])
        - l * F[2] * math.cos(alpha)
        - d[2] * g.km * w[2] ** 2 * math.sin(alpha)
    )
    N = -l * F[2] * math.sin(alpha) + g.km * (
        d[0] * w[0] ** 2 + d[1] * w[1] ** 2 + d[2] * w[2] ** 2 * math.cos(alpha)
    )
    return np.array([col, L, M, N])


def test_hover_trim_matches_spec():
    a = allocate(MASS * G, 0, 0, 0, GEO)
    # equal thrust on all three rotors, tail tilted by atan(km / (kf l)) to cancel rotor 3's torque
    F = GEO.kf * a.w_ref_rad_s**2
    # simulator/trim.py: tan(alpha) = km/(kf l) and F1 + F2 = 2 F3 / cos(alpha)
    assert a.alpha_rad == pytest.approx(math.atan(GEO.km / (GEO.kf * GEO.arm_length_m)), rel=1e-9)
    assert F[0] == pytest.approx(F[1], rel=1e-12)
    assert F[0] + F[1] == pytest.approx(2 * F[2] / math.cos(a.alpha_rad), rel=1e-9)
    assert not a.saturated


def test_feasible_commands_are_delivered_exactly():
    rng = np.random.default_rng(11)
    for _ in range(300):
        cmd = np.array([rng.uniform(5, 12), *rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.1, 0.1)])
        a = allocate(*cmd, GEO)
        if a.saturated:
            continue
        np.testing.assert_allclose(forces_and_moments(a.w_ref_rad_s, a.alpha_rad), cmd, atol=1e-9)
        np.testing.assert_allclose(a.delivered, cmd, atol=1e-9)


def test_roll_pitch_kept_before_thrust():
    # ask for more collective than the rotors can give together with a big roll moment
    fmax = GEO.max_thrust_n
    a = allocate(3 * fmax, 1.0, 0.0, 0.0, GEO)
    assert a.saturated
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad)
    assert got[1] == pytest.approx(1.0, rel=1e-6)  # roll whole
    assert got[0] < 3 * fmax  # thrust gave way
    assert np.all(a.w_ref_rad_s <= GEO.max_rotor_speed_rad_s + 1e-9)


def test_infeasible_attitude_scaled_keeping_direction():
    a = allocate(10.0, 20.0, 10.0, 0.0, GEO)
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad)
    assert a.saturated
    # L:M ratio kept, up to the tail's reaction torque (its F3s changes with the collective)
    assert got[2] / got[1] == pytest.approx(0.5, rel=0.1)
    assert 0 < got[1] < 20.0


def test_yaw_limited_by_servo():
    a = allocate(MASS * G, 0.0, 0.0, 5.0, GEO)
    assert a.saturated
    assert abs(a.alpha_rad) == pytest.approx(GEO.servo_limit_rad, rel=1e-9)
    assert forces_and_moments(a.w_ref_rad_s, a.alpha_rad)[3] * 5.0 > 0  # right direction


@pytest.mark.parametrize(
    "cmd",
    [
        (0, 0, 0, 0),
        (-50, 0, 0, 0),
        (1e9, 1e9, -1e9, 1e9),
        (0, -1e-300, 1e300, 0),
        (5, 1e6, 0, -1e6),
        (1e-12, 0, 0, 1),
    ],
)
def test_never_nan_always_in_limits(cmd):
    a = allocate(*cmd, GEO)
    assert np.all(np.isfinite(a.w_ref_rad_s)) and math.isfinite(a.alpha_rad)
    assert np.all(a.w_ref_rad_s >= 0) and np.all(a.w_ref_rad_s <= GEO.max_rotor_speed_rad_s + 1e-9)
    assert abs(a.alpha_rad) <= GEO.servo_limit_rad + 1e-12


HUGE = (1e52, 1e200, 1.7e308)  # a diverged ARST asked 1e52 N; up to the float maximum


@pytest.mark.parametrize("mag", HUGE)
@pytest.mark.parametrize("lag", [(0.0, 0.0), (0.4, 0.6)])
def test_huge_finite_commands_saturate_instead_of_overflowing(mag, lag):
    # every sign pattern of (Col, Lat, Lon, Ped) at this magnitude: rotor speeds and tail angle
    # finite and within limits, and the delivered wrench is what those commands make
    for signs in np.ndindex(3, 3, 3, 3):
        cmd = [(k - 1) * mag for k in signs]
        a = allocate(*cmd, GEO, alpha_now_rad=lag[0], lag_frac=lag[1])
        assert np.all(np.isfinite(a.w_ref_rad_s)) and math.isfinite(a.alpha_rad), cmd
        assert np.all(a.w_ref_rad_s >= 0.0), cmd
        assert np.all(a.w_ref_rad_s <= GEO.max_rotor_speed_rad_s * (1 + 1e-12)), cmd
        assert abs(a.alpha_rad) <= GEO.servo_limit_rad + 1e-12, cmd
        assert np.all(np.isfinite(a.delivered)), cmd
        assert a.saturated or not any(cmd), cmd


def test_huge_collective_still_keeps_the_attitude_moments_whole():
    # priority survives the input box: roll/pitch first, thrust gives way
    a = allocate(1e52, 0.3, -0.2, 0.0, GEO)
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad)
    assert got[1] == pytest.approx(0.3, rel=1e-6) and got[2] == pytest.approx(-0.2, rel=1e-6)
    assert got[0] == pytest.approx(a.delivered[0]) and got[0] <= 3 * GEO.max_thrust_n


def test_huge_roll_and_pitch_keep_their_direction():
    # scaled together in the box as in step 1: L:M = 2:1 asked, about 2:1 delivered
    a = allocate(MASS * G, 2e52, 1e52, 0.0, GEO)
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad)
    assert got[1] > 0 and got[2] > 0
    assert got[1] / got[2] == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("col", [30.0, 100.0, 1e3, -20.0])
def test_an_unreachable_collective_leaks_no_pitch_or_yaw(col):
    # The tail coupling (F3s depends on the collective) used to be evaluated with the
    # collective as asked: 1000 N with (L, M, N) = (0.2, 0.1, 0) delivered (0.09, -1.25,
    # 0.31) N m on the paper airframe. Now the moments come whole, the collective gives way.
    from simulator import load_params

    g = Geometry.from_sim_params(load_params("paper"))
    a = allocate(col, 0.2, 0.1, 0.0, g)
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad, g)
    np.testing.assert_allclose(got[1:], [0.2, 0.1, 0.0], atol=1e-9)
    assert a.saturated and 0.0 <= got[0] <= 3 * g.max_thrust_n


def test_a_reachable_command_is_not_touched_by_the_input_box():
    # the largest roll moment the rotors make (F1 = F_max, F2 = 0) at a collective that holds it
    fmax = GEO.max_thrust_n
    b = GEO.arm_length_m * math.sin(math.pi / 3)
    a = allocate(1.5 * fmax, 0.999 * b * fmax, 0.0, 0.0, GEO)
    got = forces_and_moments(a.w_ref_rad_s, a.alpha_rad)
    assert got[1] == pytest.approx(0.999 * b * fmax, rel=1e-6)


def test_non_finite_command_refused():
    with pytest.raises(ValueError, match="not finite"):
        allocate(float("nan"), 0, 0, 0, GEO)
    with pytest.raises(ValueError):
        Geometry(0.305, -1.0, 1.8e-7, 850.0, 1.0)
    with pytest.raises(ValueError):
        Geometry(0.305, 1e-5, 1.8e-7, 850.0, 2.0)


def make_fc(name="fhybrid"):
    d = ControlDesign.from_vehicle(MASS, (0.0115, 0.0115, 0.0215), 0.03, ts_s=0.01)
    return FlightControl(d, GEO, controller=name)


@pytest.mark.parametrize("name", ["fhybrid", "arst"])
def test_flightcontrol_on_target_gives_hover(name):
    fc = make_fc(name)
    m = Measurement((0.0, 0.0, 0.3), (0, 0, 0), 5.0, 0.0)
    for _ in range(5):
        act = fc.step(m, Setpoint((0.0, 0.0, 0.3), altitude_m=5.0))
    np.testing.assert_allclose(act.torque_nm, 0.0, atol=1e-9)
    assert act.thrust_n == pytest.approx(MASS * G, rel=1e-9)
    np.testing.assert_allclose(
        forces_and_moments(act.w_ref_rad_s, act.alpha_rad), [MASS * G, 0, 0, 0], atol=1e-9
    )
    assert not act.saturated


def test_flightcontrol_signs_and_modes():
    fc = make_fc()
    m = Measurement((0.0, 0.0, 0.0), (0, 0, 0), 2.0, 0.0)
    fc.reset(m)
    a = fc.step(m, Setpoint((0.1, -0.1, 0.1), altitude_m=3.0))
    assert a.torque_nm[0] > 0 and a.torque_nm[1] < 0 and a.torque_nm[2] > 0
    assert a.thrust_n > MASS * G  # climb
    # direct thrust bypasses the altitude loop
    b = fc.step(m, Setpoint((0.0, 0.0, 0.0), thrust_n=4.0))
    assert b.thrust_n == 4.0
    # tilt compensation: level hold at 20 deg roll needs 1/cos(20 deg) more collective
    fc2 = make_fc()
    m2 = Measurement((math.radians(20), 0.0, 0.0), (0, 0, 0), 2.0, 0.0)
    fc2.reset(m2)
    c = fc2.step(m2, Setpoint((math.radians(20), 0.0, 0.0), altitude_m=2.0))
    assert c.thrust_n == pytest.approx(MASS * G / math.cos(math.radians(20)), rel=1e-9)


def test_yaw_rate_setpoint_integrates():
    fc = make_fc()
    m = Measurement((0.0, 0.0, 3.1), (0, 0, 0), 2.0, 0.0)
    fc.reset(m)
    for _ in range(10):
        fc.step(m, Setpoint((0.0, 0.0, 0.0), yaw_rate_rad_s=1.0))
    # 10 samples of 0.01 s at 1 rad/s from 3.1 rad: 3.2 rad, wrapped into (-pi, pi]
    assert fc.internals()["psi_sp_rad"] == pytest.approx(3.2 - 2 * math.pi, abs=1e-9)
    assert fc.psi_sp_rad == fc.internals()["psi_sp_rad"]


def test_flightcontrol_refuses_bad_input():
    fc = make_fc()
    good = Measurement((0.0, 0.0, 0.0), (0, 0, 0), 2.0, 0.0)
    fc.reset(good)
    with pytest.raises(ValueError, match="measurement not finite"):
        fc.step(Measurement((math.nan, 0, 0), (0, 0, 0), 2.0, 0.0), Setpoint((0, 0, 0)))
    with pytest.raises(ValueError, match="euler_rad"):
        fc.step(good, Setpoint((0, math.inf, 0)))
    with pytest.raises(ValueError, match="thrust_n"):
        fc.step(good, Setpoint((0, 0, 0), thrust_n=-1.0))
    with pytest.raises(ValueError, match="altitude_m"):
        fc.step(good, Setpoint((0, 0, 0), altitude_m=math.nan))
    with pytest.raises(ValueError, match="3 entries"):
        fc.step(good, Setpoint((0, 0)))
    # still works afterwards
    assert np.all(np.isfinite(fc.step(good, Setpoint((0, 0, 0))).w_ref_rad_s))


def test_decoupling_feedforward_cancels_the_cross_terms():
    """On target with body rates, the torque asked is w x (I w) + w x h_rotors, the terms the
    rigid body (simulator/kernel.py) adds, written here again."""
    inertia = (0.0115, 0.0115, 0.0215)
    jr = 7.5e-5
    geo = Geometry(0.305, 1.1e-5, 1.8e-7, 850.0, math.radians(60.0), jr, 0.05)
    d = ControlDesign.from_vehicle(MASS, inertia, 0.03, ts_s=0.01)
    fc = FlightControl(d, geo)
    om = np.array([0.3, -0.2, 0.5])
    m = Measurement((0.0, 0.0, 0.0), tuple(om), 2.0, 0.0)
    fc.reset(m)
    hover = allocate(MASS * G, 0, 0, 0, geo)
    act = fc.step(m, Setpoint((0.0, 0.0, 0.0), altitude_m=2.0))
    w, a = hover.w_ref_rad_s, hover.alpha_rad
    h = jr * np.array([0.0, w[2] * math.sin(a), -(-w[0] + w[1] + w[2] * math.cos(a))])
    want = np.cross(om, np.array(inertia) * om) + np.cross(om, h)
    # plus the pitch part of the tail-tilt gyroscopic torque: the tail moves from the hover
    # angle towards the new command with the servo lag, turning rotor 3's momentum
    first = allocate(MASS * G, *want, geo)
    a_end = first.alpha_rad + (a - first.alpha_rad) * math.exp(-0.01 / 0.05)
    kick = jr * first.w_ref_rad_s[2] * (a_end - a) / 0.01
    want[1] += kick * math.cos(0.5 * (a_end + a))
    assert abs(kick) > 1e-5  # the case does exercise it
    np.testing.assert_allclose(act.torque_nm, want, rtol=1e-6, atol=1e-9)
    off = FlightControl(d, geo, decouple=False)
    off.reset(m)
    np.testing.assert_allclose(
        off.step(m, Setpoint((0.0, 0.0, 0.0), altitude_m=2.0)).torque_nm, 0.0, atol=1e-12
    )


def test_freeze_adaptation_through_flightcontrol():
    fc = make_fc()
    fc.freeze_adaptation(True)
    assert fc.internals()["adaptation_frozen"] == 1.0
    fc.freeze_adaptation(False)
    assert fc.internals()["adaptation_frozen"] == 0.0
