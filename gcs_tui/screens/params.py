"""Screen 3: the vehicle's parameters: filter, edit with validation, save and load files."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.markup import escape
from textual.widgets import DataTable, Footer, Input, Static

from gcs_tui.context import GcsContext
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


class ParamTable(DataTable):
    """The parameter table. Enter opens the edit dialog in its own key binding, not through a
    ``RowSelected`` message: a message is handled only after the keys already typed behind
    Enter, so "Enter 7" typed in one go sent the 7 to the app (screen 7, under the dialog)
    instead of into the dialog. A click on the cursor row still edits (``RowSelected``)."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("enter", "edit_row", "edit", show=False)]

    def action_edit_row(self) -> None:
        if self.row_count and isinstance(self.screen, ParamsScreen):
            key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key
            self.screen.edit(str(key.value))


class ParamsScreen(GcsScreen):
    """Full parameter list, live: values update as PARAM_VALUE arrives. Units, range, default
    and description come from the vehicle's parameter metadata when it publishes them."""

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
    ParamsScreen #pstatus { height: auto; max-height: 4; padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Input(placeholder="filter by name ( / )", id="filter")
        yield ParamTable(id="ptable", cursor_type="row", zebra_stripes=True)
        yield Static("", id="pstatus")
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self._shown: dict[str, float] = {}
        self._meta_shown = 0
        self._meta_boot: int | None = None
        self._filter = ""
        self._requested = False
        self._boot = 0
        self._counts = ""
        self._status = "Enter edits the selected parameter; / filters; s saves, o loads a file"

    def on_mount(self) -> None:
        t = self.query_one(DataTable)
        t.add_column("name", key="name", width=16)
        t.add_column("value", key="value", width=12)
        t.add_column("units", key="units", width=7)
        t.add_column("range", key="range", width=13)
        t.add_column("default", key="default", width=9)
        t.add_column("description", key="desc", width=60)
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
        if v.boot_epoch != self._boot:
            self._boot = v.boot_epoch  # a restarted vehicle: nothing shown is confirmed any more
            self._shown = {}
            self._requested = True  # the app downloads the list again
            self.status("the vehicle rebooted: parameters downloaded again", "yellow")
        if not self._requested and v.connected and v.param_count is None and self.ctx.client:
            self._requested = True
            self.ctx.run_txn("download parameters", self.ctx.client.params.fetch)
        if self._meta_boot != v.boot_epoch and v.connected and self.ctx.client is not None:
            self._meta_boot = v.boot_epoch
            self.ctx.run_txn(
                "parameter metadata",
                self.ctx.client.params.fetch_metadata,
                lambda n: self.ctx.log_line(6, f"parameter metadata: {n} parameters described"),
                quiet=True,
                on_error=lambda e: self.ctx.log_line(6, f"no parameter metadata: {e}"),
                report_errors=False,
            )
        params = self.ctx.store.params()
        meta = self.ctx.store.param_meta()
        t = self.query_one(DataTable)
        wanted = {n: e for n, e in params.items() if self._filter in n.upper()}
        if set(wanted) != set(self._shown) or len(meta) != self._meta_shown:
            self._rebuild(t, wanted, meta)
        else:
            for n, e in wanted.items():
                if self._shown[n] != e.value:
                    t.update_cell(n, "value", _fmt_value(e.value, meta.get(n)))
                    self._shown[n] = e.value
        got = f"{v.params_received}/{v.param_count}" if v.param_count is not None else "—"
        counts = f"{len(wanted)} shown, {got} received from the vehicle"
        counts += f", metadata for {len(meta)}" if meta else ", no metadata from the vehicle"
        if counts != self._counts:
            self._counts = counts
            self._show_status()

    def _rebuild(self, t: DataTable, wanted: dict, meta: dict) -> None:
        cursor_key = None
        if t.row_count and t.cursor_row < t.row_count:
            cursor_key = t.coordinate_to_cell_key((t.cursor_row, 0)).row_key.value
        t.clear()
        for n in sorted(wanted):
            e = wanted[n]
            m = meta.get(n)
            t.add_row(
                n,
                _fmt_value(e.value, m),
                m.units if m else "",
                m.range_text() if m else "",
                "" if m is None or m.default is None else _fmt(m.default),
                m.short_desc if m else PARAM_TYPES.get(e.type, str(e.type)),
                key=n,
            )
        self._shown = {n: e.value for n, e in wanted.items()}
        self._meta_shown = len(meta)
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
        self.edit(str(event.row_key.value))  # a click on the cursor row; Enter: ParamTable

    def edit(self, name: str) -> None:
        """Open the dialog that sets ``name`` (the value is checked before it is sent)."""
        entry = self.ctx.store.param(name)
        if entry is None:
            return
        meta = self.ctx.store.param_meta().get(name)

        def check(text: str) -> str:
            try:
                value = validate_value(text, entry)
            except ParamValueError as exc:
                return str(exc)
            return meta.check(value) if meta is not None else ""

        def done(text: str | None) -> None:
            if text is None or check(text):
                return  # cancelled (an empty or invalid line never reaches the vehicle)
            self.set_param(name, validate_value(text, entry))

        details = _details(meta)
        self.app.push_screen(
            PromptScreen(f"New value for {name} (now {_fmt(entry.value)})", _fmt(entry.value),
                         check, details=details),
            done,
        )  # fmt: skip

    def set_param(self, name: str, value: float) -> None:
        client = self.ctx.client
        if client is None:
            self.status("no link: cannot set parameters", "red")
            return
        self.status(f"setting {name} = {_fmt(value)} …")

        def work() -> ParamSetResult:
            return client.params.set(name, value)

        def done(res: ParamSetResult) -> None:
            if res.accepted:
                self.status(f"{name} = {_fmt(res.echoed)}: confirmed by the vehicle", "green")
            else:
                why = f": {res.reason}" if res.reason else " (the vehicle gave no reason)"
                self.status(
                    f"{name}: REFUSED, the vehicle kept {_fmt(res.echoed)} "
                    f"(asked {_fmt(res.requested)}){why}",
                    "bold red",
                )

        self.ctx.run_txn(f"set {name}", work, done, quiet=True)

    def action_reload(self) -> None:
        if self.ctx.client is not None:
            self._shown = {}
            self.ctx.run_txn("download parameters", self.ctx.client.params.fetch)

    def action_save(self) -> None:
        def done(path: str | None) -> None:
            if not path:
                return
            v = self.ctx.store.view(self.ctx.clock())
            try:
                p = save_params(
                    path, self.ctx.store.params(), v.system_id or 1, v.component_id or 1
                )
            except ParamFileError as exc:
                self.status(str(exc), "red")
                return
            self.status(f"saved {len(self.ctx.store.params())} parameters to {p}", "green")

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
        client = self.ctx.client
        try:
            wanted = load_params(path)
        except ParamFileError as exc:
            self.status(str(exc), "red")
            return
        if client is None:
            self.status("no link: cannot set parameters", "red")
            return
        current = self.ctx.store.params()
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
                if not client.params.set(fp.name, value).accepted:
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
        self.ctx.run_txn(f"load {path.name}", work, done, quiet=True)


def _fmt(v: float) -> str:
    return f"{v:.7g}"


def _fmt_value(v: float, meta) -> str:
    """The value, with its meaning when the metadata lists named values ('1 on')."""
    label = meta.value_label(v) if meta is not None else ""
    return f"{_fmt(v)} {label}" if label else _fmt(v)


def _details(meta) -> str:
    """What the edit dialog says about a parameter: description, range, default, values."""
    if meta is None:
        return "(the vehicle published no metadata for this parameter)"
    lines = [meta.short_desc] if meta.short_desc else []
    if meta.long_desc and meta.long_desc != meta.short_desc:
        lines.append(meta.long_desc)
    facts = []
    if meta.range_text():
        facts.append(f"range {meta.range_text()} {meta.units}".rstrip())
    elif meta.units:
        facts.append(f"units {meta.units}")
    if meta.default is not None:
        facts.append(f"default {_fmt(meta.default)}")
    if facts:
        lines.append(", ".join(facts))
    if meta.values:
        lines.append("values: " + ", ".join(f"{v:g} = {d}" for v, d in meta.values))
    return "\n".join(lines)
