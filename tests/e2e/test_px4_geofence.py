"""Geofence and rally points with MAVSDK-Python 4.x: the geofence plugin's upload and a breach
that ends in the configured action (GF_ACTION = return); a QGC plan in the shape of PX4's
``multicopter_mission_geofence_avoid.plan`` (2 polygons + 1 circle, with rally points)
imported and uploaded with mission_raw; a fence that leaves home outside is refused."""

from __future__ import annotations

import json
import math

import pytest

from .test_mission_mavsdk import HOME, arm_and_take_off, connect, geo, local, wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]


def square(half_m: float, cn: float = 0.0, ce: float = 0.0):
    return [
        geo(cn + dn * half_m, ce + de * half_m) for dn, de in ((1, 1), (1, -1), (-1, -1), (-1, 1))
    ]


def plan() -> str:
    """A QGC plan: one waypoint mission, an inclusion polygon around home, an exclusion
    polygon and an exclusion circle to its east, two rally points (our own numbers)."""
    lat0, lon0 = HOME.lat_deg, HOME.lon_deg
    wp = geo(15.0, 0.0)
    items = [
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": 22,
            "doJumpId": 1,
            "frame": 3,
            "params": [0, 0, 0, None, lat0, lon0, 10],
        },
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": 16,
            "doJumpId": 2,
            "frame": 3,
            "params": [0, 0, 0, None, wp[0], wp[1], 10],
        },
    ]
    return json.dumps(
        {
            "fileType": "Plan",
            "groundStation": "QGroundControl",
            "version": 1,
            "mission": {
                "cruiseSpeed": 5,
                "firmwareType": 12,
                "hoverSpeed": 5,
                "items": items,
                "plannedHomePosition": [lat0, lon0, HOME.alt_amsl_m],
                "vehicleType": 2,
                "version": 2,
            },
            "geoFence": {
                "version": 2,
                "circles": [
                    {
                        "version": 1,
                        "circle": {"center": list(geo(0.0, 60.0)), "radius": 8.0},
                        "inclusion": False,
                    },
                ],
                "polygons": [
                    {"version": 1, "inclusion": True, "polygon": [list(p) for p in square(100.0)]},
                    {
                        "version": 1,
                        "inclusion": False,
                        "polygon": [list(p) for p in square(10.0, 0.0, 30.0)],
                    },
                ],
            },
            "rallyPoints": {
                "version": 2,
                "points": [[*geo(40.0, 0.0), 15.0], [*geo(-40.0, -20.0), 15.0]],
            },
        }
    )


async def test_qgc_plan_with_fence_and_rally_uploads(sitl_factory):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    sitl = sitl_factory(speedup="2")
    m, system = await connect(sitl)
    try:
        raw = MissionRawAsync(system)
        imported = await raw.import_qgroundcontrol_mission_from_string(plan())
        assert len(imported.geofence_items) == 4 + 4 + 1
        assert len(imported.rally_items) == 2
        await raw.upload_mission(imported.mission_items)
        await raw.upload_geofence(imported.geofence_items)
        await raw.upload_rally_points(imported.rally_items)
        fence = await raw.download_geofence()
        assert [(i.command, i.x, i.y) for i in fence] == [
            (i.command, i.x, i.y) for i in imported.geofence_items
        ]
        rally = await raw.download_rallypoints()
        assert [(i.x, i.y, i.z) for i in rally] == [(i.x, i.y, i.z) for i in imported.rally_items]
    finally:
        await m.__aexit__(None, None, None)


async def test_geofence_breach_ends_in_return_and_home_outside_is_refused(sitl_factory):
    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.plugins.geofence import (
        Circle,
        FenceType,
        GeofenceData,
        GeofenceError,
        Point,
        Polygon,
    )
    from mavsdk.plugins.telemetry import FlightMode

    sitl = sitl_factory(speedup="2")
    m, system = await connect(sitl)
    try:
        fence = GeofenceAsync(system)
        # a fence that would leave home outside: refused, nothing stored
        away = Polygon([Point(*p) for p in square(10.0, 200.0, 0.0)], FenceType.INCLUSION)
        with pytest.raises(GeofenceError):
            await fence.upload_geofence(GeofenceData([away], []))

        inside = Polygon([Point(*p) for p in square(25.0)], FenceType.INCLUSION)
        no_go = Circle(Point(*geo(-15.0, 15.0)), 3.0, FenceType.EXCLUSION)
        await fence.upload_geofence(GeofenceData([inside], [no_go]))
        await ParamAsync(system).set_param_float("GF_ACTION", 3.0)  # return

        action, telem, _ = await arm_and_take_off(system, 8.0)
        lat, lon = geo(60.0, 0.0)
        await action.goto_location(lat, lon, HOME.alt_amsl_m + 8.0, 0.0)
        await wait_for(
            telem.flight_mode, lambda f: f == FlightMode.RETURN_TO_LAUNCH, 60, "RTL on breach"
        )
        pos = await telem.position()
        n, _ = local(pos.latitude_deg, pos.longitude_deg)
        assert 24.0 < n < 35.0, n  # caught at the fence (25 m), not at the goto target

        def home(p):
            n, e = local(p.latitude_deg, p.longitude_deg)
            return math.hypot(n, e) < 1.5 and p.relative_altitude_m < 0.5

        await wait_for(telem.position, home, 120, "back home and landed")
    finally:
        await m.__aexit__(None, None, None)


async def test_rtl_goes_to_the_nearest_rally_point(sitl_factory):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem
    from mavsdk.plugins.telemetry import FlightMode

    sitl = sitl_factory(speedup="2")
    m, system = await connect(sitl)
    try:
        points = [(40.0, 0.0), (-30.0, -30.0)]
        items = []
        for i, (n, e) in enumerate(points):
            lat, lon = geo(n, e)
            items.append(
                MissionItem(
                    i,
                    6,
                    5100,
                    0,
                    1,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    round(lat * 1e7),
                    round(lon * 1e7),
                    15.0,
                    2,
                )
            )
        await MissionRawAsync(system).upload_rally_points(items)
        action, telem, _ = await arm_and_take_off(system, 6.0)
        lat, lon = geo(28.0, 5.0)  # nearer rally point 1 (12 m) than home (28 m)
        await action.goto_location(lat, lon, HOME.alt_amsl_m + 6.0, 0.0)

        def at(p):
            n, e = local(p.latitude_deg, p.longitude_deg)
            return math.hypot(n - 28.0, e - 5.0) < 1.0

        await wait_for(telem.position, at, 60, "goto target")
        await action.return_to_launch()
        await wait_for(telem.flight_mode, lambda f: f == FlightMode.RETURN_TO_LAUNCH, 5, "RTL")

        def landed_at_rally(p):
            n, e = local(p.latitude_deg, p.longitude_deg)
            return math.hypot(n - 40.0, e) < 1.5 and p.relative_altitude_m < 0.5

        await wait_for(telem.position, landed_at_rally, 120, "landed at rally point 1")
    finally:
        await m.__aexit__(None, None, None)
