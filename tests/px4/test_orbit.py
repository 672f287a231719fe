"""DO_ORBIT flown in the full simulation (physics, sensor noise, estimator, F-Hybrid, guidance):
ORBIT is entered only with an orbit, the circle has the commanded radius, speed and direction,
and the yaw behaviour is honoured. The MAVLink side is tests/e2e/test_px4_orbit.py."""

from __future__ import annotations

import itertools
import math

import pytest

from autopilot.core import FlightMode, ResultCode
from autopilot.geo import DEFAULT_HOME, Home
from autopilot.navigation.mission_items import MissionStore
from autopilot.navigation.navigator import ORBIT_YAW_CENTRE, ORBIT_YAW_TANGENT, Orbit
from autopilot.navigation.params import register_params
from autopilot.navigation.vehicle_navigator import VehicleNavigator
from autopilot.parameters import ParamStore
from autopilot.sim_io import headless_flight

HOME = Home(*DEFAULT_HOME)


def airborne():
    store = ParamStore()
    register_params(store)
    assert store.set("SIM_NOISE", 1) is None
    flight = headless_flight(noise=True, store=store, home=HOME, seed=3)
    v = flight.vehicle
    nav = VehicleNavigator(MissionStore(), store, HOME, v.notify)
    v.navigator = nav
    flight.run(1.0)
    assert v.arm().ok
    assert v.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: nav.takeoff(s, 10.0)).ok
    flight.run(40.0, until=lambda f: v.mode == FlightMode.AUTO_LOITER)
    assert v.mode == FlightMode.AUTO_LOITER
    return flight, v, nav


def orbit(v, nav, o: Orbit):
    nav.orbit_pending = o
    try:
        return v.nav_command(FlightMode.ORBIT, lambda s: nav.orbit(s, o))
    finally:
        nav.orbit_pending = None


def fly_circle(flight, v, o: Orbit, seconds: float):
    sim = flight.bridge.sim
    trace = []

    def watch(_f) -> bool:
        t = sim.truth()
        n, e, d = t.position_ned_m
        vn, ve, _ = t.velocity_ned_m_s
        trace.append((v.time_s, n, e, -d, math.hypot(vn, ve), v.est.euler_rad[2]))
        return False

    flight.run(seconds, until=watch)
    return trace


@pytest.mark.slow
def test_orbit_radius_speed_direction_and_yaw():
    flight, v, nav = airborne()
    # ORBIT is not a mode one selects: it needs the command's centre and radius (PX4).
    res = v.set_mode(FlightMode.ORBIT)
    assert res.code == ResultCode.DENIED and "DO_ORBIT" in res.text
    for o in (
        Orbit(15.0, 5.0, 12.0, 10.0, 2.0, ORBIT_YAW_CENTRE),  # clockwise, face the centre
        Orbit(15.0, 5.0, 12.0, -8.0, 3.0, ORBIT_YAW_TANGENT),  # counter-clockwise, tangent
    ):
        assert orbit(v, nav, o).ok
        assert v.mode == FlightMode.ORBIT and nav.nav.current_orbit == o
        trace = fly_circle(flight, v, o, 70.0)
        steady = [r for r in trace if r[0] >= trace[0][0] + 30.0]  # approach done
        radius_err = [
            abs(math.hypot(n - o.north_m, e - o.east_m) - abs(o.radius_m))
            for _, n, e, _, _, _ in steady
        ]
        speeds = [r[4] for r in steady]
        assert max(radius_err) < 0.5, f"radius error up to {max(radius_err):.2f} m"
        assert abs(sum(speeds) / len(speeds) - o.speed_m_s) < 0.1
        assert max(abs(s - o.speed_m_s) for s in speeds) < 0.3
        assert all(abs(a - o.alt_m) < 0.5 for _, _, _, a, _, _ in steady)
        # direction: the bearing from the centre turns clockwise (increasing) for radius > 0
        bearings = [math.atan2(e - o.east_m, n - o.north_m) for _, n, e, _, _, _ in steady]
        swept = sum(math.remainder(b1 - b0, math.tau) for b0, b1 in itertools.pairwise(bearings))
        duration = steady[-1][0] - steady[0][0]
        expected = math.copysign(o.speed_m_s / abs(o.radius_m) * duration, o.radius_m)
        assert swept == pytest.approx(expected, rel=0.05)
        # yaw: facing the centre, or along the flight path
        yaw_err = []
        for _, n, e, _, _, yaw in steady[::50]:
            to_centre = math.atan2(o.east_m - e, o.north_m - n)
            want = (
                to_centre
                if o.yaw_behaviour == ORBIT_YAW_CENTRE
                else (to_centre + math.copysign(math.pi / 2, -o.radius_m))
            )
            yaw_err.append(math.degrees(abs(math.remainder(yaw - want, math.tau))))
        print(
            f"orbit {o.radius_m:g} m at {o.speed_m_s:g} m/s: radius error max "
            f"{max(radius_err):.2f} m, speed {min(speeds):.2f}..{max(speeds):.2f} m/s, "
            f"yaw error max {max(yaw_err):.1f} deg"
        )
        assert max(yaw_err) < 8.0
    # leaving ORBIT ends it
    assert v.set_mode(FlightMode.AUTO_LOITER).ok
    flight.run(0.2)
    assert nav.nav.current_orbit is None
