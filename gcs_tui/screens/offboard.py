"""Screen 5: attitude setpoints streamed as SET_ATTITUDE_TARGET at 20 Hz (OFFBOARD).

Streaming runs only while this screen is shown: leaving it (or losing the link) stops it at
once, so the vehicle's offboard timeout (0.5 s) drops it into its safe mode.
"""

from __future__ import annotations

import time
from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer, Static

from gcs_tui.context import GcsContext
from gcs_tui.errors import TransactionError
from gcs_tui.screens.base import GcsScreen, LinkBanner
from gcs_tui.screens.modals import PromptScreen
from gcs_tui.store import VehicleView
from gcs_tui.widgets.panels import HorizonView, PlotView

ROLL_STEP_DEG = 1.0
YAW_STEP_DEG = 5.0
THRUST_STEP = 0.02
HOVER_THRUST_PARAMS = ("MPC_THR_HOVER", "HOVER_THRUST", "MOT_THST_HOVER")
OFFBOARD_LEAD_SETPOINTS = 10  # setpoints sent (0.5 s at 20 Hz) before OFFBOARD is requested
OFFBOARD_LEAD_MAX_S = 5.0  # ... or give up and say why


def parse_setpoint(text: str) -> tuple[float, float, float, float]:
    """'roll pitch yaw [thrust]' in degrees (thrust 0..1) -> numbers, or ValueError."""
    parts = text.replace(",", " ").split()
    if len(parts) not in (3, 4):
        raise ValueError("type: roll pitch yaw [thrust], e.g. 5 0 90 0.5")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ValueError("all four values must be numbers") from None
    if any(v != v or v in (float("inf"), float("-inf")) for v in vals):
        raise ValueError("NaN and infinity are not setpoints")
    roll, pitch, yaw = vals[:3]
    thrust = vals[3] if len(vals) == 4 else -1.0
    if abs(roll) > 45 or abs(pitch) > 45:
        raise ValueError("roll and pitch must stay within ±45°")
    if len(vals) == 4 and not 0.0 <= thrust <= 1.0:
        raise ValueError("thrust must lie in 0..1")
    return roll, pitch, yaw, thrust


class OffboardScreen(GcsScreen):
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("left", "nudge(0, -1)", "roll-", show=False),
        Binding("right", "nudge(0, 1)", "roll+", show=False),
        Binding("up", "nudge(1, 1)", "pitch+", show=False),
        Binding("down", "nudge(1, -1)", "pitch-", show=False),
        Binding("left_square_bracket", "nudge(2, -1)", "yaw-", show=False),
        Binding("right_square_bracket", "nudge(2, 1)", "yaw+", show=False),
        Binding("plus,equals_sign", "nudge(3, 1)", "thrust+", show=False),
        Binding("minus", "nudge(3, -1)", "thrust-", show=False),
        Binding("0", "level", "level"),
        Binding("e", "enter", "type setpoint"),
        Binding("space", "toggle", "stream on/off"),
        Binding("o", "offboard", "stream + OFFBOARD"),
    ]
    DEFAULT_CSS = """
    OffboardScreen #obody { height: 1fr; }
    OffboardScreen HorizonView { width: 48; height: 1fr; }
    OffboardScreen #oright { width: 1fr; }
    OffboardScreen #ostate { height: 17; border: round $accent; padding: 0 1; }
    OffboardScreen PlotView { height: 1fr; }
    """

    def compose(self) -> ComposeResult:
        yield LinkBanner()
        with Horizontal(id="obody"):
            yield HorizonView()
            with Vertical(id="oright"):
                yield Static("", id="ostate")
                yield PlotView(
                    "roll", [("roll", "roll"), ("roll_sp", "sp")], "deg", 2.0, id="o-roll"
                )
                yield PlotView(
                    "pitch", [("pitch", "pitch"), ("pitch_sp", "sp")], "deg", 2.0, id="o-pitch"
                )
        yield Footer()

    def __init__(self, ctx: GcsContext) -> None:
        super().__init__(ctx)
        self._was_streaming = False
        self._message = "Space streams this target; o streams it and switches to OFFBOARD."

    def on_mount(self) -> None:
        self.query_one("#ostate").border_title = "Offboard attitude setpoint"

    @property
    def streamer(self):
        c = self.ctx.client
        return None if c is None else c.offboard

    def on_screen_suspend(self) -> None:
        # A dialog over this screen (typing a setpoint, the mode menu, help) is not leaving
        # it; any other screen is. The app also stops the stream whenever another screen is
        # shown, whatever path led there (GcsApp.tick).
        if isinstance(self.app.screen, ModalScreen):
            return
        self.stop_stream("left the offboard screen")

    def stop_stream(self, reason: str) -> None:
        if self.streamer is not None and self.streamer.running:
            self.streamer.stop(reason)
            self.ctx.log_line(5, f"offboard streaming stopped: {reason}")

    def _init_target(self) -> None:
        """Start from the current attitude (yaw) and the vehicle's hover thrust if it has one."""
        if self.streamer is None or self.streamer.has_target:
            return  # a target set since the vehicle (re)appeared is kept
        v = self.ctx.store.view(self.ctx.clock())
        thrust = 0.5
        for name in HOVER_THRUST_PARAMS:
            e = self.ctx.store.param(name)
            if e is not None and 0.0 < e.value < 1.0:
                thrust = e.value
                break
        self.streamer.set_target(0.0, 0.0, v.yaw_deg or 0.0, thrust)

    def action_nudge(self, axis: int, sign: int) -> None:
        s = self.streamer
        if s is None:
            return
        self._init_target()
        tgt = list(s.target())
        step = (ROLL_STEP_DEG, ROLL_STEP_DEG, YAW_STEP_DEG, THRUST_STEP)[axis]
        tgt[axis] += sign * step
        lim = (45.0, 45.0, 1e9, 1.0)[axis]
        tgt[axis] = max(-lim if axis < 3 else 0.0, min(lim, tgt[axis]))
        s.set_target(*tgt)

    def action_level(self) -> None:
        s = self.streamer
        if s is not None:
            self._init_target()
            _, _, yaw, thrust = s.target()
            s.set_target(0.0, 0.0, yaw, thrust)

    def action_enter(self) -> None:
        s = self.streamer
        if s is None:
            return
        self._init_target()

        def check(text: str) -> str:
            try:
                parse_setpoint(text)
            except ValueError as exc:
                return str(exc)
            return ""

        def done(text: str | None) -> None:
            if text is None:
                return
            roll, pitch, yaw, thrust = parse_setpoint(text)
            s.set_target(roll, pitch, yaw, thrust if thrust >= 0 else s.target()[3])

        r, p, y, t = s.target()
        self.app.push_screen(
            PromptScreen(
                "Setpoint: roll pitch yaw [deg] thrust [0..1]", f"{r:g} {p:g} {y:g} {t:.2f}", check
            ),
            done,
        )

    def action_toggle(self) -> None:
        s = self.streamer
        if s is None:
            self._message = "no link"
            return
        if s.running:
            s.stop("stopped by the pilot")
            self.ctx.log_line(5, "offboard streaming stopped by the pilot")
            return
        self._start()

    def _start(self) -> bool:
        s = self.streamer
        if s is None:
            return False
        self._init_target()
        try:
            s.start()
        except TransactionError as exc:
            self._message = str(exc)
            return False
        self.ctx.log_line(6, "offboard streaming SET_ATTITUDE_TARGET at 20 Hz")
        return True

    def action_offboard(self) -> None:
        """Stream, then ask for OFFBOARD once the vehicle has had setpoints for a while (PX4
        accepts OFFBOARD only while setpoints arrive): after 10 of them, 0.5 s at 20 Hz."""
        client, s = self.ctx.client, self.streamer
        if client is None or s is None or not (s.running or self._start()):
            return

        def work() -> None:
            # Counted, not timed: on a busy machine 0.5 s of wall time may hold fewer than
            # ten sends, and the vehicle refuses OFFBOARD without a recent stream.
            deadline = time.monotonic() + OFFBOARD_LEAD_MAX_S
            while s.running and s.sent < OFFBOARD_LEAD_SETPOINTS:
                if time.monotonic() > deadline:
                    raise TransactionError(
                        f"mode OFFBOARD not requested: only {s.sent} setpoints sent in "
                        f"{OFFBOARD_LEAD_MAX_S:g} s"
                    )
                time.sleep(0.01)
            if not s.running:
                raise TransactionError(f"mode OFFBOARD not requested: {s.stop_reason}")
            client.commands.set_mode("OFFBOARD")

        self.ctx.run_txn("mode OFFBOARD", work)

    def redraw(self, v: VehicleView, now_s: float) -> None:
        s = self.streamer
        streaming = s is not None and s.running
        if self._was_streaming and not streaming and s is not None and s.stop_reason:
            if s.stop_reason not in ("stopped by the pilot", "left the offboard screen"):
                self.ctx.log_line(4, f"offboard streaming stopped: {s.stop_reason}")
        self._was_streaming = streaming
        self.query_one(HorizonView).show(v)
        for plot in self.query(PlotView):
            plot.feed(
                self.ctx.store.window([k for k, _ in plot.series], now_s - plot.window_s), now_s
            )
        state = Text()
        if s is not None and s.running:
            state.append(" STREAMING 20 Hz ", style="bold black on green")
            state.append(f"  {s.sent} sent")
        else:
            state.append(" NOT STREAMING ", style="bold white on grey30")
            if s is not None and s.stop_reason:
                state.append(f"  ({s.stop_reason})", style="yellow")
        state.append("   mode ")
        state.append(v.mode, style="bold cyan")
        state.append("  ARMED" if v.armed else "  disarmed", style="red" if v.armed else "green")
        state.append(f"\n\n{'':<8}{'target':>10}{'vehicle':>10}\n", style="grey62")
        if s is not None:
            r, p, y, t = s.target()
            thrust = "—" if v.thrust_sp is None else f"{v.thrust_sp:.2f}"
            for label, tgt, act in (
                ("roll", f"{r:+.1f}°", _d(v.roll_deg)),
                ("pitch", f"{p:+.1f}°", _d(v.pitch_deg)),
                ("yaw", f"{y:+.1f}°", _d(v.yaw_deg)),
                ("thrust", f"{t:.2f}", thrust),
            ):
                state.append(f"{label:<8}", style="grey62")
                state.append(f"{tgt:>10}", style="bold magenta")
                state.append(f"{act:>10}\n", style="bold")
        # Thrust is open loop here: the pilot must see the height and drift it causes.
        state.append("\n")
        for label, val in (
            ("alt", _n(v.alt_m, ".2f", " m")),
            ("climb", _n(v.climb_m_s, "+.2f", " m/s")),
            ("pos", "—" if v.north_m is None or v.east_m is None
             else f"N{v.north_m:+.1f} E{v.east_m:+.1f} m"),
            ("speed", _n(v.groundspeed_m_s, ".2f", " m/s")),
        ):  # fmt: skip
            state.append(f"{label:<8}", style="grey62")
            state.append(f"{val:>20}\n", style="bold")
        state.append(
            f"{self._message}\n←/→ roll  ↑/↓ pitch  [ ] yaw  +/- thrust  0 level  e type",
            style="grey62",
        )
        if v.stale:
            state = Text(state.plain, style="grey42")
        self.query_one("#ostate", Static).update(state, layout=False)


def _n(v: float | None, fmt: str, unit: str = "") -> str:
    return "—" if v is None else f"{format(v, fmt)}{unit}"


def _d(v: float | None) -> str:
    return "—" if v is None else f"{v:+.1f}°"
