"""Screen 4: the vehicle's mission: download, progress, upload a .plan/WPL file, clear."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.markup import escape
from textual.widgets import DataTable, Footer, Static

from gcs_tui.missions import MissionFileError, MissionItem, load_mission_file
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.screens.modals import ConfirmScreen, PromptScreen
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
        Binding("s", "start", "start mission"),
        Binding("g", "goto", "go to item"),
    ]
    DEFAULT_CSS = """
    MissionScreen #mstatus { height: 4; padding: 0 1; border: round $primary; }
    MissionScreen DataTable { height: 1fr; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Static("", id="mstatus")
        yield DataTable(id="mtable", cursor_type="row", zebra_stripes=True)
        yield Footer()

    def __init__(self) -> None:
        super().__init__()
        self.items: list[MissionItem] | None = None
        self._marks: dict[int, str] = {}
        self._auto = False
        self._note = "press d to download the vehicle's mission, u to upload a file"

    def on_mount(self) -> None:
        t = self.query_one(DataTable)
        columns = [("", 2), ("#", 4), ("command", 14), ("frame", 8), ("lat", 12), ("lon", 12)]
        columns += [("alt m", 8), ("p1", 7), ("p2", 7), ("p3", 7), ("p4", 7)]
        for key, width in columns:
            t.add_column(key, key=key or "state", width=width)
        t.focus()

    def redraw(self, v: VehicleView, now_s: float) -> None:
        if not self._auto and v.connected and self.gcs.client is not None:
            self._auto = True
            self.action_download()
        t = self.query_one(DataTable)
        if self.items is not None:
            for it in self.items:
                mark = item_state(it.seq, v.mission_seq, v.mission_reached)
                if self._marks.get(it.seq) != mark:
                    t.update_cell(str(it.seq), "state", mark)
                    self._marks[it.seq] = mark
        n = "—" if self.items is None else str(len(self.items))
        cur = "—" if v.mission_seq is None else str(v.mission_seq)
        reached = ", ".join(str(s) for s in v.mission_reached) or "none"
        self.query_one("#mstatus", Static).update(
            f"items on vehicle: [bold]{n}[/]   current: [bold]{cur}[/]   reached: {reached}   "
            f"mode: [cyan]{v.mode}[/]\n{self._note}"
        )

    def note(self, text: str, style: str = "") -> None:
        text = escape(text)  # file names and OS errors may hold "[" ("[Errno 13] …")
        self._note = f"[{style}]{text}[/]" if style else text

    def show_items(self, items: list[MissionItem]) -> None:
        self.items = items
        self._marks = {}
        t = self.query_one(DataTable)
        t.clear()
        for it in items:
            glob = it.frame in (0, 3, 5, 6, 10, 11)
            lat = f"{it.lat_deg:.7f}" if glob and it.x else "—"
            lon = f"{it.lon_deg:.7f}" if glob and it.y else "—"
            t.add_row("", str(it.seq), it.name, FRAMES.get(it.frame, str(it.frame)), lat, lon,
                      f"{it.z:.1f}", *(_p(p) for p in (it.param1, it.param2, it.param3, it.param4)),
                      key=str(it.seq))  # fmt: skip

    def action_download(self) -> None:
        client = self.gcs.client
        if client is None:
            self.note("no link", "red")
            return
        self.note("downloading …")

        def done(items: list[MissionItem]) -> None:
            self.show_items(items)
            self.note(f"downloaded {len(items)} items from the vehicle", "green")

        self.gcs.run_txn("mission download", client.download_mission, done, quiet=True,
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
            PromptScreen("Upload mission file (.plan or QGC WPL)", "mission.plan", check), done
        )

    def upload_file(self, path: Path) -> None:
        """Parse ``path``, upload it, then download it back to show what the vehicle holds."""
        client = self.gcs.client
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
            client.upload_mission(items)
            return client.download_mission()

        def done(back: list[MissionItem]) -> None:
            self.show_items(back)
            same = len(back) == len(items)
            self.note(
                f"uploaded {len(items)} items from {path.name}; vehicle holds {len(back)}",
                "green" if same else "yellow",
            )

        self.gcs.run_txn(
            f"upload {path.name}", work, done, on_error=lambda e: self.note(str(e), "red")
        )

    def action_clear(self) -> None:
        client = self.gcs.client
        if client is None:
            self.note("no link", "red")
            return

        def confirmed(yes: bool | None) -> None:
            if yes:
                self.gcs.run_txn(
                    "mission clear",
                    client.clear_mission,
                    lambda _: self.cleared(),
                    on_error=lambda e: self.note(str(e), "red"),
                )

        self.app.push_screen(ConfirmScreen("Clear the vehicle's mission?", "Clear"), confirmed)

    def cleared(self) -> None:
        self.show_items([])
        self.note("mission cleared", "green")

    def action_goto(self) -> None:
        """Make an item current (MISSION_SET_CURRENT): the vehicle flies there next."""
        client = self.gcs.client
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
                self.gcs.run_txn(
                    f"go to item {seq}",
                    lambda: client.set_mission_current(seq),
                    lambda _: self.note(f"item {seq} is now current", "green"),
                    on_error=lambda e: self.note(str(e), "red"),
                )

        self.app.push_screen(PromptScreen(f"Make item current (0..{n - 1})", "0", check), done)

    def action_start(self) -> None:
        self.gcs.action_set_mode_named("AUTO.MISSION")


def _p(v: float) -> str:
    return "—" if v != v else f"{v:g}"
