"""Screen 2: every NAMED_VALUE_FLOAT / DEBUG_VECT series, one live plot per name group."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import VerticalScroll
from textual.widgets import Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.internals import plot_groups
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.store import VehicleView
from gcs_tui.widgets.panels import PlotView

WINDOWS_S = (5.0, 10.0, 20.0, 30.0, 60.0, 120.0)


class InternalsScreen(GcsScreen):
    """Live plots of the controller's internals, as many as the vehicle sends."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("plus,equals_sign", "window(1)", "longer"),
        Binding("minus", "window(-1)", "shorter"),
    ]
    DEFAULT_CSS = """
    InternalsScreen #groups { height: 1fr; layout: grid; grid-size: 2; grid-rows: 9; }
    InternalsScreen PlotView { height: 9; }
    InternalsScreen #hint { height: 1; color: $text-muted; padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        yield Static(
            "F-Hybrid internals: adaptive RST parameters and fuzzy gains G_R/G_S/G_T, "
            "as the vehicle reports them (NAMED_VALUE_FLOAT / DEBUG_VECT).",
            id="hint",
        )
        yield VerticalScroll(id="groups")
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self._window_i = 2
        self._plots: dict[str, PlotView] = {}
        self._empty = Static("No NAMED_VALUE_FLOAT or DEBUG_VECT received from this vehicle yet.")

    def on_mount(self) -> None:
        self.query_one("#groups").mount(self._empty)

    def action_window(self, step: int) -> None:
        self._window_i = max(0, min(len(WINDOWS_S) - 1, self._window_i + step))
        for p in self._plots.values():
            p.window_s = WINDOWS_S[self._window_i]

    def on_screen_resume(self) -> None:
        # The vehicle streams DEBUG_VECT slowly by default; ask for 20 Hz while this screen is
        # shown, and give the default rate back when it is left (or the program quits).
        self.ctx.host.raise_debug_rate()

    def on_screen_suspend(self) -> None:
        from textual.screen import ModalScreen

        if isinstance(self.app.screen, ModalScreen):
            return  # help or a dialog over this screen: still looking at it
        self.ctx.host.restore_debug_rate()

    def redraw(self, v: VehicleView, now_s: float) -> None:
        store = self.ctx.store
        box = self.query_one("#groups")
        for grp in plot_groups(store.internal_names()):
            plot = self._plots.get(grp.title)
            if plot is None or tuple(plot.series) != grp.members:
                if plot is not None:
                    plot.remove()
                ref = store.internals_first() if grp.adaptive else None
                plot = PlotView(
                    grp.title, list(grp.members), "", 0.01, WINDOWS_S[self._window_i], ref
                )
                self._plots[grp.title] = plot
                box.mount(plot)
                if self._empty.parent is not None:
                    self._empty.remove()
            names = [k for k, _ in grp.members]
            plot.feed(store.window(names, now_s - plot.window_s), now_s)
