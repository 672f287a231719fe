"""Sensors (seeded noise, noise-free option), determinism, environment and faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator import Simulation, hover_trim
from simulator.sensors import isa_pressure_pa

from .conftest import hovering


def _run_with_everything(p, seed: int):
    sim = hovering(p, seed=seed, noise=True)
    sim.set_wind((2.0, -1.0, 0.0), turbulence_std_m_s=1.0)
    t = hover_trim(p)
    readings = []
    for k in range(150):
        if k == 50:
            sim.gust((0.0, 4.0, 0.0), 0.5)
        sim.step(t.w_rad_s, t.alpha_rad, 0.01)
        readings.append(sim.sensors())
    return sim.truth(), readings


def test_one_seed_reproduces_a_run_exactly_and_another_seed_differs(realistic):
    ta, ra = _run_with_everything(realistic, 42)
    tb, rb = _run_with_everything(realistic, 42)
    tc, rc = _run_with_everything(realistic, 43)
    np.testing.assert_array_equal(ta.position_ned_m, tb.position_ned_m)
    np.testing.assert_array_equal(ta.quaternion_wxyz, tb.quaternion_wxyz)
    for a, b in zip(ra, rb, strict=True):
        np.testing.assert_array_equal(a.gyro_rad_s, b.gyro_rad_s)
        np.testing.assert_array_equal(a.accel_m_s2, b.accel_m_s2)
        assert a.baro_alt_m == b.baro_alt_m
        np.testing.assert_array_equal(a.gps_position_ned_m, b.gps_position_ned_m)
    assert not np.array_equal(ta.position_ned_m, tc.position_ned_m)
    assert not np.array_equal(ra[-1].gyro_rad_s, rc[-1].gyro_rad_s)


def test_a_spawned_seed_sequence_reproduces_too(realistic):
    master = np.random.SeedSequence(99)
    child = master.spawn(1)[0]
    a = Simulation(realistic, seed=child)
    b = Simulation(realistic, seed=np.random.SeedSequence(99).spawn(1)[0])
    np.testing.assert_array_equal(a.sensors().gyro_rad_s, b.sensors().gyro_rad_s)
    c = Simulation(realistic, seed=master.spawn(1)[0])
    assert not np.array_equal(a.sensors().gyro_rad_s, c.sensors().gyro_rad_s)


def test_reset_restarts_the_random_streams(realistic):
    sim = hovering(realistic, seed=5, noise=True)
    first = [sim.sensors().gyro_rad_s for _ in range(3)]
    t = hover_trim(realistic)
    sim.reset(
        position_ned_m=(0, 0, -20.0),
        euler_rad=(t.roll_rad, 0, 0),
        on_ground=False,
        motors_at_hover=True,
    )
    again = [sim.sensors().gyro_rad_s for _ in range(3)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_noise_free_sensors_read_the_truth(realistic):
    sim = hovering(realistic, noise=False)
    t = hover_trim(realistic)
    for _ in range(20):
        sim.step(t.w_rad_s * np.array([1.01, 0.99, 1.0]), t.alpha_rad, 0.01)
    tr, s = sim.truth(), sim.sensors()
    np.testing.assert_array_equal(s.gyro_rad_s, tr.omega_body_rad_s)
    np.testing.assert_array_equal(s.accel_m_s2, tr.specific_force_body_m_s2)
    assert s.baro_alt_m == tr.altitude_m
    np.testing.assert_array_equal(s.gps_position_ned_m, tr.position_ned_m)
    np.testing.assert_array_equal(s.gps_velocity_ned_m_s, tr.velocity_ned_m_s)
    assert s.gps_fix == 3
    # hover: specific force is the thrust over the mass, upward in the body
    fz = -(tr.thrust_n[0] + tr.thrust_n[1] + tr.thrust_n[2] * math.cos(tr.alpha_rad))
    assert tr.specific_force_body_m_s2[2] == pytest.approx(
        fz / realistic.mass_kg
        - realistic.drag_coeff_n_s_m / realistic.mass_kg * tr.velocity_body_m_s[2],
        rel=1e-9,
    )


def test_sensor_noise_and_bias_have_the_configured_statistics(realistic):
    sim = hovering(realistic, seed=3, noise=True)
    g = np.array([sim.sensors().gyro_rad_s for _ in range(4000)])
    sp = realistic.sensors
    np.testing.assert_allclose(
        g.mean(axis=0), sp.gyro_bias_rad_s, atol=4 * sp.gyro_noise_rad_s / 63
    )
    np.testing.assert_allclose(g.std(axis=0), sp.gyro_noise_rad_s, rtol=0.05)
    b = np.array([sim.sensors().baro_alt_m for _ in range(4000)])
    assert b.mean() == pytest.approx(20.0 + sp.baro_bias_m, abs=4 * sp.baro_noise_m / 63)
    sim.set_noise(False)
    assert sim.sensors().baro_alt_m == pytest.approx(20.0)


def test_magnetometer_and_gps_offsets_are_configurable():
    from simulator import load_params

    p = load_params(
        overrides={
            "sensors.mag_bias_gauss": [0.05, 0.0, -0.02],
            "sensors.gps_position_bias_m": [1.0, -2.0, 0.5],
            "sensors.mag_noise_gauss": 0.0,
            "sensors.gps_position_noise_m": 0.0,
        }
    )
    sim = hovering(p, noise=True)
    s = sim.sensors()
    tr = sim.truth()
    np.testing.assert_allclose(s.gps_position_ned_m - tr.position_ned_m, [1.0, -2.0, 0.5])
    sim.set_noise(False)
    np.testing.assert_allclose(s.mag_gauss - sim.sensors().mag_gauss, [0.05, 0.0, -0.02])


def test_magnetometer_turns_with_yaw_and_barometer_follows_isa():
    from simulator import load_params

    p = load_params("realistic", overrides={"environment.ground_altitude_amsl_m": 500.0})
    sim = Simulation(p, noise=False)
    sim.reset(position_ned_m=(0, 0, -100.0), euler_rad=(0, 0, math.pi / 2), on_ground=False)
    s = sim.sensors()
    bn, be, bd = p.sensors.mag_field_ned_gauss
    # nose east: north appears on the body's left (-y)
    np.testing.assert_allclose(s.mag_gauss, [be, -bn, bd], atol=1e-12)
    assert s.baro_pressure_pa == pytest.approx(isa_pressure_pa(600.0))
    assert isa_pressure_pa(0.0) == pytest.approx(101325.0)
    assert isa_pressure_pa(1000.0) == pytest.approx(89874.6, rel=1e-4)


def test_steady_wind_carries_the_craft_to_the_wind_speed(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(position_ned_m=(0, 0, -1000.0), on_ground=False)
    sim.set_wind((3.0, 0.0, 0.0), 0.0)
    for _ in range(200):
        sim.step(np.zeros(3), 0.0, 0.1)
    # linear drag relaxes air-relative velocity; horizontally the craft drifts with the wind
    tau = realistic.mass_kg / realistic.drag_coeff_n_s_m
    assert sim.truth().velocity_ned_m_s[0] == pytest.approx(3.0 * (1 - math.exp(-20 / tau)))


def test_gust_has_the_one_minus_cosine_shape(realistic):
    sim = hovering(realistic)
    t = hover_trim(realistic)
    sim.gust((0.0, 5.0, 0.0), 1.0)
    winds = []
    for _ in range(120):
        sim.step(t.w_rad_s, t.alpha_rad, 0.01)
        winds.append(sim.truth().wind_ned_m_s[1])
    winds = np.array(winds)
    assert winds.max() == pytest.approx(5.0, rel=1e-3)
    assert 0.45 < (np.argmax(winds) + 0.5) * 0.01 < 0.55
    assert winds[-1] == 0.0
    assert sim.truth().velocity_ned_m_s[1] > 0.1  # the gust pushed it east


def test_turbulence_has_the_configured_spread(realistic):
    sim = hovering(realistic, seed=11)
    sim.set_wind((0.0, 0.0, 0.0), turbulence_std_m_s=2.0)
    t = hover_trim(realistic)
    w = []
    for _ in range(3000):
        sim.step(t.w_rad_s, t.alpha_rad, 0.1)
        w.append(sim.truth().wind_ned_m_s)
    w = np.array(w)
    # 300 s against a 2 s correlation time: ~75 independent samples per axis
    assert np.mean(w.std(axis=0)) == pytest.approx(2.0, rel=0.15)
    # neighbouring 0.1 s samples are correlated by exp(-0.1 / 2)
    c = np.corrcoef(w[:-1, 0], w[1:, 0])[0, 1]
    assert c == pytest.approx(math.exp(-0.05), abs=0.02)


def test_motor_loss_stops_the_rotor_and_its_thrust(realistic):
    sim = hovering(realistic)
    t = hover_trim(realistic)
    sim.set_motor_efficiency(2, 0.0)
    for _ in range(50):
        sim.step(t.w_rad_s, t.alpha_rad, 0.01)
    tr = sim.truth()
    assert tr.thrust_n[2] == 0.0
    assert tr.motor_current_a[2] == 0.0
    assert tr.motor_voltage_v[2] == 0.0
    # the dead rear rotor: the craft pitches nose up and falls
    assert tr.euler_rad[1] > math.radians(5.0)
    assert tr.velocity_ned_m_s[2] > 0.1


def test_partial_efficiency_scales_thrust(realistic):
    sim = hovering(realistic)
    sim.set_motor_efficiency(0, 0.6)
    tr = sim.truth()
    assert tr.thrust_n[0] == pytest.approx(0.6 * tr.thrust_n[1])
    np.testing.assert_allclose(sim.motor_efficiency(), [0.6, 1.0, 1.0])


def test_stuck_servo_holds_its_angle(realistic):
    sim = hovering(realistic)
    sim.set_servo_stuck(0.1)
    for _ in range(30):
        sim.step(hover_trim(realistic).w_rad_s, -0.5, 0.01)
    assert sim.truth().alpha_rad == 0.1
    sim.set_servo_stuck(None)
    for _ in range(50):
        sim.step(hover_trim(realistic).w_rad_s, -0.5, 0.01)
    # free again: first-order lag, tau 0.05 s, towards -0.5 rad
    assert sim.truth().alpha_rad == pytest.approx(-0.5 + 0.6 * math.exp(-0.5 / 0.05), abs=1e-3)


def test_servo_command_saturates_at_the_limit(realistic):
    sim = hovering(realistic)
    for _ in range(100):
        sim.step(hover_trim(realistic).w_rad_s, 5.0, 0.01)
    assert sim.truth().alpha_rad == pytest.approx(realistic.servo_limit_rad, rel=1e-6)


def test_disturbance_torque_gives_the_expected_angular_acceleration(paper):
    sim = hovering(paper)
    t = hover_trim(paper)
    sim.set_disturbance_torque((0.02, 0.0, 0.0))
    sim.step(t.w_rad_s, t.alpha_rad, 0.01)
    p_rate = sim.truth().omega_body_rad_s[0]
    assert p_rate == pytest.approx(0.02 / paper.inertia_kg_m2[0] * 0.01, rel=1e-3)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s: s.step((1.0, 2.0), 0.0, 0.01), "3 values"),
        (lambda s: s.step((1.0, float("nan"), 1.0), 0.0, 0.01), "finite"),
        (lambda s: s.step((1.0, -5.0, 1.0), 0.0, 0.01), ">= 0"),
        (lambda s: s.step((1.0, 1.0, 1.0), float("inf"), 0.01), "alpha_cmd_rad"),
        (lambda s: s.step((1.0, 1.0, 1.0), 0.0, 0.0105), "multiple"),
        (lambda s: s.step((1.0, 1.0, 1.0), 0.0, -0.01), "dt_s"),
        (lambda s: s.set_motor_efficiency(3, 0.5), "index"),
        (lambda s: s.set_motor_efficiency(0, 1.5), r"\[0, 1\]"),
        (lambda s: s.set_motor_efficiency(0, float("nan")), r"\[0, 1\]"),
        (lambda s: s.set_servo_stuck(3.0), "within"),
        (lambda s: s.set_wind((1.0, 0.0), 0.0), "3 values"),
        (lambda s: s.set_wind((1.0, 0.0, 0.0), -1.0), "turbulence"),
        (lambda s: s.gust((1.0, 0.0, 0.0), 0.0), "duration"),
        (lambda s: s.set_disturbance_torque((0.0, float("inf"), 0.0)), "finite"),
    ],
)
def test_bad_inputs_are_refused_and_leave_the_state_untouched(realistic, call, match):
    sim = hovering(realistic)
    before = sim.state_vector()
    with pytest.raises(ValueError, match=match):
        call(sim)
    np.testing.assert_array_equal(sim.state_vector(), before)
    assert sim.time_s == 0.0


def test_a_diverging_step_is_rolled_back_with_a_clear_error(realistic):
    from simulator import SimulationDiverged

    sim = hovering(realistic)
    sim.set_disturbance_torque((1e308, 1e308, 0.0))
    before = sim.state_vector()
    with pytest.raises(SimulationDiverged, match="rolled back"):
        for _ in range(100):
            before = sim.state_vector()
            sim.step(hover_trim(realistic).w_rad_s, 0.0, 0.01)
    np.testing.assert_array_equal(sim.state_vector(), before)
    assert np.all(np.isfinite(sim.state_vector()))


def test_bad_construction_is_refused(realistic):
    with pytest.raises(TypeError, match="SimParams"):
        Simulation({"mass_kg": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed"):
        Simulation(realistic, seed=-1)


def test_rotor_angle_and_electrical_rpm(realistic):
    sim = hovering(realistic)
    t = hover_trim(realistic)
    sim.step(t.w_rad_s, t.alpha_rad, 0.01)
    tr = sim.truth()
    np.testing.assert_allclose(tr.rotor_angle_rad, (t.w_rad_s * 0.01) % (2 * math.pi), rtol=1e-6)
    rpm = t.w_rad_s * 60 / (2 * math.pi)
    np.testing.assert_allclose(tr.motor_erpm, rpm * realistic.motor.pole_pairs, rtol=1e-6)
