"""Guidance loops against a point-mass tri-rotor with the attitude and altitude loops' lag.

The plant: roll/pitch/yaw follow their setpoints through a critically damped 2nd-order lag at
6 rad/s (the F-Hybrid design's dominant poles), the altitude follows the altitude setpoint
through a 2nd-order lag at 1.5 rad/s (CTL_ALT_POLE), horizontal acceleration is the tilted
thrust at 1 g vertical, ``a = g tan(tilt)`` rotated by yaw, minus ArduPilot-style linear drag
(``c_d / m = g / 15 m/s``), plus an optional constant disturbance (wind force).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import Setpoint
from autopilot.control.guidance import (
    Guidance,
    GuidanceLimits,
    GuidanceTarget,
    NavState,
    wrap_pi,
)

G = 9.80665
DT = 0.02  # guidance at 50 Hz


class LagPlant:
    """Point mass + 2nd-order attitude/altitude lags, integrated with small Euler steps."""

    def __init__(self, yaw=0.0, alt=0.0, disturbance_ne=(0.0, 0.0), w_att=6.0, w_alt=1.5):
        self.p = np.zeros(2)
        self.v = np.zeros(2)
        self.att = np.array([0.0, 0.0, yaw])
        self.att_rate = np.zeros(3)
        self.h, self.vh = alt, 0.0
        self.dist = np.array(disturbance_ne, dtype=float)
        self.w_att, self.w_alt = w_att, w_alt

    def state(self) -> NavState:
        return NavState(
            (self.p[0], self.p[1], -self.h),
            (self.v[0], self.v[1], -self.vh),
            (self.att[0], self.att[1], wrap_pi(self.att[2])),
        )

    def step(self, sp: Setpoint, dt: float) -> None:
        sub = 10
        h = dt / sub
        target = np.array(sp.euler_rad, dtype=float)
        target[2] = self.att[2] + wrap_pi(target[2] - self.att[2])
        w, wa = self.w_att, self.w_alt
        for _ in range(sub):
            acc_att = w * w * (target - self.att) - 2 * w * self.att_rate
            self.att_rate += acc_att * h
            self.att += self.att_rate * h
            phi, theta, psi = self.att
            a_fwd = -G * math.tan(theta)
            a_right = G * math.tan(phi) / math.cos(theta)
            c, s = math.cos(psi), math.sin(psi)
            a = np.array([c * a_fwd - s * a_right, s * a_fwd + c * a_right])
            a += self.dist - (G / 15.0) * self.v
            self.v += a * h
            self.p += self.v * h
            ah = wa * wa * (sp.altitude_m - self.h) - 2 * wa * self.vh
            self.vh += ah * h
            self.h += self.vh * h


def fly(guid: Guidance, plant: LagPlant, target: GuidanceTarget, seconds: float):
    log = []
    for _ in range(round(seconds / DT)):
        sp = guid.step(plant.state(), target, DT)
        plant.step(sp, DT)
        log.append((plant.p.copy(), plant.v.copy(), plant.h, sp))
    return log


def test_position_step_arrives_without_overshoot_within_speed_and_tilt_limits():
    lim = GuidanceLimits(xy_cruise_m_s=5.0, tilt_max_rad=math.radians(25))
    guid, plant = Guidance(lim), LagPlant()
    log = fly(guid, plant, GuidanceTarget(30.0, 0.0, altitude_m=0.0), 30.0)
    north = np.array([p[0] for p, *_ in log])
    speed = np.array([math.hypot(*v) for _, v, *_ in log])
    tilt = np.array([max(abs(sp.euler_rad[0]), abs(sp.euler_rad[1])) for *_, sp in log])
    assert abs(north[-1] - 30.0) < 0.1
    assert north.max() < 30.0 + 0.5  # no overshoot worth the name
    # The reference moves at exactly 5 m/s; the vehicle lags it through the attitude loop and
    # catches up, so it may exceed the cruise speed briefly, by less than 15 %.
    assert speed.max() < 5.0 * 1.15
    assert speed.max() > 4.5  # and actually used
    assert tilt.max() <= math.radians(25) + 1e-9
    first_within = np.argmax(np.abs(north - 30.0) < 0.5) * DT
    # 30 m at 5 m/s is 6 s plus acceleration and braking at 2.5 m/s^2 (about 2 s).
    assert 6.0 < first_within < 13.0


def test_tilt_direction_follows_heading():
    guid = Guidance()
    # Facing north, accelerate north: pitch nose-down (theta < 0), no roll.
    phi, theta = guid.tilt_from_acceleration(np.array([2.0, 0.0]), 0.0)
    assert theta < 0 and abs(phi) < 1e-12
    assert math.tan(-theta) * G == pytest.approx(2.0)
    # Facing east, accelerate north: north is to the left, roll left (phi < 0), no pitch.
    phi, theta = guid.tilt_from_acceleration(np.array([2.0, 0.0]), math.pi / 2)
    assert phi < 0 and abs(theta) < 1e-12
    # Facing south, accelerate east: east is to the left again.
    phi, theta = guid.tilt_from_acceleration(np.array([0.0, 1.0]), math.pi)
    assert phi < 0 and abs(theta) < 1e-12


def test_altitude_reference_is_shaped_and_lands_exactly_on_target():
    lim = GuidanceLimits(z_vel_up_m_s=2.5, z_acc_m_s2=2.0)
    guid, plant = Guidance(lim), LagPlant()
    log = fly(guid, plant, GuidanceTarget(0.0, 0.0, altitude_m=10.0), 15.0)
    ref = np.array([sp.altitude_m for *_, sp in log])
    rate = np.diff(ref) / DT
    assert ref.max() <= 10.0 + 1e-9
    assert ref[-1] == 10.0
    assert rate.max() <= 2.5 + 1e-6
    arrive = int(np.argmax(ref == 10.0))
    jerk = np.abs(np.diff(rate[: arrive - 1])) / DT
    assert jerk.max() <= 2.0 + 1e-6  # acceleration limit until the arrival
    assert abs(rate[arrive - 1]) < 0.1  # and the reference arrives at a crawl, not a jump
    assert abs(plant.h - 10.0) < 0.05
    assert max(h for *_, h, _ in log) < 10.3  # the lagging altitude loop barely overshoots


def test_descent_rate_and_leash_on_the_ground():
    guid, plant = Guidance(GuidanceLimits(z_vel_down_m_s=1.5, z_leash_m=1.5)), LagPlant(alt=0.0)
    state = plant.state()  # stays on the ground: the reference may not wind up
    for _ in range(200):
        sp = guid.step(state, GuidanceTarget(0.0, 0.0, climb_m_s=-0.7), DT)
    assert sp.altitude_m == pytest.approx(-1.5)
    for _ in range(200):
        sp = guid.step(state, GuidanceTarget(0.0, 0.0, altitude_m=20.0), DT)
    assert sp.altitude_m == pytest.approx(1.5)
    # A descent command larger than the limit is clipped to it.
    guid2, plant2 = Guidance(GuidanceLimits(z_vel_down_m_s=1.5)), LagPlant(alt=20.0)
    guid2.reset(plant2.state())
    log = fly(guid2, plant2, GuidanceTarget(0.0, 0.0, climb_m_s=-5.0), 5.0)
    ref = np.array([sp.altitude_m for *_, sp in log])
    assert (np.diff(ref) / DT).min() >= -1.5 - 1e-6


def test_yaw_turns_the_short_way_at_limited_rate_and_never_jumps():
    lim = GuidanceLimits(yaw_rate_max_rad_s=math.radians(45))
    guid, plant = Guidance(lim), LagPlant(yaw=-math.pi + 0.1)
    target = GuidanceTarget(0.0, 0.0, altitude_m=0.0, yaw_rad=math.pi - 0.1)
    meas, sps = [], []
    for _ in range(150):
        meas.append(plant.state().euler_rad[2])
        sps.append(guid.step(plant.state(), target, DT))
        plant.step(sps[-1], DT)
    log = [(None, None, None, sp) for sp in sps]
    refs = [guid.yaw_reference_rad]
    yaw_out = np.array([sp.euler_rad[2] for *_, sp in log])
    # The short way from -pi+0.1 to pi-0.1 is 0.2 rad through +-pi, not 6.08 rad round.
    assert abs(wrap_pi(plant.att[2] - (math.pi - 0.1))) < 0.02
    # The output turns no faster than the limit, and it is always given next to the measured
    # yaw (within pi), so the yaw channel sees the same 2 pi wrap as its measurement, never a
    # spurious one.
    steps = np.array([wrap_pi(d) for d in np.diff(yaw_out)])
    assert np.abs(steps).max() < math.radians(45) * DT + 0.02
    assert all(
        abs(sp.euler_rad[2] - wrap_pi(st)) <= math.pi for st, sp in zip(meas, sps, strict=True)
    )
    assert abs(wrap_pi(refs[0] - (math.pi - 0.1))) < 1e-9


def test_velocity_mode_is_clipped_to_the_hard_limit():
    guid, plant = Guidance(GuidanceLimits(xy_vel_max_m_s=3.0)), LagPlant()
    log = fly(guid, plant, GuidanceTarget(velocity_ne_m_s=(10.0, 10.0), altitude_m=0.0), 15.0)
    v = log[-1][1]
    assert math.hypot(*v) == pytest.approx(3.0, abs=0.1)
    assert math.atan2(v[1], v[0]) == pytest.approx(math.pi / 4, abs=0.02)


def test_integrator_holds_position_against_a_steady_wind():
    # A 5 m/s wind on a vehicle with 15 m/s terminal speed pushes with g/3 m/s^2... take 1 m/s^2.
    guid, plant = Guidance(), LagPlant(disturbance_ne=(0.0, 1.0))
    fly(guid, plant, GuidanceTarget(0.0, 0.0, altitude_m=0.0), 40.0)
    assert math.hypot(*plant.p) < 0.1
    assert math.hypot(*plant.v) < 0.05


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError):
        GuidanceTarget(north_m=1.0)  # east missing
    with pytest.raises(ValueError):
        GuidanceTarget(altitude_m=math.nan)
    with pytest.raises(ValueError):
        GuidanceTarget(speed_m_s=0.0)
    with pytest.raises(ValueError):
        GuidanceLimits(tilt_max_rad=math.radians(85))
    with pytest.raises(ValueError):
        GuidanceLimits(xy_acc_m_s2=math.inf)
    with pytest.raises(ValueError):
        Guidance().step(LagPlant().state(), GuidanceTarget(), 0.0)
