"""Screen 4: the vehicle's mission: download, progress, upload a .plan/WPL file, clear."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.markup import escape
from textual.widgets import DataTable, Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.geo import distance_m, fmt_distance, fmt_duration, next_item
from gcs_tui.missions import MissionFileError, MissionItem, load_mission_file
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.screens.modals import ConfirmScreen, PathSuggester, PromptScreen
from gcs_tui.store import VehicleView

FRAMES = {
    0: "GLOBAL",
    2: "MISSION",
    3: "REL_ALT",
    5: "GLOBAL",
    6: "REL_ALT",
    10: "TERRAIN",
    11: "TERRAIN",
}


def item_state(seq: int, current: int | None, reached: tuple[int, ...]) -> str:
    """The progress mark of item ``seq``: ▶ current, ✓ reached, blank otherwise."""
    if current is not None and seq == current:
        return "▶"
    if seq in reached:
        return "✓"
    return ""


class MissionScreen(GcsScreen):
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("d", "download", "download"),
        Binding("u", "upload", "upload file"),
        Binding("c", "clear", "clear"),
        Binding("s", "start", "start"),
        Binding("p", "pause(True)", "pause"),
        Binding("P", "pause(False)", "continue"),
        Binding("v", "speed", "speed"),
        Binding("g", "goto", "go to item"),
    ]
    DEFAULT_CSS = """
    MissionScreen #mstatus { height: auto; max-height: 6; padding: 0 1; border: round $primary; }
    MissionScreen DataTable { height: 1fr; }
    """
    NARROW_COLS = 100  # below this p1..p4 share one column, so none is cut off

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Static("", id="mstatus")
        yield DataTable(id="mtable", cursor_type="row", zebra_stripes=True)
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self._marks: dict[int, str] = {}
        self._auto = False
        self._boot = 0
        self._narrow: bool | None = None
        self._note = "press d to download the vehicle's mission, u to upload a file"

    @property
    def items(self) -> list[MissionItem] | None:
        """The mission as the vehicle holds it now (None: not known since it last booted)."""
        return self.ctx.plan(0)

    def on_mount(self) -> None:
        self._columns(self.app.size.width < self.NARROW_COLS)
        self.query_one(DataTable).focus()

    def on_resize(self, event: events.Resize) -> None:
        self._columns(event.size.width < self.NARROW_COLS)

    def _columns(self, narrow: bool) -> None:
        if narrow == self._narrow:
            return
        self._narrow = narrow
        t = self.query_one(DataTable)
        t.clear(columns=True)
        if narrow:
            columns = [("", 1), ("#", 3), ("command", 12), ("lat", 10), ("lon", 11),
                       ("alt m", 6), ("p1 p2 p3 p4", 22)]  # fmt: skip
        else:
            columns = [("", 2), ("#", 4), ("command", 14), ("frame", 8), ("lat", 12),
                       ("lon", 12), ("alt m", 8)]  # fmt: skip
            columns += [("p1", 7), ("p2", 7), ("p3", 7), ("p4", 7)]
        for key, width in columns:
            t.add_column(key, key=key or "state", width=width)
        if self.items is not None:
            self.show_items(self.items)

    def redraw(self, v: VehicleView, now_s: float) -> None:
        if v.boot_epoch != self._boot:
            self._boot = v.boot_epoch  # a restarted vehicle: what was shown is not its mission
            self._auto = False
            self.show_items([], keep=False)
            self.note("the vehicle rebooted: downloading its mission again", "yellow")
        if not self._auto and v.connected and self.ctx.client is not None:
            self._auto = True
            self.action_download()
        t = self.query_one(DataTable)
        items = self.items
        if items is not None:
            for it in items:
                mark = item_state(it.seq, v.mission_seq, v.mission_reached)
                if self._marks.get(it.seq) != mark and str(it.seq) in t.rows:
                    t.update_cell(str(it.seq), "state", mark)
                    self._marks[it.seq] = mark
        n = "—" if items is None else str(len(items))
        cur = "—" if v.mission_seq is None else str(v.mission_seq)
        reached = ", ".join(str(s) for s in v.mission_reached[-8:]) or "none"
        nxt = next_item(v.lat_deg, v.lon_deg, v.groundspeed_m_s, items, v.mission_seq)
        home = None
        if None not in (v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg):
            home = distance_m(v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg)
        arm = "[red]ARMED[/]" if v.armed else "[green]disarmed[/]"
        state = (
            f"[cyan]{escape(v.mode)}[/] {arm}  alt {_num(v.alt_m)} m  "
            f"gs {_num(v.groundspeed_m_s)} m/s  home {fmt_distance(home)}  "
            f"flight {fmt_duration(v.flight_time_s)}"
        )
        if nxt is not None:
            state += f"\nnext: item {nxt[0]} in {fmt_distance(nxt[1])}, ETA {fmt_duration(nxt[2])}"
        text = (
            f"{state}\nitems on vehicle: [bold]{n}[/]  current: [bold]{cur}[/]  "
            f"reached: {reached}\n{self._note}"
        )
        if v.stale:
            text = (
                "[$text-disabled]STALE (link lost)  " + escape(Text.from_markup(text).plain) + "[/]"
            )
        self.query_one("#mstatus", Static).update(text)

    def note(self, text: str, style: str = "") -> None:
        text = escape(text)  # file names and OS errors may hold "[" ("[Errno 13] …")
        self._note = f"[{style}]{text}[/]" if style else text

    def show_items(self, items: list[MissionItem], keep: bool = True) -> None:
        if keep:
            self.ctx.set_plan(0, items)
        self._marks = {}
        t = self.query_one(DataTable)
        t.clear()
        for it in items:
            glob = it.frame in (0, 3, 5, 6, 10, 11)
            ps = [_p(q) for q in (it.param1, it.param2, it.param3, it.param4)]
            if self._narrow:
                lat = f"{it.lat_deg:.5f}" if glob and it.x else "—"
                lon = f"{it.lon_deg:.5f}" if glob and it.y else "—"
                t.add_row("", str(it.seq), it.name[:12], lat, lon, f"{it.z:.1f}", " ".join(ps),
                          key=str(it.seq))  # fmt: skip
                continue
            lat = f"{it.lat_deg:.7f}" if glob and it.x else "—"
            lon = f"{it.lon_deg:.7f}" if glob and it.y else "—"
            t.add_row("", str(it.seq), it.name, FRAMES.get(it.frame, str(it.frame)), lat, lon,
                      f"{it.z:.1f}", *ps, key=str(it.seq))  # fmt: skip

    def action_pause(self, pause: bool) -> None:
        c = self.ctx.client
        if c is None:
            self.note("no link", "red")
            return
        word = "paused" if pause else "continued"
        self.ctx.run_txn("pause mission" if pause else "continue mission",
                         lambda: c.commands.pause_continue(pause),
                         lambda _: self.note(f"mission {word}", "green"),
                         on_error=lambda e: self.note(str(e), "red"))  # fmt: skip

    def action_speed(self) -> None:
        c = self.ctx.client
        if c is None:
            self.note("no link", "red")
            return

        def check(text: str) -> str:
            try:
                v = float(text)
            except ValueError:
                return f"{text!r} is not a number"
            return "" if 0.1 <= v <= 50 else "speed must lie in 0.1..50 m/s"

        def done(text: str | None) -> None:
            if text is not None:
                speed = float(text)
                self.ctx.run_txn(f"speed {speed:g} m/s", lambda: c.commands.change_speed(speed),
                                 lambda _: self.note(f"speed set to {speed:g} m/s", "green"),
                                 on_error=lambda e: self.note(str(e), "red"))  # fmt: skip

        self.app.push_screen(PromptScreen("Mission ground speed [m/s]", "5", check), done)

    def action_download(self) -> None:
        client = self.ctx.client
        if client is None:
            self.note("no link", "red")
            return
        self.note("downloading …")

        def done(items: list[MissionItem]) -> None:
            self.show_items(items)
            self.note(f"downloaded {len(items)} items from the vehicle", "green")

        self.ctx.run_txn("mission download", client.mission.download, done, quiet=True,
                         on_error=lambda e: self.note(str(e), "red"))  # fmt: skip

    def action_upload(self) -> None:
        def check(path: str) -> str:
            try:
                load_mission_file(path)
            except MissionFileError as exc:
                return str(exc)
            return ""

        def done(path: str | None) -> None:
            if path:
                self.upload_file(Path(path))

        self.app.push_screen(
            PromptScreen(
                "Upload mission file (.plan or QGC WPL)",
                "",
                check,
                suggester=PathSuggester((".plan", ".waypoints", ".txt")),
            ),
            done,
        )

    def upload_file(self, path: Path) -> None:
        """Parse ``path``, upload it, then download it back to show what the vehicle holds."""
        client = self.ctx.client
        try:
            items = load_mission_file(path)
        except MissionFileError as exc:
            self.note(str(exc), "red")
            return
        if client is None:
            self.note("no link: cannot upload", "red")
            return
        self.note(f"uploading {len(items)} items from {path.name} …")

        def work() -> list[MissionItem]:
            client.mission.upload(items)
            return client.mission.download()

        def done(back: list[MissionItem]) -> None:
            self.show_items(back)
            same = len(back) == len(items)
            self.note(
                f"uploaded {len(items)} items from {path.name}; vehicle holds {len(back)}",
                "green" if same else "yellow",
            )

        self.ctx.run_txn(
            f"upload {path.name}", work, done, on_error=lambda e: self.note(str(e), "red")
        )

    def action_clear(self) -> None:
        client = self.ctx.client
        if client is None:
            self.note("no link", "red")
            return

        def confirmed(yes: bool | None) -> None:
            if yes:
                self.ctx.run_txn(
                    "mission clear",
                    client.mission.clear,
                    lambda _: self.cleared(),
                    on_error=lambda e: self.note(str(e), "red"),
                )

        self.app.push_screen(ConfirmScreen("Clear the vehicle's mission?", "Clear"), confirmed)

    def cleared(self) -> None:
        self.show_items([])
        self.note("mission cleared", "green")

    def action_goto(self) -> None:
        """Make an item current (MISSION_SET_CURRENT): the vehicle flies there next."""
        client = self.ctx.client
        if client is None or not self.items:
            self.note("download or upload a mission first" if client else "no link", "red")
            return
        n = len(self.items)

        def check(text: str) -> str:
            if not text.strip().isdigit() or not 0 <= int(text) < n:
                return f"enter an item number 0..{n - 1}"
            return ""

        def done(text: str | None) -> None:
            if text is not None:
                seq = int(text)
                self.ctx.run_txn(
                    f"go to item {seq}",
                    lambda: client.mission.set_current(seq),
                    lambda _: self.note(f"item {seq} is now current", "green"),
                    on_error=lambda e: self.note(str(e), "red"),
                )

        self.app.push_screen(PromptScreen(f"Make item current (0..{n - 1})", "0", check), done)

    def action_start(self) -> None:
        self.ctx.set_mode("AUTO.MISSION")


def _num(v: float | None) -> str:
    return "—" if v is None else f"{v:.1f}"


def _p(v: float) -> str:
    return "—" if v != v else f"{v:g}"
