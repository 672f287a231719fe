"""Screen 3: the vehicle's parameters: filter, edit with validation, save and load files."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.markup import escape
from textual.widgets import DataTable, Footer, Input, Static

from gcs_tui.link import ParamSetResult
from gcs_tui.params import (
    ParamFileError,
    ParamValueError,
    load_params,
    same_value,
    save_params,
    validate_value,
)
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.screens.modals import PromptScreen
from gcs_tui.store import VehicleView

PARAM_TYPES = {1: "UINT8", 2: "INT8", 3: "UINT16", 4: "INT16", 5: "UINT32", 6: "INT32", 9: "REAL32"}


class ParamsScreen(GcsScreen):
    """Full parameter list, live: values update as PARAM_VALUE arrives."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("slash", "focus_filter", "filter"),
        Binding("R", "reload", "reload"),
        Binding("s", "save", "save file"),
        Binding("o", "load", "load file"),
        Binding("escape", "focus_table", "table", show=False),
    ]
    DEFAULT_CSS = """
    ParamsScreen #filter { height: 3; }
    ParamsScreen DataTable { height: 1fr; }
    ParamsScreen #pstatus { height: 2; padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Input(placeholder="filter by name ( / )", id="filter")
        yield DataTable(id="ptable", cursor_type="row", zebra_stripes=True)
        yield Static("", id="pstatus")
        yield Footer()

    def __init__(self) -> None:
        super().__init__()
        self._shown: dict[str, float] = {}
        self._filter = ""
        self._requested = False
        self._counts = ""
        self._status = "Enter edits the selected parameter; / filters; s saves, o loads a file"

    def on_mount(self) -> None:
        t = self.query_one(DataTable)
        t.add_column("name", key="name", width=18)
        t.add_column("value", key="value", width=16)
        t.add_column("type", key="type", width=7)
        t.add_column("index", key="index", width=6)
        t.focus()

    def on_screen_resume(self) -> None:
        self._requested = False

    def status(self, text: str, style: str = "") -> None:
        """Show the outcome of the last action under the table (kept until the next one)."""
        text = escape(text)  # file names and OS errors may hold "[" ("[Errno 13] …")
        self._status = f"[{style}]{text}[/]" if style else text
        self._show_status()

    def _show_status(self) -> None:
        self.query_one("#pstatus", Static).update(f"[$text-muted]{self._counts}[/]\n{self._status}")

    # ------------------------------------------------------------------------------ drawing
    def redraw(self, v: VehicleView, now_s: float) -> None:
        if not self._requested and v.connected and v.param_count is None and self.gcs.client:
            self._requested = True
            self.gcs.run_txn("download parameters", self.gcs.client.fetch_params)
        params = self.gcs.store.params()
        t = self.query_one(DataTable)
        wanted = {n: e for n, e in params.items() if self._filter in n.upper()}
        if set(wanted) != set(self._shown):
            self._rebuild(t, wanted)
        else:
            for n, e in wanted.items():
                if self._shown[n] != e.value:
                    t.update_cell(n, "value", _fmt(e.value))
                    self._shown[n] = e.value
        got = f"{v.params_received}/{v.param_count}" if v.param_count is not None else "—"
        counts = f"{len(wanted)} shown, {got} received from the vehicle"
        if counts != self._counts:
            self._counts = counts
            self._show_status()

    def _rebuild(self, t: DataTable, wanted: dict) -> None:
        cursor_key = None
        if t.row_count and t.cursor_row < t.row_count:
            cursor_key = t.coordinate_to_cell_key((t.cursor_row, 0)).row_key.value
        t.clear()
        for n in sorted(wanted):
            e = wanted[n]
            t.add_row(n, _fmt(e.value), PARAM_TYPES.get(e.type, str(e.type)), str(e.index), key=n)
        self._shown = {n: e.value for n, e in wanted.items()}
        if cursor_key in self._shown:
            t.move_cursor(row=t.get_row_index(cursor_key))

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "filter":
            self._filter = event.value.strip().upper()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "filter":
            self.query_one(DataTable).focus()

    def action_focus_filter(self) -> None:
        self.query_one("#filter", Input).focus()

    def action_focus_table(self) -> None:
        self.query_one(DataTable).focus()

    # ------------------------------------------------------------------------------ editing
    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        name = str(event.row_key.value)
        entry = self.gcs.store.param(name)
        if entry is None:
            return

        def check(text: str) -> str:
            try:
                validate_value(text, entry)
            except ParamValueError as exc:
                return str(exc)
            return ""

        def done(text: str | None) -> None:
            if text is None:
                return
            self.set_param(name, validate_value(text, entry))

        self.app.push_screen(PromptScreen(f"New value for {name} (now {_fmt(entry.value)})",
                                          _fmt(entry.value), check), done)  # fmt: skip

    def set_param(self, name: str, value: float) -> None:
        client = self.gcs.client
        if client is None:
            self.status("no link: cannot set parameters", "red")
            return
        self.status(f"setting {name} = {_fmt(value)} …")

        def work() -> ParamSetResult:
            return client.set_param(name, value)

        def done(res: ParamSetResult) -> None:
            if res.accepted:
                self.status(f"{name} = {_fmt(res.echoed)}: confirmed by the vehicle", "green")
            else:
                self.status(
                    f"{name}: REFUSED, the vehicle kept {_fmt(res.echoed)} "
                    f"(asked {_fmt(res.requested)})",
                    "bold red",
                )

        self.gcs.run_txn(f"set {name}", work, done, quiet=True)

    def action_reload(self) -> None:
        if self.gcs.client is not None:
            self._shown = {}
            self.gcs.run_txn("download parameters", self.gcs.client.fetch_params)

    def action_save(self) -> None:
        def done(path: str | None) -> None:
            if not path:
                return
            v = self.gcs.store.view(self.gcs.clock())
            try:
                p = save_params(
                    path, self.gcs.store.params(), v.system_id or 1, v.component_id or 1
                )
            except ParamFileError as exc:
                self.status(str(exc), "red")
                return
            self.status(f"saved {len(self.gcs.store.params())} parameters to {p}", "green")

        self.app.push_screen(PromptScreen("Save parameters to file", "vehicle.params"), done)

    def action_load(self) -> None:
        def check(path: str) -> str:
            try:
                load_params(path)
            except ParamFileError as exc:
                return str(exc)
            return ""

        def done(path: str | None) -> None:
            if path:
                self.load_file(Path(path))

        self.app.push_screen(
            PromptScreen("Load parameters from file", "vehicle.params", check), done
        )

    def load_file(self, path: Path) -> None:
        """Send every value in ``path`` that differs from the vehicle's; report the outcome."""
        client = self.gcs.client
        try:
            wanted = load_params(path)
        except ParamFileError as exc:
            self.status(str(exc), "red")
            return
        if client is None:
            self.status("no link: cannot set parameters", "red")
            return
        current = self.gcs.store.params()
        unknown = [fp.name for fp in wanted if fp.name not in current]
        todo = [
            fp
            for fp in wanted
            if fp.name in current and not same_value(current[fp.name].value, fp.value)
        ]

        def work() -> tuple[int, list[str]]:
            refused = []
            for fp in todo:
                entry = current[fp.name]
                value = validate_value(repr(fp.value), entry)
                if not client.set_param(fp.name, value).accepted:
                    refused.append(fp.name)
            return len(todo) - len(refused), refused

        def done(res: tuple[int, list[str]]) -> None:
            changed, refused = res
            equal = len(wanted) - len(todo) - len(unknown)
            text = f"{path.name}: {changed} changed, {equal} already equal"
            if refused:
                text += f", refused: {', '.join(refused)}"
            if unknown:
                text += f", unknown to this vehicle: {', '.join(unknown[:6])}"
            self.status(text, "yellow" if refused or unknown else "green")

        self.status(f"sending {len(todo)} values from {path.name} …")
        self.gcs.run_txn(f"load {path.name}", work, done, quiet=True)


def _fmt(v: float) -> str:
    return f"{v:.7g}"
