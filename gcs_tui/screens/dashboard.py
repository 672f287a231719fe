"""Screen 1: link, vehicle, attitude, horizon, live plots, F-Hybrid summary, messages."""

from __future__ import annotations

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Footer, RichLog, Static

from gcs_tui.context import GcsContext
from gcs_tui.internals import summary_rows
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.store import VehicleView
from gcs_tui.widgets.panels import (
    AttitudePanel,
    HorizonView,
    LinkPanel,
    PlotView,
    VehiclePanel,
    format_log_line,
)


class InternalsSummary(Static):
    """Latest F-Hybrid internals (NAMED_VALUE_FLOAT / DEBUG_VECT), grouped, on one panel."""

    DEFAULT_CSS = "InternalsSummary { border: round $accent; padding: 0 1; height: 1fr; }"

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.border_title = "F-Hybrid internals (2)"
        self._last: dict[str, float] = {}

    def show(self, v: VehicleView) -> None:
        if v.internals == self._last:
            return
        self._last = v.internals
        arst = any(name.startswith("A.") for name in v.internals)
        self.border_title = "ARST internals (2)" if arst else "F-Hybrid internals (2)"
        if not v.internals:
            self.update(
                Text("the vehicle sends no\nNAMED_VALUE_FLOAT yet", style="grey50"), layout=False
            )
            return
        rows = summary_rows(v.internals)
        t = Text()
        header_done = False
        for title, vals in rows:
            if not header_done and vals and vals[0][0] in ("G_R", "a1"):
                t.append(" " * 6)
                for lb, _ in vals:
                    t.append(f"{SHORT_LABELS.get(lb, lb):>7}", style="grey62")
                t.append("\n")
                header_done = True
            t.append(f"{SHORT_LABELS.get(title, title)[:6]:<6}", style="bold cyan")
            for _, val in vals:
                t.append(f"{_short(val):>7}")
            t.append("\n")
        self.update(t, layout=False)


SHORT_LABELS = {"e_track": "err", "altitude": "alt"}  # err: degrees (altitude: metres)


def _short(val: float) -> str:
    return f"{val:+.3f}" if abs(val) < 100 else f"{val:+.3g}"


class DashboardScreen(GcsScreen):
    """The pilot's main view."""

    DEFAULT_CSS = """
    DashboardScreen #top { height: 10; }
    DashboardScreen #top > * { height: 100%; }
    DashboardScreen #linkpanel { width: 38; }
    DashboardScreen #linkbar { display: none; height: 1; border: none; padding: 0 1;
                               background: $boost; }
    DashboardScreen.narrow #linkbar { display: block; }
    DashboardScreen.narrow #linkpanel { display: none; }
    DashboardScreen.narrow #left { display: none; }
    DashboardScreen.narrow VehiclePanel { width: 1fr; }
    DashboardScreen.narrow AttitudePanel { width: 46; }
    DashboardScreen.short #top { height: 9; }
    DashboardScreen.short #row2 { display: none; }
    DashboardScreen.short #log { height: 6; }
    DashboardScreen VehiclePanel { width: 36; }
    DashboardScreen AttitudePanel { width: 1fr; }
    DashboardScreen #left { width: 38; }
    DashboardScreen HorizonView { height: 13; }
    DashboardScreen #plots { width: 1fr; }
    DashboardScreen .plotrow { height: 1fr; }
    DashboardScreen #log { height: 8; border: round $primary; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield LinkPanel(self.ctx.connection_label, compact=True, id="linkbar")
        with Horizontal(id="top"):
            yield LinkPanel(self.ctx.connection_label, id="linkpanel")
            yield VehiclePanel()
            yield AttitudePanel()
        with Horizontal(id="middle"):
            with Vertical(id="left"):
                yield HorizonView()
                yield InternalsSummary()
            with Vertical(id="plots"):
                with Horizontal(classes="plotrow"):
                    yield PlotView(
                        "roll", [("roll", "roll"), ("roll_sp", "sp")], "deg", 2.0, id="p-roll"
                    )
                    yield PlotView(
                        "pitch", [("pitch", "pitch"), ("pitch_sp", "sp")], "deg", 2.0, id="p-pitch"
                    )
                with Horizontal(classes="plotrow", id="row2"):
                    yield PlotView(
                        "yaw", [("yaw", "yaw"), ("yaw_sp", "sp")], "deg", 2.0, id="p-yaw"
                    )
                    yield PlotView("altitude", [("alt", "alt")], "m", 1.0, id="p-alt")
        log = RichLog(id="log", wrap=False, markup=False, max_lines=500)
        log.border_title = "Messages"
        yield log
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self._log_seq = 0

    NARROW_COLS = 118  # below this the horizon column goes and the link panel becomes a line
    SHORT_ROWS = 34  # below this the yaw/altitude plots go

    def on_resize(self, event: events.Resize) -> None:
        self.set_class(event.size.width < self.NARROW_COLS, "narrow")
        self.set_class(event.size.height < self.SHORT_ROWS, "short")

    def redraw(self, v: VehicleView, now_s: float) -> None:
        for panel in self.query(LinkPanel):
            panel.show(v, self.ctx.link_error)
        self.query_one(VehiclePanel).show(v)
        self.query_one(AttitudePanel).show(v)
        self.query_one(HorizonView).show(v)
        self.query_one(InternalsSummary).show(v)
        store = self.ctx.store
        for plot in self.query(PlotView):
            data = store.window([k for k, _ in plot.series], now_s - plot.window_s)
            plot.feed(data, now_s)
        log = self.query_one(RichLog)
        for line in store.messages_after(self._log_seq):
            log.write(format_log_line(line, self.ctx.t_ref))
            self._log_seq = line.seq
