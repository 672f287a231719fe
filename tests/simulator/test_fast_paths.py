"""Simulation.step and Simulation.sensors run as one compiled call each; they must give exactly
what the numpy-level path (SensorModel.sample, Wind.step + kernel.advance) gives."""

from __future__ import annotations

import copy

import numpy as np

from simulator import Simulation, hover_trim, kernel
from simulator import layout as L


def _reference_sample(sim: Simulation, rng: np.random.Generator, noise: bool):
    """SensorModel.sample on the truth slices, as Simulation.sensors did before its kernel."""
    x = sim.state_vector()
    y = np.zeros(L.NY)
    kernel.outputs(x, sim.input_vector(), sim._p, y)
    return sim._sensor_model.sample(
        rng,
        noise,
        x[L.X_P : L.X_R + 1],
        y[L.Y_FSB_X : L.Y_FSB_Z + 1],
        y[L.Y_R00 : L.Y_R00 + 9].reshape(3, 3),
        x[L.X_PN : L.X_PD + 1],
        x[L.X_VN : L.X_VD + 1],
    )


def _same(a, b) -> bool:
    return all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for f in (
            "gyro_rad_s",
            "accel_m_s2",
            "mag_gauss",
            "baro_alt_m",
            "baro_pressure_pa",
            "gps_position_ned_m",
            "gps_velocity_ned_m_s",
            "gps_fix",
            "gps_satellites",
        )
    )


def test_sensors_match_the_numpy_model_through_blocks_resets_and_noise_switching(realistic):
    """Noise is drawn 64 samples at a time; the readings are those of one draw per sample,
    across block boundaries, noise switched off and on, and a reset (new streams)."""
    sim = Simulation(realistic, seed=4, noise=True)
    t = hover_trim(realistic)
    sim.reset((0.0, 0.0, -5.0), on_ground=False, motors_at_hover=True)
    rng = copy.deepcopy(sim._sensor_rng)
    for k in range(300):
        if k == 100:
            sim.set_noise(False)
        if k == 120:
            sim.set_noise(True)
        if k == 200:
            sim.reset((0.0, 0.0, -5.0), on_ground=False, motors_at_hover=True)
            rng = copy.deepcopy(sim._sensor_rng)
        noise = not 100 <= k < 120
        got = sim.sensors()
        want = _reference_sample(sim, rng, noise)
        assert _same(got, want), k
        sim.step(t.w_rad_s * (1.0 + 0.01 * np.sin(k)), t.alpha_rad, 0.01)


def test_step_matches_wind_step_plus_advance_with_turbulence_and_gusts(realistic):
    a = Simulation(realistic, seed=9)
    b = Simulation(realistic, seed=9)
    t = hover_trim(realistic)
    for s in (a, b):
        s.reset((0.0, 0.0, -5.0), on_ground=False, motors_at_hover=True)
        s.set_wind((2.0, -1.0, 0.0), 0.8)
        s.gust((3.0, 0.0, -1.0), 0.5)
    for k in range(150):
        w = t.w_rad_s * (1.0 + 0.02 * np.cos(0.3 * k))
        a.step(w, t.alpha_rad, 0.01)
        # the numpy-level step, written out
        u = b._u
        u[L.U_WREF0 : L.U_WREF0 + 3] = w
        u[L.U_ALPHA_CMD] = t.alpha_rad
        u[L.U_WIND_N : L.U_WIND_D + 1] = b._wind.step(b.time_s, 10 * b._dt)
        assert kernel.advance(b._x, u, b._p, b._dt, 10)
        b._steps += 10
        assert np.array_equal(a.state_vector(), b.state_vector()), k
        assert np.array_equal(a.input_vector(), b.input_vector()), k
        if k == 60:
            for s in (a, b):
                s.set_wind((0.0, 0.0, 0.0), 0.0)  # steady air again: the fast path


def test_truth_matches_the_state_and_outputs_it_is_read_from(realistic):
    sim = Simulation(realistic, seed=2)
    t = hover_trim(realistic)
    sim.reset((1.0, -2.0, -5.0), euler_rad=(0.1, -0.05, 0.4), on_ground=False, motors_at_hover=True)
    sim.set_wind((1.0, 0.5, 0.0), 0.3)
    sim.step(t.w_rad_s * 1.05, t.alpha_rad, 0.01)
    tr = sim.truth()
    x = sim.state_vector()
    u = sim.input_vector()
    y = np.zeros(L.NY)
    kernel.outputs(x, u, sim._p, y)
    erpm = x[L.X_W0 : L.X_W0 + 3] * (realistic.motor.pole_pairs * 60.0 / (2 * np.pi))
    want = {
        "time_s": 0.01,
        "position_ned_m": x[L.X_PN : L.X_PD + 1],
        "velocity_ned_m_s": x[L.X_VN : L.X_VD + 1],
        "velocity_body_m_s": y[L.Y_VB0 : L.Y_VB0 + 3],
        "quaternion_wxyz": x[L.X_QW : L.X_QZ + 1],
        "euler_rad": y[L.Y_EUL0 : L.Y_EUL0 + 3],
        "omega_body_rad_s": x[L.X_P : L.X_R + 1],
        "rotor_speed_rad_s": x[L.X_W0 : L.X_W0 + 3],
        "motor_current_a": x[L.X_I0 : L.X_I0 + 3],
        "motor_voltage_v": y[L.Y_VM0 : L.Y_VM0 + 3],
        "alpha_rad": x[L.X_ALPHA],
        "thrust_n": y[L.Y_T0 : L.Y_T0 + 3],
        "battery_voltage_v": y[L.Y_VBATT],
        "battery_current_a": y[L.Y_IBATT],
        "battery_remaining": y[L.Y_SOC],
        "on_ground": False,
        "specific_force_body_m_s2": y[L.Y_FSB_X : L.Y_FSB_Z + 1],
        "wind_ned_m_s": u[L.U_WIND_N : L.U_WIND_D + 1],
        "rotor_angle_rad": x[L.X_TH0 : L.X_TH0 + 3],
        "motor_erpm": erpm,
    }
    for name, value in want.items():
        assert np.array_equal(getattr(tr, name), value), name
    assert tr.altitude_m == -x[L.X_PD]
    # each Truth owns its arrays: a later step does not change a kept one
    kept = tr.position_ned_m.copy()
    sim.step(t.w_rad_s, t.alpha_rad, 0.01)
    assert np.array_equal(tr.position_ned_m, kept)
    assert not np.array_equal(sim.truth().position_ned_m, kept)
