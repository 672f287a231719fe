"""Fence geometry and item checks (autopilot/geofence.py)."""

from __future__ import annotations

from autopilot import geofence as gf
from autopilot.geo import Home
from autopilot.navigation.mission_items import MissionItem

HOME = Home(47.0, 8.0, 500.0)


def item(seq, cmd, n, e, p1):
    lat, lon, _ = HOME.ned_to_geodetic(n, e, 0.0)
    return MissionItem(seq, 5, cmd, 0, 1, p1, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), 0)


def square(seq0, cmd, half, cn=0.0, ce=0.0):
    c = ((1, 1), (1, -1), (-1, -1), (-1, 1))
    return [item(seq0 + i, cmd, cn + a * half, ce + b * half, 4) for i, (a, b) in enumerate(c)]


def test_inclusion_exclusion_and_cylinder():
    items = [
        *square(0, gf.FENCE_POLYGON_INCLUSION, 50),
        item(4, gf.FENCE_CIRCLE_EXCLUSION, 20, 20, 5.0),
    ]
    fence, res, _, _ = gf.build_fence(items, HOME)
    assert res == gf.ACCEPTED
    assert fence.breach(0, 0, 10) == ""
    assert "inclusion" in fence.breach(60, 0, 10)
    assert "exclusion" in fence.breach(21, 19, 10)
    assert "GF_MAX_HOR_DIST" in fence.breach(30, 30, 10, max_hor_m=40)
    assert "GF_MAX_VER_DIST" in fence.breach(0, 0, 130, max_ver_m=120)
    assert gf.Fence().breach(1e4, 0, 1e3) == ""  # no fence, no limits


def test_bad_items_are_named():
    assert gf.validate_item(item(0, 16, 1, 1, 0), 1) == gf.UNSUPPORTED
    assert gf.validate_item(item(0, gf.FENCE_POLYGON_INCLUSION, 1, 1, 2), 1) == gf.INVALID_PARAM1
    assert gf.validate_item(item(0, gf.FENCE_CIRCLE_INCLUSION, 1, 1, 0), 1) == gf.INVALID_PARAM1
    assert gf.validate_item(item(0, gf.RALLY_POINT, 1, 1, 0), 2) == gf.ACCEPTED
    short = square(0, gf.FENCE_POLYGON_INCLUSION, 10)[:3]
    fence, res, _, why = gf.build_fence(short, HOME)
    assert fence is None and res == gf.INVALID_SEQUENCE and "4 vertices" in why
