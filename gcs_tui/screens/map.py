"""Screen 6: the map: vehicle, heading, trail, home, mission, geofence, rally; go here.

Click a point (or move the + cursor with the arrow keys) and press ``g`` or Enter: the vehicle
gets DO_REPOSITION to that point at its current altitude and holds there.
"""

from __future__ import annotations

from typing import ClassVar

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.widgets import Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.geo import bearing_deg, distance_m, fmt_distance, fmt_duration, has_position, next_item
from gcs_tui.mav import MAV_MISSION_TYPE_FENCE, MAV_MISSION_TYPE_MISSION, MAV_MISSION_TYPE_RALLY
from gcs_tui.missions import MissionItem
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.store import VehicleView
from gcs_tui.widgets.lines import LinesWidget
from gcs_tui.widgets.map import MapScene, Viewport, fit, render_map, to_global, to_local

FENCE_VERTEX_INCLUSION, FENCE_VERTEX_EXCLUSION = 5001, 5002
FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION = 5003, 5004
RALLY_POINT = 5100
ZOOMS = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)  # metres per column


class MapView(LinesWidget):
    """The map drawing; a click moves the go-here cursor there."""

    DEFAULT_CSS = "MapView { height: 1fr; border: round $primary; }"

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.border_title = "Map (6)"
        self.scene = MapScene()
        self.ref: tuple[float, float] | None = None
        self.zoom: float | None = None  # None: fit everything
        self.follow = True
        self.vp: Viewport | None = None
        self.on_pick = None  # callback(row, col)

    def set_scene(self, scene: MapScene) -> None:
        self.scene = scene
        self.invalidate()

    def viewport(self, width: int, height: int) -> Viewport:
        s = self.scene
        pts = [p for p in [s.vehicle, s.home, s.cursor] if p is not None]
        pts += [(n, e) for _, n, e in s.mission] + s.rally
        pts += [p for poly in s.fence for p in poly]
        auto = fit(pts, width, height)
        if self.zoom is None:
            return auto
        cn, ce = (auto.centre_n, auto.centre_e)
        if self.follow and s.vehicle is not None:
            cn, ce = s.vehicle
        return Viewport(cn, ce, self.zoom, max(width, 1), max(height, 1))

    def build(self, width: int, height: int) -> list:
        if self.ref is None:
            return [[("no position from the vehicle yet", "grey50")]]
        self.vp = self.viewport(width, height)
        return render_map(self.scene, self.vp)

    def on_click(self, event: events.Click) -> None:
        if self.vp is None or self.on_pick is None:
            return
        off = event.get_content_offset(self)
        if off is None:
            return
        self.on_pick(off.y, off.x)


class MapScreen(GcsScreen):
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("g,enter", "go_here", "go here"),
        Binding("plus,equals_sign", "zoom(-1)", "zoom in"),
        Binding("minus", "zoom(1)", "zoom out"),
        Binding("f", "fit", "fit"),
        Binding("c", "centre", "follow"),
        Binding("d", "download", "download plans"),
        Binding("up", "cursor(-1, 0)", "cursor", show=False),
        Binding("down", "cursor(1, 0)", "cursor", show=False),
        Binding("left", "cursor(0, -1)", "cursor", show=False),
        Binding("right", "cursor(0, 1)", "cursor", show=False),
    ]
    DEFAULT_CSS = """
    MapScreen #mapinfo { height: auto; max-height: 3; padding: 0 1; background: $boost; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Static("", id="mapinfo")
        yield MapView(id="map")
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self.cursor: tuple[float, float] | None = None  # (lat, lon)
        self._fetched_epoch: int | None = None
        self._note = "click a point or move + with the arrows, then g: go here"

    def on_mount(self) -> None:
        self.query_one(MapView).on_pick = self.pick

    # ------------------------------------------------------------------------------ drawing
    def redraw(self, v: VehicleView, now_s: float) -> None:
        c = self.ctx.client
        if c is not None and v.connected and self._fetched_epoch != v.boot_epoch:
            self._fetched_epoch = v.boot_epoch
            self.action_download(quiet=True)
        mv = self.query_one(MapView)
        ref = _ref(v) or mv.ref
        if ref is None:
            self._info(v)
            return
        mv.ref = ref
        loc = lambda lat, lon: to_local(lat, lon, ref)  # noqa: E731
        scene = MapScene(stale=v.stale, heading_deg=v.heading_deg if v.heading_deg is not None
                         else v.yaw_deg, current_seq=v.mission_seq)  # fmt: skip
        if v.lat_deg is not None and v.lon_deg is not None:
            scene.vehicle = loc(v.lat_deg, v.lon_deg)
        if v.home_lat_deg is not None and v.home_lon_deg is not None:
            scene.home = loc(v.home_lat_deg, v.home_lon_deg)
        scene.trail = [loc(a, b) for a, b in self.ctx.store.trail()]
        for it in self.ctx.plan(MAV_MISSION_TYPE_MISSION) or []:
            if has_position(it):
                scene.mission.append((it.seq, *loc(it.lat_deg, it.lon_deg)))
        scene.fence, scene.fence_circles = _fence(self.ctx.plan(MAV_MISSION_TYPE_FENCE) or [], loc)
        scene.rally = [loc(it.lat_deg, it.lon_deg)
                       for it in self.ctx.plan(MAV_MISSION_TYPE_RALLY) or []
                       if it.command == RALLY_POINT]  # fmt: skip
        if self.cursor is not None:
            scene.cursor = loc(*self.cursor)
        mv.set_scene(scene)
        self._info(v)

    def _info(self, v: VehicleView) -> None:
        t = Text()
        t.append(f"{v.mode} ", style="bold cyan" if not v.stale else "grey50")
        t.append("ARMED " if v.armed else "disarmed ", style="red" if v.armed else "green")
        t.append(f"alt {_n(v.alt_m, '.1f')} m  gs {_n(v.groundspeed_m_s, '.1f')} m/s  ")
        home = None
        if None not in (v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg):
            home = distance_m(v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg)
        t.append(f"home {fmt_distance(home)}  ")
        nxt = next_item(v.lat_deg, v.lon_deg, v.groundspeed_m_s,
                        self.ctx.plan(MAV_MISSION_TYPE_MISSION), v.mission_seq)  # fmt: skip
        if nxt is not None:
            t.append(f"next #{nxt[0]} {fmt_distance(nxt[1])} ETA {fmt_duration(nxt[2])}  ")
        t.append(f"flight {fmt_duration(v.flight_time_s)}\n")
        if self.cursor is not None and v.lat_deg is not None and v.lon_deg is not None:
            d = distance_m(v.lat_deg, v.lon_deg, *self.cursor)
            b = bearing_deg(v.lat_deg, v.lon_deg, *self.cursor)
            t.append(f"+ {self.cursor[0]:.6f} {self.cursor[1]:.6f}: {fmt_distance(d)} at "
                     f"{b:03.0f}°  ", style="#ff5fff")  # fmt: skip
        t.append(self._note, style="grey62")
        if v.stale:
            t = Text(t.plain, style="grey42")
        self.query_one("#mapinfo", Static).update(t)

    # ------------------------------------------------------------------------------ actions
    def pick(self, row: int, col: int) -> None:
        mv = self.query_one(MapView)
        if mv.vp is None or mv.ref is None:
            return
        n, e = mv.vp.point(row, col)
        self.cursor = to_global(n, e, mv.ref)
        self._note = "g or Enter: fly there (DO_REPOSITION)"
        mv.follow = False
        if mv.zoom is None:
            mv.zoom = mv.vp.m_per_col  # keep the picture still while the cursor moves
            mv.follow = False

    def action_cursor(self, dr: int, dc: int) -> None:
        mv = self.query_one(MapView)
        if mv.vp is None or mv.ref is None:
            return
        if self.cursor is None:
            v = self.ctx.view()
            if v.lat_deg is None or v.lon_deg is None:
                return
            self.cursor = (v.lat_deg, v.lon_deg)
        row, col = mv.vp.cell(*to_local(*self.cursor, mv.ref))
        self.pick(row + dr, col + dc)

    def action_go_here(self) -> None:
        c = self.ctx.client
        if c is None:
            self._note = self.ctx.offline_reason
            return
        if self.cursor is None:
            self._note = "pick a point first: click it, or move + with the arrow keys"
            return
        lat, lon = self.cursor
        self._note = f"going to {lat:.6f} {lon:.6f} …"
        self.ctx.run_txn(
            "go here",
            lambda: c.commands.reposition(lat, lon),
            lambda _: setattr(self, "_note", f"flying to {lat:.6f} {lon:.6f} (DO_REPOSITION)"),
            quiet=True,
            on_error=lambda e: setattr(self, "_note", str(e)),
        )

    def action_zoom(self, step: int) -> None:
        mv = self.query_one(MapView)
        cur = mv.zoom if mv.zoom is not None else (mv.vp.m_per_col if mv.vp else 5.0)
        i = min(range(len(ZOOMS)), key=lambda k: abs(ZOOMS[k] - cur))
        mv.zoom = ZOOMS[max(0, min(len(ZOOMS) - 1, i + step))]
        mv.invalidate()

    def action_fit(self) -> None:
        mv = self.query_one(MapView)
        mv.zoom, mv.follow = None, True
        mv.invalidate()

    def action_centre(self) -> None:
        mv = self.query_one(MapView)
        mv.follow = True
        if mv.zoom is None and mv.vp is not None:
            mv.zoom = mv.vp.m_per_col
        mv.invalidate()

    def action_download(self, quiet: bool = False) -> None:
        c = self.ctx.client
        if c is None:
            return

        def work() -> dict[int, list[MissionItem]]:
            out = {MAV_MISSION_TYPE_MISSION: c.mission.download()}
            for mt in (MAV_MISSION_TYPE_FENCE, MAV_MISSION_TYPE_RALLY):
                try:  # a vehicle without geofence or rally support refuses: nothing to draw
                    out[mt] = c.mission.download(mt, timeout_s=1.0, retries=1)
                except Exception:
                    out[mt] = []
            return out

        def done(plans: dict[int, list[MissionItem]]) -> None:
            for mt, items in plans.items():
                self.ctx.set_plan(mt, items)
            n = len(plans[MAV_MISSION_TYPE_MISSION])
            f = len(plans[MAV_MISSION_TYPE_FENCE])
            r = len(plans[MAV_MISSION_TYPE_RALLY])
            if not quiet or n or f or r:
                self._note = f"mission {n} items, geofence {f}, rally {r}"

        self.ctx.run_txn("download plans", work, done, quiet=True)


def _ref(v: VehicleView) -> tuple[float, float] | None:
    if v.home_lat_deg is not None and v.home_lon_deg is not None:
        return v.home_lat_deg, v.home_lon_deg
    if v.lat_deg is not None and v.lon_deg is not None:
        return v.lat_deg, v.lon_deg
    return None


def _fence(items: list[MissionItem], loc):
    """Polygons (consecutive vertices; param1 = vertex count) and circles (param1 = radius)."""
    polys, circles = [], []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (FENCE_VERTEX_INCLUSION, FENCE_VERTEX_EXCLUSION):
            n = max(1, int(it.param1))
            polys.append([loc(p.lat_deg, p.lon_deg) for p in items[i : i + n]])
            i += n
            continue
        if it.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
            circles.append((*loc(it.lat_deg, it.lon_deg), float(it.param1)))
        i += 1
    return polys, circles


def _n(v: float | None, fmt: str) -> str:
    return "—" if v is None else format(v, fmt)
