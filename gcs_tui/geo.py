"""Small geodesy for the pilot's numbers: distance to home, to the next item, and its ETA."""

from __future__ import annotations

import math

from gcs_tui.missions import MissionItem

EARTH_RADIUS_M = 6_371_008.8
_GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}


def distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance (haversine) in metres."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def bearing_deg(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Initial bearing from point 1 to point 2, degrees clockwise from north, 0..360."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dl = math.radians(lon2 - lon1)
    y = math.sin(dl) * math.cos(p2)
    x = math.cos(p1) * math.sin(p2) - math.sin(p1) * math.cos(p2) * math.cos(dl)
    return math.degrees(math.atan2(y, x)) % 360.0


def has_position(it: MissionItem) -> bool:
    return it.frame in _GLOBAL_FRAMES and (it.x != 0 or it.y != 0)


def next_item(
    lat: float | None, lon: float | None, speed_m_s: float | None,
    items: list[MissionItem] | None, current: int | None,
) -> tuple[int, float, float | None] | None:  # fmt: skip
    """(seq, distance [m], ETA [s] or None) to the current mission item that has a position;
    None when there is no such item or no vehicle position."""
    if lat is None or lon is None or not items or current is None:
        return None
    for it in items[current:] if 0 <= current < len(items) else []:
        if has_position(it):
            d = distance_m(lat, lon, it.lat_deg, it.lon_deg)
            eta = d / speed_m_s if speed_m_s is not None and speed_m_s > 0.3 else None
            return it.seq, d, eta
    return None


def fmt_duration(seconds: float | None) -> str:
    """'1:05' / '12:03:10' / '—'."""
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return "—"
    s = round(seconds)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


def fmt_distance(metres: float | None) -> str:
    if metres is None or not math.isfinite(metres):
        return "—"
    return f"{metres:.0f} m" if metres < 1000 else f"{metres / 1000:.2f} km"
