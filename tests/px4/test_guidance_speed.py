"""MPC_XY_CRUISE and DO_CHANGE_SPEED are limits (issue 14): the square mission in the full
simulation (physics, sensor noise, estimator, F-Hybrid, guidance) never flies more than 5 %
above the commanded speed. Before the fix the guidance asked for up to 1.2x the speed when the
lagging vehicle caught up its reference: 5.8 m/s at cruise 5, 4.9 m/s after DO_CHANGE_SPEED 4.
"""

from __future__ import annotations

import itertools
import math

import pytest

from autopilot.core import FlightMode
from autopilot.geo import DEFAULT_HOME, Home
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore
from autopilot.navigation.params import register_params
from autopilot.navigation.vehicle_navigator import VehicleNavigator
from autopilot.parameters import ParamStore
from autopilot.sim_io import headless_flight

HOME = Home(*DEFAULT_HOME)


def fly_square(speed_m_s: float | None) -> tuple[float, list[int]]:
    """A 40 m square of 8 waypoints at 10 m (corners and leg midpoints), landing at the start;
    returns the peak true horizontal ground speed and the items reached."""
    store = ParamStore()
    register_params(store)
    assert store.set("SIM_NOISE", 1) is None
    flight = headless_flight(noise=True, store=store, home=HOME, seed=1)
    v, sim = flight.vehicle, flight.bridge.sim
    ms = MissionStore()
    v.navigator = VehicleNavigator(ms, store, HOME, v.notify)
    corners = [(0, 0), (40, 0), (40, 40), (0, 40), (0, 0)]
    pts = []
    for (a, b), (c, d) in itertools.pairwise(corners):
        pts += [((a + c) / 2, (b + d) / 2), (c, d)]
    items = [MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=10.0)]
    if speed_m_s is not None:
        items.append(MissionItem(1, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, param2=speed_m_s))
    for n, e in pts:
        lat, lon, _ = HOME.ned_to_geodetic(n, e, 0.0)
        x, y = round(lat * 1e7), round(lon * 1e7)
        items.append(
            MissionItem(
                len(items), mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_WAYPOINT, x=x, y=y, z=10.0
            )
        )
    items.append(MissionItem(len(items), mi.FRAME_MISSION, mi.NAV_LAND))
    ms.replace(items)
    peak = 0.0

    def watch(_flight) -> bool:
        nonlocal peak
        vn, ve, _ = sim.truth().velocity_ned_m_s
        peak = max(peak, math.hypot(vn, ve))
        return not v.armed

    flight.run(1.0)
    assert v.set_mode(FlightMode.AUTO_MISSION).ok
    assert v.arm().ok
    flight.run(400.0, until=watch)
    assert not v.armed, "the mission did not end landed"
    return peak, list(ms.reached)


@pytest.mark.slow
@pytest.mark.parametrize(("speed", "limit"), [(None, 5.0), (4.0, 4.0)])
def test_square_mission_peak_speed_within_5_percent(speed, limit):
    peak, reached = fly_square(speed)
    print(f"square mission at {limit:g} m/s: peak true ground speed {peak:.2f} m/s")
    assert len(reached) >= 10  # takeoff, 8 waypoints, land (+ DO_CHANGE_SPEED, not reported)
    assert peak <= 1.05 * limit, f"peak ground speed {peak:.2f} m/s at limit {limit} m/s"
    assert peak >= 0.9 * limit, f"the vehicle never got near {limit} m/s (peak {peak:.2f})"
