"""The base of every main screen: the link banner and the redraw hook."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.text import Text
from textual.css.query import NoMatches
from textual.screen import Screen
from textual.widgets import Static

from gcs_tui.store import VehicleView

if TYPE_CHECKING:
    from gcs_tui.app import GcsApp


class LinkBanner(Static):
    """A one-line banner across the top when there is no usable link."""

    DEFAULT_CSS = """
    LinkBanner { dock: top; height: 1; width: 100%; display: none; text-style: bold;
                 background: $error; color: $text; content-align: center middle; }
    LinkBanner.waiting { background: $warning; color: black; }
    LinkBanner.shown { display: block; }
    """

    def show(self, v: VehicleView, error: str) -> None:
        if error:
            text, waiting = f"LINK ERROR: {error}", False
        elif v.ever_connected and not v.connected:
            text = f"LINK LOST — no heartbeat for {v.heartbeat_age_s or 0:.1f} s"
            waiting = False
        elif not v.ever_connected:
            text, waiting = "waiting for a vehicle heartbeat…", True
        else:
            self.set_classes("")
            return
        self.update(Text(text))  # not markup: OS errors read "[Errno 98] …"
        self.set_classes("shown waiting" if waiting else "shown")


class GcsScreen(Screen):
    """A main screen: the app calls :meth:`tick` at the redraw rate while it is active."""

    @property
    def gcs(self) -> GcsApp:
        return self.app  # type: ignore[return-value]

    def tick(self, v: VehicleView, now_s: float) -> None:
        if not self.is_mounted:
            return
        try:
            for banner in self.query(LinkBanner):
                banner.show(v, self.gcs.link_error)
            self.redraw(v, now_s)
        except NoMatches:
            return  # the screen's widgets are still being mounted (or torn down)

    def redraw(self, v: VehicleView, now_s: float) -> None:
        """Subclasses draw their widgets from ``v`` here."""
