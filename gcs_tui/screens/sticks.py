"""Screen 7: virtual sticks: fly MANUAL / ALTCTL / POSCTL from the keyboard (MANUAL_CONTROL).

Arrows are the right stick (roll, pitch), ``[``/``]`` yaw, ``+``/``-`` throttle (0.5 holds
altitude in ALTCTL/POSCTL). Roll, pitch and yaw spring back to centre when the key is released
(no repeat for 0.6 s). ``Space`` starts/stops streaming at 25 Hz; leaving the screen, the
terminal losing focus or the link dropping stops it.
"""

from __future__ import annotations

from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal
from textual.widgets import Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.errors import TransactionError
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.sticks import STICK_RATE_HZ, Sticks
from gcs_tui.store import VehicleView

THROTTLE_STEP = 0.05
GAINS = (0.25, 0.5, 0.75, 1.0)


def stick_box(x: float, y: float, size: int = 9) -> list[str]:
    """A square of ``size`` rows with a ● at stick position x (right +), y (up +)."""
    w = size * 2 - 1
    col = round((x + 1) / 2 * (w - 1))
    row = round((1 - (y + 1) / 2) * (size - 1))
    lines = []
    for r in range(size):
        cells = ["·" if (r == size // 2 or c == w // 2) else " " for c in range(w)]
        if r == row:
            cells[col] = "●"
        lines.append("".join(cells))
    return lines


class SticksScreen(GcsScreen):
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("space", "toggle", "stream on/off"),
        Binding("left", "stick('roll', -1)", "roll-", show=False),
        Binding("right", "stick('roll', 1)", "roll+", show=False),
        Binding("up", "stick('pitch', 1)", "pitch fwd", show=False),
        Binding("down", "stick('pitch', -1)", "pitch back", show=False),
        Binding("left_square_bracket", "stick('yaw', -1)", "yaw-", show=False),
        Binding("right_square_bracket", "stick('yaw', 1)", "yaw+", show=False),
        Binding("plus,equals_sign,pageup", "throttle(1)", "thr+", show=False),
        Binding("minus,pagedown", "throttle(-1)", "thr-", show=False),
        Binding("0", "centre", "centre"),
        Binding("less_than_sign", "gain(-1)", "gain-", show=False),
        Binding("greater_than_sign", "gain(1)", "gain+", show=False),
    ]
    DEFAULT_CSS = """
    SticksScreen #sbody { height: 1fr; }
    SticksScreen #sticks { width: 44; border: round $accent; padding: 0 1; }
    SticksScreen #sstate { width: 1fr; border: round $primary; padding: 0 1; }
    """

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self.gain_i = 1
        self._message = "Space starts MANUAL_CONTROL; then switch to POSCTL/ALTCTL (m or :mode)."

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        with Horizontal(id="sbody"):
            yield Static("", id="sticks")
            yield Static("", id="sstate")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#sticks").border_title = "Virtual sticks (7)"
        self.query_one("#sstate").border_title = "Vehicle"

    @property
    def streamer(self):
        c = self.ctx.client
        return None if c is None else c.sticks

    def on_screen_suspend(self) -> None:
        from textual.screen import ModalScreen

        if isinstance(self.app.screen, ModalScreen):
            return  # a dialog over this screen (mode menu, help) is not leaving it
        s = self.streamer
        if s is not None and s.running:
            s.stop("left the sticks screen")
            self.ctx.log_line(5, "virtual sticks stopped: left the sticks screen")

    def action_toggle(self) -> None:
        s = self.streamer
        if s is None:
            self._message = self.ctx.offline_reason
            return
        if s.running:
            s.stop("stopped by the pilot")
            self.ctx.log_line(5, "virtual sticks stopped by the pilot")
            return
        try:
            s.centre()
            s.start()
        except TransactionError as exc:
            self._message = str(exc)
            return
        self.ctx.log_line(6, f"virtual sticks: MANUAL_CONTROL at {STICK_RATE_HZ:.0f} Hz")

    def action_stick(self, axis: str, sign: int) -> None:
        s = self.streamer
        if s is not None:
            s.deflect(axis, sign * GAINS[self.gain_i])

    def action_throttle(self, sign: int) -> None:
        s = self.streamer
        if s is not None:
            s.set_throttle(s.sticks().throttle + sign * THROTTLE_STEP)

    def action_centre(self) -> None:
        if self.streamer is not None:
            self.streamer.centre()

    def action_gain(self, step: int) -> None:
        self.gain_i = max(0, min(len(GAINS) - 1, self.gain_i + step))

    def redraw(self, v: VehicleView, now_s: float) -> None:
        s = self.streamer
        sticks = s.sticks() if s is not None else Sticks()
        t = Text()
        if s is not None and s.running:
            t.append(f" STREAMING {STICK_RATE_HZ:.0f} Hz ", style="bold black on green")
            t.append(f"  {s.sent} sent\n")
        else:
            t.append(" NOT STREAMING ", style="bold white on grey30")
            if s is not None and s.stop_reason:
                t.append(f" ({s.stop_reason})", style="yellow")
            t.append("\n")
        left = stick_box(sticks.yaw, sticks.throttle * 2 - 1)
        right = stick_box(sticks.roll, sticks.pitch)
        t.append(" thr/yaw              roll/pitch\n", style="grey62")
        for a, b in zip(left, right, strict=True):
            t.append(f"{a}  {b}\n", style="bold cyan")
        t.append(f"roll {sticks.roll:+.2f} pitch {sticks.pitch:+.2f} yaw {sticks.yaw:+.2f}\n")
        t.append(f"throttle {sticks.throttle:.2f}  gain {GAINS[self.gain_i]:.2f} (< >)\n")
        t.append("←→ roll ↑↓ pitch [ ] yaw +/- throttle 0 centre", style="grey62")
        self.query_one("#sticks", Static).update(t)
        st = Text()
        st.append(f"{v.mode}", style="bold cyan")
        st.append("  ARMED\n" if v.armed else "  disarmed\n", style="red" if v.armed else "green")
        for label, val in (
            ("alt", _n(v.alt_m, ".2f", " m")),
            ("climb", _n(v.climb_m_s, "+.2f", " m/s")),
            ("ground speed", _n(v.groundspeed_m_s, ".2f", " m/s")),
            ("north", _n(v.north_m, "+.1f", " m")),
            ("east", _n(v.east_m, "+.1f", " m")),
            ("heading", _n(v.heading_deg, ".0f", "°")),
        ):
            st.append(f"{label:<13}", style="grey62")
            st.append(f"{val}\n", style="bold")
        st.append(f"\n{self._message}", style="grey62")
        if v.stale:
            st = Text(st.plain, style="grey42")
        self.query_one("#sstate", Static).update(st)


def _n(v: float | None, fmt: str, unit: str = "") -> str:
    return "—" if v is None else f"{format(v, fmt)}{unit}"
