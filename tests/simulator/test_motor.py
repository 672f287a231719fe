"""BLDC motor + ESC: time constants implied by the parameters, and the 1 ms step vs the
fine-step RK4 reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator import Simulation, hover_trim, load_params
from simulator import layout as L
from simulator.kernel import advance
from simulator.params import pack, with_reciprocals

from .conftest import hovering, inputs


def _rise_time_63(t: np.ndarray, y: np.ndarray, y0: float, y1: float) -> float:
    target = y0 + (1.0 - math.exp(-1.0)) * (y1 - y0)
    k = int(np.argmax(y >= target))
    # linear interpolation between samples
    return float(t[k - 1] + (target - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


@pytest.mark.parametrize("preset", ["realistic", "paper"])
def test_rotor_speed_step_response_has_the_linearised_time_constant(preset):
    p = load_params(preset)
    sim = hovering(p)
    trim = hover_trim(p)
    w0 = trim.w_rad_s[0]
    cmd = trim.w_rad_s * 1.01  # small step: the linearisation holds
    ts, ws = [], []
    for _ in range(300):
        sim.step(cmd, trim.alpha_rad, 1e-3)
        ts.append(sim.time_s)
        ws.append(sim.truth().rotor_speed_rad_s[0])
    ts_a, ws_a = np.array(ts), np.array(ws)
    # the ESC's feedforward makes the final value exact
    assert ws_a[-1] == pytest.approx(cmd[0], rel=2e-4)
    tau = _rise_time_63(np.r_[0.0, ts_a], np.r_[w0, ws_a], w0, cmd[0])
    # 63 % time of the two-pole response = slow pole + about one electrical time constant
    tau_e = p.motor.inductance_h / p.motor.resistance_ohm
    assert tau == pytest.approx(p.motor_time_constant_s + tau_e, rel=0.03)
    assert 0.02 < p.motor_time_constant_s < 0.05


def test_current_follows_the_exact_electrical_exponential_on_a_locked_rotor():
    p = load_params("realistic")
    for dt in (1e-4, 1e-3):
        pk = pack(p)
        pk[L.P_JR] = 1e9  # locked rotor: w stays 0, no back-EMF
        with_reciprocals(pk)
        x = np.zeros(L.NX)
        x[L.X_QW] = 1.0
        x[L.X_PD] = -10.0
        x[L.X_BI] = 0.3
        u = inputs(w_ref=(100.0, 100.0, 100.0))
        m = p.motor
        wr = 100.0
        v = (
            m.ke_v_s_rad * wr
            + m.resistance_ohm * (m.friction_nm_s_rad * wr + p.km * wr**2) / (m.kt_nm_a)
            + m.esc_kp_v_s_rad * wr
        )
        tau_e = m.inductance_h / m.resistance_ohm
        n = round(1.5e-3 / dt)
        advance(x, u, pk, dt, n)
        expected = v / m.resistance_ohm * (1.0 - math.exp(-n * dt / tau_e))
        assert x[L.X_I0] == pytest.approx(expected, rel=1e-6)
    assert tau_e == pytest.approx(0.75e-3)


def _scenario(p, dt_call: float = 1e-3):
    """2 s airborne run with rotor and tail commands varying (zero-mean sinusoids, so the
    open-loop craft rocks by tens of degrees without tumbling): truth samples every 10 ms."""
    sim = hovering(p)
    trim = hover_trim(p)
    out = []
    n_per = round(0.01 / dt_call)
    for k in range(200):
        t = k * 0.01
        s = np.sin(2 * np.pi * np.array([2.0, 2.6, 1.4]) * t)
        w = trim.w_rad_s * (1.0 + 0.01 * s)
        alpha = trim.alpha_rad + 0.05 * math.sin(2 * np.pi * 1.0 * t)
        for _ in range(n_per):
            sim.step(w, alpha, dt_call)
        out.append(sim.truth())
    return out


def _angle_between(qa: np.ndarray, qb: np.ndarray) -> float:
    return 2.0 * math.acos(min(1.0, abs(float(qa @ qb))))


@pytest.mark.parametrize(
    ("preset", "dt"), [("realistic", 1e-3), ("paper", 1e-3), ("realistic", 5e-4)]
)
def test_fast_1ms_step_error_against_the_rk4_reference_is_small(preset, dt):
    fast = _scenario(load_params(preset, overrides={"physics_dt_s": dt}))
    ref = _scenario(load_params(preset, overrides={"integrator": "rk4", "physics_dt_s": 1e-4}))
    pairs = list(zip(fast, ref, strict=True))
    dw = max(np.max(np.abs(a.rotor_speed_rad_s - b.rotor_speed_rad_s)) for a, b in pairs)
    di = max(np.max(np.abs(a.motor_current_a - b.motor_current_a)) for a, b in pairs)
    datt = max(_angle_between(a.quaternion_wxyz, b.quaternion_wxyz) for a, b in pairs)
    dp = max(np.max(np.abs(a.position_ned_m - b.position_ned_m)) for a, b in pairs)
    swing = max(_angle_between(a.quaternion_wxyz, fast[0].quaternion_wxyz) for a in fast)
    # the run really moves: the craft swings by degrees (paper inertia) to tens of degrees
    assert swing > math.radians(2.0)
    # 1 ms fast step vs 1e-4 s RK4 (figures in the report): rotor speed within 0.01 % of
    # hover, currents within 10 mA, attitude within 0.5 % of the swing, position within 1 mm
    hover_w = hover_trim(load_params(preset)).w_rad_s[0]
    assert dw < 1e-4 * hover_w
    assert di < 0.01
    assert datt < 5e-3 * swing
    assert dp < 1e-3


def test_fast_integrator_is_stable_at_its_largest_step():
    p = load_params("realistic", overrides={"physics_dt_s": 5e-3})
    sim = hovering(p)
    trim = hover_trim(p)
    ws = []
    for _ in range(200):
        sim.step(trim.w_rad_s * 1.02, trim.alpha_rad, 5e-3)
        ws.append(sim.truth().rotor_speed_rad_s[0])
    # monotone approach to the command without oscillation, then steady
    assert ws[-1] == pytest.approx(trim.w_rad_s[0] * 1.02, rel=1e-3)
    assert np.all(np.diff(ws) > -1e-9)


def test_rk4_reference_refuses_a_step_that_does_not_resolve_the_current():
    from simulator import ParamsError

    with pytest.raises(ParamsError, match="physics_dt_s"):
        load_params("realistic", overrides={"integrator": "rk4"})


def test_battery_current_and_sag_follow_the_motor_load():
    p = load_params("realistic")
    sim = hovering(p)
    trim = hover_trim(p)
    v_hover = sim.truth().battery_voltage_v
    for _ in range(100):
        sim.step(trim.w_rad_s, trim.alpha_rad, 0.01)
    tr = sim.truth()
    p_motor = float(np.sum(tr.motor_voltage_v * tr.motor_current_a))
    # power balance through lossless ESCs plus the avionics draw
    expected_i = p_motor / tr.battery_voltage_v + p.battery.avionics_current_a
    assert tr.battery_current_a == pytest.approx(expected_i, rel=1e-3)
    # full throttle draws more current and sags the pack
    for _ in range(50):
        sim.step(np.full(3, p.max_rotor_speed_rad_s), 0.0, 0.01)
    tr2 = sim.truth()
    assert tr2.battery_current_a > 2.5 * tr.battery_current_a
    assert tr2.battery_voltage_v < v_hover - 0.5
    # charge drawn is the integral of current: remaining falls accordingly
    assert 0.98 < tr2.battery_remaining < tr.battery_remaining < 1.0


def test_battery_runs_flat_and_the_esc_voltage_limit_follows_it():
    p = load_params("realistic", overrides={"battery.capacity_ah": 0.02})
    sim = Simulation(p, noise=False)
    sim.reset(position_ned_m=(0, 0, -500.0), on_ground=False, motors_at_hover=True)
    trim = hover_trim(p)
    v = []
    for _ in range(120):
        sim.step(trim.w_rad_s, trim.alpha_rad, 0.1)
        v.append(sim.truth().battery_voltage_v)
    tr = sim.truth()
    assert tr.battery_remaining == 0.0
    # past empty the pack collapses and can no longer hold the vehicle up
    assert v[-1] < 3.0 * 3
    assert np.all(tr.rotor_speed_rad_s < 0.7 * trim.w_rad_s)
    # motor voltages cannot exceed the pack's terminal voltage
    assert np.all(tr.motor_voltage_v <= tr.battery_voltage_v + 1e-12)
