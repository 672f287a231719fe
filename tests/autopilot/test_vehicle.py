"""The vehicle on the real (noise-free) simulation: modes, arming, landed state, failsafes."""

import math

import numpy as np
import pytest

from autopilot.core import FlightMode, LandedState, ResultCode
from autopilot.vehicle import ManualInput, OffboardTarget

from .conftest import fly, run, sim_of


def sticks(vehicle, throttle, roll=0.0):
    def apply(t):
        vehicle.set_manual_input(ManualInput(roll, 0.0, 0.0, throttle, t))

    return apply


def hover_at_3m(vehicle):
    vehicle.set_mode(FlightMode.ALTCTL)
    run(vehicle, 0.2)
    assert vehicle.arm().ok
    run(vehicle, 2.5, sticks(vehicle, 1.0))  # full stick: climb at MPC_Z_VEL_MAX
    run(vehicle, 2.0, sticks(vehicle, 0.5))


def test_prearm_needs_an_aligned_estimate_then_arms(vehicle):
    assert "attitude estimate not ready" in vehicle.prearm_failures()
    assert vehicle.arm().code == ResultCode.DENIED
    run(vehicle, 0.1)
    assert vehicle.prearm_failures() == []
    assert vehicle.arm().code == ResultCode.ACCEPTED and vehicle.armed
    assert any("armed" in t for _, t in vehicle.events)


def test_arming_is_refused_with_a_reason_without_a_controller(vehicle):
    run(vehicle, 0.1)
    vehicle.fc = None
    vehicle.design_error = "test"
    res = vehicle.arm(force=True)
    assert res.code == ResultCode.DENIED and "controller unavailable" in res.text


def test_altctl_climbs_at_the_stick_rate_then_holds_altitude(vehicle):
    vehicle.set_mode(FlightMode.ALTCTL)
    run(vehicle, 0.2)
    assert vehicle.arm().ok
    run(vehicle, 1.5, sticks(vehicle, 0.8))  # 0.6 of full deflection
    run(vehicle, 1.0, sticks(vehicle, 0.8))
    climb = -sim_of(vehicle).truth().velocity_ned_m_s[2]
    assert climb == pytest.approx(0.6 * vehicle.store["MPC_Z_VEL_MAX"], abs=0.15)
    run(vehicle, 3.0, sticks(vehicle, 0.5))
    h0 = sim_of(vehicle).truth().altitude_m
    run(vehicle, 3.0, sticks(vehicle, 0.5))
    tr = sim_of(vehicle).truth()
    assert abs(tr.altitude_m - h0) < 0.05
    assert max(abs(math.degrees(a)) for a in tr.euler_rad[:2]) < 0.5
    assert vehicle.landed_state == LandedState.IN_AIR


def test_estimator_follows_the_truth_in_flight_without_noise(vehicle):
    hover_at_3m(vehicle)
    worst_att, worst_alt, worst_climb = 0.0, 0.0, 0.0
    prev = sim_of(vehicle).truth()

    def check(t):
        # vehicle.est was computed from the sensors read at the previous tick (prev)
        nonlocal worst_att, worst_alt, worst_climb, prev
        e = vehicle.est
        d = np.asarray(e.euler_rad[:2]) - prev.euler_rad[:2]
        worst_att = max(worst_att, float(np.max(np.abs(d))))
        worst_alt = max(worst_alt, abs(-e.position_ned_m[2] - prev.altitude_m))
        worst_climb = max(worst_climb, abs(e.velocity_ned_m_s[2] - prev.velocity_ned_m_s[2]))
        # rolling manoeuvre (+-15 deg at 2 rad/s), yawing and climbing at once
        vehicle.set_manual_input(ManualInput(0.6 * math.sin(2 * t), 0.0, 0.3, 0.75, t))
        prev = sim_of(vehicle).truth()

    run(vehicle, 4.0, check)
    assert math.degrees(worst_att) < 0.3
    assert worst_alt < 0.05
    assert worst_climb < 0.05


def test_offboard_roll_setpoint_is_reached_and_held(vehicle):
    hover_at_3m(vehicle)
    roll = math.radians(10)

    def stream(t):
        vehicle.set_offboard_target(
            OffboardTarget((roll, 0.0, 0.0), None, (None, None, None), True, t)
        )

    stream(vehicle.time_s)
    assert vehicle.set_mode(FlightMode.OFFBOARD).ok
    run(vehicle, 5.0, stream)
    phis = []
    run(vehicle, 2.0, lambda t: (stream(t), phis.append(sim_of(vehicle).truth().euler_rad[0])))
    assert max(abs(math.degrees(p - roll)) for p in phis) < 0.5


def test_offboard_needs_setpoints_and_leaves_for_altctl_when_they_stop(vehicle):
    hover_at_3m(vehicle)
    assert vehicle.set_mode(FlightMode.OFFBOARD).code == ResultCode.TEMPORARILY_REJECTED
    t0 = vehicle.time_s
    vehicle.set_offboard_target(OffboardTarget((0.0, 0.0, 0.0), None, (None,) * 3, True, t0))
    assert vehicle.set_mode(FlightMode.OFFBOARD).ok
    run(vehicle, 0.4)
    assert vehicle.mode is FlightMode.OFFBOARD
    run(vehicle, 0.3)  # > COM_OF_LOSS_T since the last setpoint
    assert vehicle.mode is FlightMode.ALTCTL and vehicle.failsafe == "offboard"
    assert any("offboard setpoints lost" in t for _, t in vehicle.events)
    h = sim_of(vehicle).truth().altitude_m
    run(vehicle, 2.0)
    assert abs(sim_of(vehicle).truth().altitude_m - h) < 0.2  # the safe mode holds altitude


def test_landing_disarms_automatically(vehicle):
    hover_at_3m(vehicle)
    assert vehicle.disarm().code == ResultCode.DENIED  # in the air
    run(vehicle, 6.0, sticks(vehicle, 0.0))  # full descent
    assert vehicle.landed_state == LandedState.ON_GROUND
    run(vehicle, vehicle.store["COM_DISARM_LAND"] + 0.6, sticks(vehicle, 0.0))
    assert not vehicle.armed
    assert any("auto-disarmed after landing" in t for _, t in vehicle.events)


def test_armed_without_takeoff_disarms_after_com_disarm_prflt(vehicle):
    run(vehicle, 0.1)
    vehicle.arm()
    run(vehicle, vehicle.store["COM_DISARM_PRFLT"] - 0.5)
    assert vehicle.armed
    run(vehicle, 1.0)
    assert not vehicle.armed


def test_forced_disarm_in_the_air_stops_the_motors(vehicle):
    hover_at_3m(vehicle)
    assert vehicle.disarm(force=True).ok
    run(vehicle, 0.5)
    assert np.all(sim_of(vehicle).truth().rotor_speed_rad_s < 400)
    assert sim_of(vehicle).truth().velocity_ned_m_s[2] > 1.0  # falling


def test_auto_modes_are_refused_without_a_navigator(vehicle):
    for m in (FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_MISSION, FlightMode.POSCTL):
        res = vehicle.set_mode(m)
        assert res.code == ResultCode.UNSUPPORTED and "navigator" in res.text
    assert vehicle.mode is FlightMode.STABILIZED


def test_controller_parameters_apply_when_disarmed_and_are_refused_armed(vehicle):
    old = vehicle.fc
    assert vehicle.store.set("CTL_TYPE", 1) is None
    run(vehicle, 0.01)  # the redesign runs before the next control sample
    assert vehicle.fc is not old and vehicle.controller_name == "arst"
    run(vehicle, 0.1)
    vehicle.arm()
    reason = vehicle.store.set("CTL_POLE_SLOW", 5)
    assert reason is not None and "disarmed" in reason


def test_a_burst_of_controller_parameters_costs_one_redesign(vehicle):
    """Thirty CTL_* PARAM_SETs between two control samples (QGC loading a file, a flood): one
    redesign with the last values, one STATUSTEXT naming what changed."""
    said = []
    vehicle.notify = lambda severity, text: said.append(text)
    s = vehicle.store
    before = vehicle.redesigns
    for k in range(30):
        assert s.set("CTL_POLE_SLOW", 6.0 + 0.01 * k) is None
        assert s.set("CTL_ADAPT_G0", 0.5 + 0.001 * k) is None
    run(vehicle, 0.05)
    assert vehicle.redesigns == before + 1
    assert vehicle.fc.design.poles_rad_s[0] == pytest.approx(6.29)
    assert [t for t in said if "redesigned" in t] == [
        "fhybrid controller redesigned (CTL_ADAPT_G0, CTL_POLE_SLOW)"
    ]


def test_arming_right_after_a_change_flies_the_new_design(vehicle):
    """A PARAM_SET and an arm command in the same input poll: the arm redesigns first."""
    assert vehicle.store.set("CTL_TYPE", 2) is None  # no control sample in between
    before = vehicle.redesigns
    assert vehicle.arm(force=True).code == ResultCode.ACCEPTED
    assert vehicle.controller_name == "rst" and vehicle.redesigns == before + 1
    run(vehicle, 0.05)
    assert vehicle.redesigns == before + 1  # nothing left pending


def test_sim_parameters_act_on_the_running_simulation(vehicle):
    s = vehicle.store
    s.set("SIM_MOT2_EFF", 0.0)
    s.set("SIM_WIND_N", 5.0)
    assert sim_of(vehicle).motor_efficiency()[1] == 0.0
    run(vehicle, 0.1)
    assert sim_of(vehicle).truth().wind_ned_m_s[0] == pytest.approx(5.0)


def test_estimator_with_sensor_noise_stays_within_the_noise_budget():
    from autopilot.parameters import ParamStore

    store = ParamStore()
    store.set("SIM_NOISE", 1)
    v = fly(seed=7, noise=True, store=store).vehicle
    hover_at_3m(v)
    errs_att, errs_alt = [], []
    prev = sim_of(v).truth()

    def check(t):
        nonlocal prev
        e = v.est
        errs_att.append(np.max(np.abs(np.asarray(e.euler_rad[:2]) - prev.euler_rad[:2])))
        errs_alt.append(abs(-e.position_ned_m[2] - prev.altitude_m))
        v.set_manual_input(ManualInput(0.0, 0.0, 0.0, 0.5, t))
        prev = sim_of(v).truth()

    run(v, 5.0, check)
    # gyro 0.003 rad/s, accel 0.03 m/s^2 + bias, baro 0.1 m + 0.2 m bias, GPS 0.3 m / 0.05 m/s
    assert math.degrees(np.sqrt(np.mean(np.square(errs_att)))) < 1.0
    assert np.mean(errs_alt) < 0.5
    tr = sim_of(v).truth()
    assert abs(tr.altitude_m - 5.0) < 1.0 and max(abs(a) for a in tr.euler_rad[:2]) < 0.05


def test_fault_injection_and_gps_loss_are_announced(vehicle):
    run(vehicle, 0.2)
    vehicle.store.set("SIM_MOT1_EFF", 0.5)
    vehicle.store.set("SIM_GPS_FAIL", 1)
    run(vehicle, 1.5)
    texts = [t for _, t in vehicle.events]
    assert "simulation: SIM_MOT1_EFF = 0.5" in texts
    assert any("GPS position lost" in t for t in texts)
    assert not vehicle.est.position_valid
    vehicle.store.set("SIM_GPS_FAIL", 0)
    run(vehicle, 0.2)
    assert vehicle.est.position_valid and "GPS position regained" in [t for _, t in vehicle.events]


@pytest.mark.parametrize("preset", ["paper", "realistic"])
@pytest.mark.parametrize("controller", [0, 1])
def test_every_preset_and_controller_takes_off_and_hovers_level(preset, controller):
    from autopilot.parameters import ParamStore

    store = ParamStore()
    store.set("CTL_TYPE", controller)
    v = fly(preset, store=store).vehicle
    hover_at_3m(v)
    tr = sim_of(v).truth()
    assert v.armed and v.landed_state == LandedState.IN_AIR
    assert tr.altitude_m == pytest.approx(5.0, abs=0.2)  # 2.5 s at 2 m/s after the lead limit
    assert max(abs(math.degrees(a)) for a in tr.euler_rad) < 0.5


def test_disarmed_on_the_ground_the_estimator_learns_the_gyro_bias_then_stops_when_armed():
    from autopilot.estimator import BG
    from autopilot.parameters import ParamStore
    from simulator import load_params

    store = ParamStore()
    store.set("SIM_NOISE", 1)
    p = load_params("realistic")
    v = fly(seed=7, noise=True, store=store).vehicle
    run(v, 3.0)
    true_bias = np.asarray(p.sensors.gyro_bias_rad_s)
    est_bias = v.estimator.state[BG : BG + 3].copy()
    # gyro noise 3 mrad/s averaged over ~1 s: within 0.6 mrad/s of the 1-1.5 mrad/s bias
    assert np.all(np.abs(est_bias - true_bias) < 6e-4)
    assert v.arm().ok
    run(v, 0.2)  # armed: the ground averaging stops (Mahony's slow integral only)
    assert np.all(np.abs(v.estimator.state[BG : BG + 3] - est_bias) < 2e-4)
