"""Geofence (PX4 semantics): inclusion / exclusion polygons and circles uploaded with the
mission protocol (MAV_MISSION_TYPE_FENCE), a return point, and the GF_MAX_HOR_DIST /
GF_MAX_VER_DIST cylinder around home. Rally points (MAV_MISSION_TYPE_RALLY) are validated here.

Inside = inside at least one inclusion zone (when there is any), inside no exclusion zone,
within GF_MAX_HOR_DIST of home horizontally and GF_MAX_VER_DIST above it (0 = no limit).
Geometry in local north/east metres from home (``Home.geodetic_to_ned``). Pure: items and
positions in, verdicts out; the runtime's monitor (``autopilot/mavlink/px4_services.py``)
applies GF_ACTION.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.geo import Home

FENCE_RETURN_POINT = 5000
FENCE_POLYGON_INCLUSION = 5001
FENCE_POLYGON_EXCLUSION = 5002
FENCE_CIRCLE_INCLUSION = 5003
FENCE_CIRCLE_EXCLUSION = 5004
RALLY_POINT = 5100
FENCE_COMMANDS = {
    FENCE_RETURN_POINT,
    FENCE_POLYGON_INCLUSION,
    FENCE_POLYGON_EXCLUSION,
    FENCE_CIRCLE_INCLUSION,
    FENCE_CIRCLE_EXCLUSION,
}
GLOBAL_FRAMES = {0, 3, 5, 6}
# MAV_MISSION_RESULT
ACCEPTED, UNSUPPORTED_FRAME, UNSUPPORTED, INVALID = 0, 2, 3, 5
INVALID_PARAM1, INVALID_X, INVALID_Y, INVALID_SEQUENCE, DENIED = 6, 10, 11, 13, 14


@dataclass(frozen=True)
class Zone:
    inclusion: bool
    polygon: tuple[tuple[float, float], ...] = ()  # (north, east) m
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0

    def contains(self, n: float, e: float) -> bool:
        if not self.polygon:
            return math.hypot(n - self.center[0], e - self.center[1]) <= self.radius_m
        inside = False
        pts = self.polygon
        j = len(pts) - 1
        for i in range(len(pts)):
            (ni, ei), (nj, ej) = pts[i], pts[j]
            if (ei > e) != (ej > e) and n < (nj - ni) * (e - ei) / (ej - ei) + ni:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class Fence:
    zones: tuple[Zone, ...] = ()
    return_point: tuple[float, float, float] | None = None  # lat, lon, alt

    def breach(
        self, n: float, e: float, alt_m: float, max_hor_m: float = 0.0, max_ver_m: float = 0.0
    ) -> str:
        """Why (n, e, alt above home) is outside, '' when inside."""
        if max_hor_m > 0 and math.hypot(n, e) > max_hor_m:
            return f"{math.hypot(n, e):.0f} m from home, beyond GF_MAX_HOR_DIST {max_hor_m:g} m"
        if max_ver_m > 0 and alt_m > max_ver_m:
            return f"{alt_m:.0f} m above home, beyond GF_MAX_VER_DIST {max_ver_m:g} m"
        inc = [z for z in self.zones if z.inclusion]
        if inc and not any(z.contains(n, e) for z in inc):
            return "outside the inclusion fence"
        for z in self.zones:
            if not z.inclusion and z.contains(n, e):
                return "inside an exclusion zone"
        return ""


def validate_item(item, mission_type: int) -> int:
    """One fence (1) or rally (2) item: a MAV_MISSION_RESULT."""
    if mission_type == 1 and item.command not in FENCE_COMMANDS:
        return UNSUPPORTED
    if mission_type == 2 and item.command != RALLY_POINT:
        return UNSUPPORTED
    if item.frame not in GLOBAL_FRAMES:
        return UNSUPPORTED_FRAME
    if not -900_000_000 <= item.x <= 900_000_000 or (item.x == 0 and item.y == 0):
        return INVALID_X
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return INVALID_Y
    if item.command in (FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION):
        ok = math.isfinite(item.param1) and item.param1 == int(item.param1)
        if not (ok and item.param1 >= 3):
            return INVALID_PARAM1  # vertex count
    if item.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
        if not (math.isfinite(item.param1) and 0 < item.param1 <= 100_000):
            return INVALID_PARAM1  # radius, m
    return ACCEPTED


def build_fence(items, home: Home) -> tuple[Fence | None, int, int, str]:
    """(fence, MAV_MISSION_RESULT, offending seq, reason). Polygons are runs of vertices of one
    command whose param1 is the vertex count."""
    zones: list[Zone] = []
    ret = None
    i = 0
    items = list(items)
    while i < len(items):
        it = items[i]
        lat, lon = it.x * 1e-7, it.y * 1e-7
        n, e, _ = home.geodetic_to_ned(lat, lon, home.alt_amsl_m)
        if it.command == FENCE_RETURN_POINT:
            ret = (lat, lon, float(it.z))
            i += 1
        elif it.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
            zones.append(Zone(it.command == FENCE_CIRCLE_INCLUSION, (), (n, e), float(it.param1)))
            i += 1
        else:
            count = int(it.param1)
            run = items[i : i + count]
            if len(run) < count or any(
                r.command != it.command or int(r.param1) != count for r in run
            ):
                return None, INVALID_SEQUENCE, i, f"polygon at item {i}: {count} vertices expected"
            pts = []
            for r in run:
                rn, re_, _ = home.geodetic_to_ned(r.x * 1e-7, r.y * 1e-7, home.alt_amsl_m)
                pts.append((rn, re_))
            zones.append(Zone(it.command == FENCE_POLYGON_INCLUSION, tuple(pts)))
            i += count
    return Fence(tuple(zones), ret), ACCEPTED, -1, ""
