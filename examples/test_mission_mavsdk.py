"""A scripted mission test with MAVSDK-Python 4.x (native API), written with the plugin.

    pytest -p trirotor_sitl examples/test_mission_mavsdk.py

Takes off, flies a three-waypoint MissionPlan, returns to launch and lands.
"""

import asyncio
import math
import time

import pytest

HOME = (47.397742, 8.545594)


def geo(north_m, east_m):
    lat = HOME[0] + math.degrees(north_m / 6378137.0)
    lon = HOME[1] + math.degrees(east_m / (6378137.0 * math.cos(math.radians(HOME[0]))))
    return lat, lon


async def wait_for(fn, pred, timeout_s, what):
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        last = await fn()
        if pred(last):
            return last
        await asyncio.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}; last {last!r}")


@pytest.mark.sitl(speedup=4)  # MAVSDK's timeouts are wall-clock: keep the speed moderate
def test_mavsdk_mission_and_return(sitl):
    asyncio.run(fly(sitl))


async def fly(sitl):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import LandedState

    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        await m.add_any_connection(sitl.mavsdk_url)
        system = await m.first_autopilot(timeout_s=15)
        assert system is not None
        action, telem, mission = ActionAsync(system), TelemetryAsync(system), MissionAsync(system)
        await wait_for(telem.health_all_ok, bool, 30, "health all ok")
        items = []
        for n, e in ((20.0, 0.0), (20.0, 20.0), (0.0, 20.0)):
            lat, lon = geo(n, e)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=10.0,
                    speed_m_s=4.0,
                    is_fly_through=False,
                    loiter_time_s=float("nan"),
                    acceptance_radius_m=1.5,
                    yaw_deg=float("nan"),
                    camera_action=MissionItem.CameraAction.NONE,
                    vehicle_action=MissionItem.VehicleAction.NONE,
                )
            )
        await mission.set_return_to_launch_after_mission(True)
        await mission.upload_mission(MissionPlan(items))
        await action.arm()
        await mission.start_mission()
        await wait_for(mission.is_mission_finished, bool, 120, "mission finished")
        await wait_for(telem.landed_state, lambda s: s == LandedState.ON_GROUND, 120, "landed")
        pos = await telem.position_velocity_ned()
        assert math.hypot(pos.position.north_m, pos.position.east_m) < 3.0
