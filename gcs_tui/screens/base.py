"""The base of every main screen: the link banner, the stale look and the redraw hook."""

from __future__ import annotations

from typing import ClassVar

from rich.text import Text
from textual.binding import Binding, BindingType
from textual.css.query import NoMatches
from textual.screen import Screen
from textual.widgets import Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.store import VehicleView

NO_VEHICLE_HINT_S = 5.0  # after this long without a heartbeat the banner says what to check


class LinkBanner(Static):
    """A one-line banner across the top when there is no usable link."""

    DEFAULT_CSS = """
    LinkBanner { dock: top; height: auto; max-height: 3; width: 100%; display: none;
                 text-style: bold; background: $error; color: $text;
                 content-align: center middle; }
    LinkBanner.waiting { background: $warning; color: black; }
    LinkBanner.shown { display: block; }
    """

    def show(self, v: VehicleView, error: str, waited_s: float = 0.0, where: str = "") -> None:
        if error:
            text, waiting = f"LINK ERROR: {error}", False
        elif v.ever_connected and not v.connected:
            text = (
                f"LINK LOST — no heartbeat for {v.heartbeat_age_s or 0:.1f} s — "
                "values shown are STALE"
            )
            waiting = False
        elif not v.ever_connected:
            text, waiting = "waiting for a vehicle heartbeat…", True
            if waited_s >= NO_VEHICLE_HINT_S:
                text = no_vehicle_hint(where, waited_s)
        else:
            self.set_classes("")
            return
        self.update(Text(text))  # not markup: OS errors read "[Errno 98] …"
        self.set_classes("shown waiting" if waiting else "shown")


def no_vehicle_hint(where: str, waited_s: float) -> str:
    """What to check when no vehicle answered: the port we listen on, the emulator."""
    listen = where.startswith("udpin:")
    port = where.rsplit(":", 1)[-1] if ":" in where else where
    if listen:
        how = (
            f"listening on {where.removeprefix('udpin:')}: is trirotor-sitl running and sending "
            f"there? (bash scripts/run, or trirotor-sitl --out udp:127.0.0.1:{port})"
        )
    else:
        how = f"sending to {where}: is the vehicle on? is that the right address and port?"
    return f"waiting for a vehicle heartbeat ({waited_s:.0f} s) — {how}"


def stale_text(t: Text) -> Text:
    """``t`` greyed out: what a panel shows while the link is lost."""
    return Text(t.plain, style="grey42")


HEAD_BINDINGS: tuple[Binding, ...] = (
    Binding("question_mark", "app.help", "help", key_display="?"),
    Binding("q", "app.request_quit", "quit"),
    Binding("colon", "app.command_line", "cmd", key_display=":"),
)


class GcsScreen(Screen):
    """A main screen: the app calls :meth:`tick` at the redraw rate while it is active."""

    # Help, quit and the command line come first in every screen's footer (a screen's own
    # bindings follow, then the app's): a narrow terminal cuts the footer from the right.
    BINDINGS: ClassVar[list[BindingType]] = list(HEAD_BINDINGS)
    DEFAULT_CSS = "GcsScreen.stale DataTable { color: $text-disabled; }"

    def __init_subclass__(cls, **kw) -> None:
        super().__init_subclass__(**kw)
        own = [b for b in cls.__dict__.get("BINDINGS", []) if b not in HEAD_BINDINGS]
        cls.BINDINGS = [*HEAD_BINDINGS, *own]  # a screen's own keys come after ? q :

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__()
        self.ctx = ctx
        self._started_s = ctx.clock()
        self._footer_filled = False

    def _fill_footer(self) -> None:
        """Until the footer shows its keys, ask it again (see on_screen_resume)."""
        for footer in self.query(Footer):
            if footer.children:
                self._footer_filled = True
            else:
                self.refresh_bindings()

    def on_screen_resume(self) -> None:
        # The footer fills itself on a bindings change; a screen that focuses a widget while
        # it mounts can miss the first one and show an empty footer until a key is pressed.
        self.call_after_refresh(self.refresh_bindings)

    def tick(self, v: VehicleView, now_s: float) -> None:
        if not self.is_mounted:
            return
        try:
            if not self._footer_filled:
                self._fill_footer()
            self.set_class(v.stale, "stale")
            for banner in self.query(LinkBanner):
                banner.show(
                    v, self.ctx.link_error, now_s - self._started_s, self.ctx.connection_label
                )
            self.redraw(v, now_s)
        except NoMatches:
            return  # the screen's widgets are still being mounted (or torn down)

    def redraw(self, v: VehicleView, now_s: float) -> None:
        """Subclasses draw their widgets from ``v`` here."""
