"""The vehicle survives its own controller: adaptation only in flight, loss-of-control
detection and recovery, the OFFBOARD yaw slew (golden flights, benchmarks/golden_trajectory.py).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.control import Actuation
from autopilot.core import FlightMode, LandedState, Severity
from autopilot.parameters import ParamStore
from autopilot.vehicle import ManualInput, OffboardTarget, Vehicle

from .conftest import fly, run, sim_of


def make_vehicle(preset: str = "realistic", controller: int = 0, noise: bool = False, seed=0):
    store = ParamStore()
    store.set("CTL_TYPE", controller)
    store.set("SIM_NOISE", int(noise))
    return fly(preset, seed=seed, noise=noise, store=store).vehicle


def sticks(v: Vehicle, throttle: float, roll: float = 0.0, yaw: float = 0.0):
    return lambda t: v.set_manual_input(ManualInput(roll, 0.0, yaw, throttle, t))


def offboard(v: Vehicle, euler_deg, thrust=None):
    e = tuple(math.radians(a) for a in euler_deg)
    return lambda t: v.set_offboard_target(OffboardTarget(e, thrust, (None, None, None), True, t))


def take_off(v: Vehicle, climb_s: float = 3.0) -> None:
    """The golden flight's start: at rest, arm in ALTCTL, climb at 0.9 stick, hold."""
    run(v, 1.0)
    assert v.set_mode(FlightMode.ALTCTL).ok and v.arm().ok
    run(v, climb_s, sticks(v, 0.9))
    run(v, 2.0, sticks(v, 0.5))


def tilt_deg(v: Vehicle) -> float:
    e = sim_of(v).truth().euler_rad
    return math.degrees(max(abs(e[0]), abs(e[1])))


def critical(v: Vehicle) -> list[str]:
    return [t for s, t in v.events if s == Severity.CRITICAL]


def test_adaptation_is_frozen_on_the_ground_and_at_idle_and_runs_in_the_air():
    v = make_vehicle()
    run(v, 0.5)
    assert v.set_mode(FlightMode.ALTCTL).ok and v.arm().ok
    run(v, 0.5)  # armed, still on its legs
    assert v.landed_state == LandedState.ON_GROUND and v.fc.internals()["adaptation_frozen"] == 1.0
    run(v, 3.0, sticks(v, 0.9))
    assert v.landed_state == LandedState.IN_AIR and v.fc.internals()["adaptation_frozen"] == 0.0
    # throttle cut in STABILIZED: idle thrust in the air is not the flying plant either
    assert v.set_mode(FlightMode.STABILIZED).ok
    run(v, 0.05, sticks(v, 0.0))
    assert v.thrust_cmd_n < 0.3 * v.hover_thrust_n
    assert v.fc.internals()["adaptation_frozen"] == 1.0


@pytest.mark.parametrize("preset", ["realistic", "paper"])
def test_arst_take_off_hover_and_attitude_step_stay_bounded_with_noise(preset):
    # the golden flights: ARST's RLS diverged (thrust to 1e52 N, the vehicle tumbled); now
    # the vehicle either keeps it bounded or detects it and flies on with the nominal design
    v = make_vehicle(preset, controller=1, noise=True, seed=11)
    take_off(v)
    h_takeoff = sim_of(v).truth().altitude_m
    worst = 0.0
    for step_deg in (5.0, 0.0):
        run(v, 0.05, offboard(v, (0.0, 0.0, math.degrees(v.est.euler_rad[2]))))
        if v.mode != FlightMode.OFFBOARD:
            assert v.set_mode(FlightMode.OFFBOARD).ok
        for _ in range(30):
            run(v, 0.1, offboard(v, (step_deg, 0.0, 0.0)))
            worst = max(worst, tilt_deg(v))
    tr = sim_of(v).truth()
    assert v.armed and v.landed_state == LandedState.IN_AIR
    assert worst < 20.0, worst
    # airborne, and the attitude steps cost no altitude. (With the RLS prior from the
    # uncertainty set, issue 10, the ARST climbs more slowly under the same stick: 1.36 m after
    # the realistic take-off instead of above 2 m; it holds that height through the steps.)
    assert tr.altitude_m > 1.0 and tr.altitude_m > h_takeoff - 0.3
    assert np.all(np.isfinite(v.w_ref))
    assert abs(math.degrees(tr.euler_rad[0])) < 3.0  # back level after the step
    for text in critical(v):  # if it had to step in, it said why and what it did
        assert text.startswith("loss of control:") and "nominal design" in text


def test_a_controller_asking_beyond_reach_is_replaced_by_its_nominal_design():
    v = make_vehicle()
    take_off(v)
    diverged = v.fc
    h0 = sim_of(v).truth().altitude_m
    real_step = diverged.step

    def diverging(meas, sp):
        a = real_step(meas, sp)
        return Actuation(a.w_ref_rad_s, a.alpha_rad, a.torque_nm * 1e50, 1e52, True)

    diverged.step = diverging
    run(v, 0.04, sticks(v, 0.5))  # 4 samples: not yet (LOC_CMD_CONFIRM_S = 0.05 s)
    assert v.fc is diverged and critical(v) == []
    run(v, 0.01, sticks(v, 0.5))
    (text,) = critical(v)
    assert "commands beyond reach (thrust 1e+52 N" in text and "holding level in ALTCTL" in text
    assert v.fc is not diverged and v.failsafe == "loss of control" and v.mode == FlightMode.ALTCTL
    run(v, 3.0, sticks(v, 0.5))
    assert v.fc.internals()["adaptation_frozen"] == 1.0  # locked until disarmed
    assert tilt_deg(v) < 1.0 and sim_of(v).truth().altitude_m == pytest.approx(h0, abs=0.3)
    assert len(critical(v)) == 1


def test_a_tumble_is_detected_and_the_vehicle_levels_out_deterministically():
    def flight():
        v = make_vehicle()
        take_off(v, climb_s=4.0)
        v.store.set("SIM_DIST_L", 1.0)  # 1 N m about x (the reach of the airframe: 2.1 N m)
        for _ in range(100):
            run(v, 0.01, sticks(v, 0.5))
            if critical(v):
                break
        v.store.set("SIM_DIST_L", 0.0)
        run(v, 4.0, sticks(v, 0.5))
        return v, sim_of(v).state_vector(), [e for e in v.events if e[0] == Severity.CRITICAL]

    v, x, events = flight()
    texts = [t for _, t in events]
    # rolled over, the tilt-compensated collective (hover / cos tilt) is what trips first
    assert texts and texts[0].startswith("loss of control: commands beyond reach")
    # Two trips, and it ends on the ground, upright and armed. Root cause (docs/CONTROL.md, "The
    # seeded tumble"): not the sim_io seam (issue 9) but the robust F-Hybrid default (issue 10),
    # the same on a checkout without sim_io. The first trip now comes at 7.40 s with the vehicle
    # at roll 156 deg and still rolling over at 251 deg/s; the nominal design does not right
    # that in the 6.4 m it has, and the monitor rightly trips again when the altitude loop asks
    # 51 N on the ground. The old single trip (7.46 s, roll 66 deg, 5.94 m at the end) came
    # from plain MIT adapting through the saturated tumble until the roll reversed (-102 deg/s
    # at its trip); with any one of the three robust layers, or none adapting (the fixed RST:
    # 178 deg, 380 deg/s at its trip), the vehicle is still rolling over when it trips.
    assert len(texts) == 2 and texts[1].startswith("loss of control: commands beyond reach")
    for text in texts:
        assert text.startswith("loss of control:") and "nominal design" in text
    assert v.armed and v.mode == FlightMode.ALTCTL and tilt_deg(v) < 2.0
    assert np.all(np.isfinite(x))
    _, x2, events2 = flight()  # the same seed: the same detection, the same trajectory
    assert events2 == events and np.array_equal(x, x2)


def test_a_non_finite_controller_output_recovers_instead_of_disarming():
    v = make_vehicle()
    take_off(v)
    broken = v.fc

    def raising(meas, sp):
        raise ValueError("controller input not finite: test")

    broken.step = raising
    run(v, 0.01, sticks(v, 0.5))
    assert v.armed and v.fc is not broken
    (text,) = critical(v)
    assert text.startswith("loss of control: controller output not finite")
    run(v, 2.0, sticks(v, 0.5))
    assert tilt_deg(v) < 1.0 and v.landed_state == LandedState.IN_AIR


def test_a_non_finite_measurement_still_disarms():
    v = make_vehicle()
    take_off(v)
    real = v.estimator.update

    def nan_estimate(*args):
        return replace(real(*args), euler_rad=(math.nan, 0.0, 0.0))

    v.estimator.update = nan_estimate
    run(v, 0.01, sticks(v, 0.5))
    assert not v.armed
    assert any(t.startswith("emergency disarm: controller refused") for t in critical(v))


def test_offboard_heading_steps_slew_at_mpc_man_y_max():
    v = make_vehicle()
    take_off(v)
    psi0 = math.degrees(v.est.euler_rad[2])
    target = psi0 + 90.0
    run(v, 0.05, offboard(v, (0.0, 0.0, target)))
    assert v.set_mode(FlightMode.OFFBOARD).ok
    rate = v.store["MPC_MAN_Y_MAX"]  # deg/s
    run(v, 0.5, offboard(v, (0.0, 0.0, target)))
    psi_sp = math.degrees(v.setpoint.euler_rad[2])
    assert psi_sp - psi0 == pytest.approx(0.5 * rate, abs=0.6)
    run(v, 2.0, offboard(v, (0.0, 0.0, target)))
    assert math.degrees(v.setpoint.euler_rad[2]) == pytest.approx(target, abs=1e-6)
    assert math.degrees(v.est.euler_rad[2]) == pytest.approx(target, abs=3.0)


def test_paper_preset_survives_roll_step_with_heading_step_at_offboard_entry():
    # A guard for the golden flight's failure (paper preset, F-Hybrid: OFFBOARD roll 8 deg
    # sent with psi = 0 while heading 54 deg tumbled it, roll -146 deg, the tail servo at its
    # limit). The tumble itself needs that flight's exact noise stream and adapted state and
    # reproduces only there (benchmarks/golden_trajectory.py); the slew that removes the
    # saturation is tested above. Here: the same manoeuvre stays bounded, heading converges.
    v = make_vehicle("paper", controller=0, noise=True, seed=11)
    take_off(v)
    run(v, 2.0, sticks(v, 0.5, yaw=0.4))  # yaw away, ~60 deg
    assert abs(math.degrees(v.est.euler_rad[2])) > 45.0
    run(v, 0.05, offboard(v, (0.0, 0.0, 0.0)))
    assert v.set_mode(FlightMode.OFFBOARD).ok
    worst = 0.0
    for _ in range(30):
        run(v, 0.1, offboard(v, (8.0, 0.0, 0.0)))
        worst = max(worst, tilt_deg(v))
    assert worst < 12.0 and critical(v) == []
    assert math.degrees(sim_of(v).truth().euler_rad[0]) == pytest.approx(8.0, abs=1.5)
    assert abs(math.degrees(v.est.euler_rad[2])) < 3.0


@pytest.mark.parametrize("controller", [0, 1])
def test_no_false_alarm_on_the_ground_or_in_full_stick_flight(controller):
    v = make_vehicle(controller=controller)
    v.store.set("COM_DISARM_PRFLT", 0)
    run(v, 0.5)
    assert v.set_mode(FlightMode.ALTCTL).ok and v.arm().ok
    run(v, 10.0, sticks(v, 0.0))  # armed on its legs, stick down: the target sits 1 m below
    assert v.armed and v.landed_state == LandedState.ON_GROUND
    run(v, 3.0, sticks(v, 1.0))  # full climb
    for roll in (1.0, -1.0, 1.0, 0.0):  # full roll stick reversals (MPC_MAN_TILT)
        run(v, 1.0, sticks(v, 0.5, roll=roll))
    run(v, 1.0, sticks(v, 0.0))  # full descent
    assert critical(v) == [] and v.failsafe == "" and v.loss_of_control_count == 0


def test_a_lost_motor_is_left_to_the_motor_failsafe_not_blamed_on_the_controller():
    # the windmilling rotor slows while commanded at full speed: an actuator is gone, a new
    # controller cannot help (the navigator's motor failsafe reports it and lands)
    v = make_vehicle()
    take_off(v)
    assert v.motors_healthy
    v.store.set("SIM_MOT2_EFF", 0.0)
    run(v, 1.5, sticks(v, 0.5))
    assert critical(v) == [] and v.loss_of_control_count == 0
    assert v.loc.rotor_lost == [False, True, False]
    assert not v.motors_healthy  # SYS_STATUS motor health, from the ESC telemetry
