"""MAVSDK-Python 4.x (native API) flies missions against the real emulator, as against PX4 SITL.

The script is what a PX4 user writes: arm, ``set_takeoff_altitude`` + ``takeoff``, upload a
``MissionPlan``, ``start_mission``, follow ``mission_progress``, ``return_to_launch``; and
``goto_location`` / ``hold`` / ``land`` while flying. Positions are checked against the
waypoints; the flight ends landed and disarmed.

The emulator runs at ``--speedup 4``: MAVSDK's own timeouts (0.5 s per command try, heartbeat
loss after 3 s) are wall-clock and stay valid, since the vehicle's protocol timers and its
heartbeat rate (in simulated time, so 4x faster on the wall) only get more prompt.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from autopilot.geo import DEFAULT_HOME, Home

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]

HOME = Home(*DEFAULT_HOME)
SPEEDUP = "4"


def local(lat_deg: float, lon_deg: float) -> tuple[float, float]:
    n, e, _ = HOME.geodetic_to_ned(lat_deg, lon_deg, HOME.alt_amsl_m)
    return n, e


def geo(north: float, east: float) -> tuple[float, float]:
    lat, lon, _ = HOME.ned_to_geodetic(north, east, 0.0)
    return lat, lon


async def connect(sitl):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await m.__aenter__()
    await m.add_any_connection(f"udpin://0.0.0.0:{sitl.api_port}")
    system = await m.first_autopilot(timeout_s=15)
    assert system is not None, "MAVSDK found no autopilot"
    return m, system


async def wait_for(fn, pred, timeout_s: float, what: str, every_s: float = 0.05):
    """Poll ``await fn()`` until ``pred(value)``; returns the value."""
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        last = await fn()
        if pred(last):
            return last
        await asyncio.sleep(every_s)
    raise AssertionError(f"timed out waiting for {what}; last value {last!r}")


async def wait_sim_seconds(telem, seconds: float, timeout_s: float = 60.0) -> None:
    """Wait until ``seconds`` of the vehicle's simulated time have passed, read from the
    ATTITUDE timestamps MAVSDK passes on (a loaded machine runs the emulator slower than its
    speed-up; a wall-clock sleep would then check too early)."""
    t0 = (await telem.attitude_euler()).timestamp_us
    await wait_for(
        telem.attitude_euler,
        lambda a: a.timestamp_us >= t0 + seconds * 1e6,
        timeout_s,
        f"{seconds} s of simulated time",
    )


async def arm_and_take_off(system, alt_m: float):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    action, telem = ActionAsync(system), TelemetryAsync(system)
    await wait_for(telem.health_all_ok, bool, 20, "health all ok (armable)")
    await action.set_takeoff_altitude(alt_m)
    await action.arm()
    await action.takeoff()
    pos = await wait_for(
        telem.position, lambda p: p.relative_altitude_m > alt_m - 0.5, 60, f"{alt_m} m"
    )
    return action, telem, pos


async def wait_landed_disarmed(telem, timeout_s: float):
    from mavsdk.plugins.telemetry import LandedState

    await wait_for(telem.landed_state, lambda s: s == LandedState.ON_GROUND, timeout_s, "landed")
    await wait_for(telem.armed, lambda a: not a, 30, "auto-disarm")


async def test_mavsdk_takeoff_mission_with_loiter_progress_rtl_land(sitl_factory):
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import FlightMode

    sitl = sitl_factory(speedup=SPEEDUP)
    m, system = await connect(sitl)
    try:
        action, telem, _ = await arm_and_take_off(system, 10.0)
        mission = MissionAsync(system)
        square = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0)]
        items = []
        for i, (n, e) in enumerate(square):
            lat, lon = geo(n, e)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=12.0,
                    speed_m_s=4.0,
                    is_fly_through=False,
                    loiter_time_s=4.0 if i == 2 else float("nan"),  # the loiter
                    acceptance_radius_m=1.5,
                    yaw_deg=float("nan"),
                    camera_action=MissionItem.CameraAction.NONE,
                    vehicle_action=MissionItem.VehicleAction.NONE,
                )
            )
        await mission.set_return_to_launch_after_mission(False)
        await mission.upload_mission(MissionPlan(items))
        await mission.start_mission()
        await wait_for(telem.flight_mode, lambda f: f == FlightMode.MISSION, 10, "MISSION mode")

        # Follow the mission: progress only ever moves forward, and every waypoint is reached
        # within its acceptance radius (plus the estimator's error) at 12 m while it is the
        # current item (MAVSDK's Mission plugin maps one MissionItem to one MAVLink item here).
        closest = [math.inf] * len(square)
        alt_at = [None] * len(square)
        progress = []
        end = time.monotonic() + 120
        while time.monotonic() < end:
            p = await mission.mission_progress()
            if not progress or (p.current, p.total) != progress[-1]:
                progress.append((p.current, p.total))
            pos = await telem.position()
            n, e = local(pos.latitude_deg, pos.longitude_deg)
            i = p.current  # the item being flown: closest approach to it while it is current
            if 0 <= i < len(square):
                d = math.hypot(n - square[i][0], e - square[i][1])
                if d < closest[i]:
                    closest[i], alt_at[i] = d, pos.relative_altitude_m
            if await mission.is_mission_finished():
                break
            await asyncio.sleep(0.05)
        assert await mission.is_mission_finished(), f"mission not finished: {progress}"
        # The last item can be reached between the loop's progress read and its finished check
        # (seen at load 4 with CPU burners): read the progress once more after the end.
        p = await mission.mission_progress()
        if (p.current, p.total) != progress[-1]:
            progress.append((p.current, p.total))
        currents = [c for c, _ in progress]
        assert currents == sorted(currents), f"progress went backwards: {progress}"
        total = progress[-1][1]
        assert total >= len(square) and currents[-1] == total
        assert all(d < 1.5 + 0.3 for d in closest), closest
        assert all(abs(a - 12.0) < 1.0 for a in alt_at), alt_at

        # Return to launch: climbs to RTL_RETURN_ALT if below, flies home, lands, disarms.
        await action.set_return_to_launch_altitude(15.0)
        await action.return_to_launch()
        await wait_for(telem.flight_mode, lambda f: f == FlightMode.RETURN_TO_LAUNCH, 5, "RTL")
        await wait_landed_disarmed(telem, 120)
        pos = await telem.position()
        n, e = local(pos.latitude_deg, pos.longitude_deg)
        assert math.hypot(n, e) < 1.5 and abs(pos.relative_altitude_m) < 0.3
    finally:
        await m.__aexit__(None, None, None)


async def test_mavsdk_goto_location_hold_and_land_while_flying(sitl_factory):
    from mavsdk.plugins.telemetry import FlightMode

    sitl = sitl_factory(speedup=SPEEDUP)
    m, system = await connect(sitl)
    try:
        action, telem, _ = await arm_and_take_off(system, 6.0)
        lat, lon = geo(25.0, -15.0)
        await action.goto_location(lat, lon, HOME.alt_amsl_m + 9.0, 90.0)

        def arrived(p):
            n, e = local(p.latitude_deg, p.longitude_deg)
            return math.hypot(n - 25.0, e + 15.0) < 0.5 and abs(p.relative_altitude_m - 9) < 0.3

        await wait_for(telem.position, arrived, 60, "goto target")
        att = await wait_for(
            telem.attitude_euler, lambda a: abs(a.yaw_deg - 90.0) < 3.0, 20, "yaw 90 deg"
        )
        assert abs(att.yaw_deg - 90.0) < 3.0
        assert await telem.flight_mode() == FlightMode.HOLD  # PX4: goto flies in AUTO.LOITER

        # Fly toward a second point, then hold half way: the vehicle stops and stays.
        lat2, lon2 = geo(-25.0, -15.0)
        await action.goto_location(lat2, lon2, HOME.alt_amsl_m + 9.0, 90.0)
        await wait_for(
            telem.position,
            lambda p: local(p.latitude_deg, p.longitude_deg)[0] < 10.0,
            30,
            "half way",
        )
        await action.hold()
        await wait_sim_seconds(telem, 10.0)  # to brake and settle
        p1 = await telem.position()
        await wait_sim_seconds(telem, 4.0)
        p2 = await telem.position()
        n1, e1 = local(p1.latitude_deg, p1.longitude_deg)
        n2, e2 = local(p2.latitude_deg, p2.longitude_deg)
        assert math.hypot(n2 - n1, e2 - e1) < 0.3, "not holding position"
        assert n2 > -20.0, "hold did not stop the goto"
        assert await telem.flight_mode() == FlightMode.HOLD

        await action.land()
        await wait_for(telem.flight_mode, lambda f: f == FlightMode.LAND, 5, "LAND mode")
        await wait_landed_disarmed(telem, 60)
        pos = await telem.position()
        n, e = local(pos.latitude_deg, pos.longitude_deg)
        assert math.hypot(n - n2, e - e2) < 1.0  # landed where it held
    finally:
        await m.__aexit__(None, None, None)
