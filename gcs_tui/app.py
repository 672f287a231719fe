"""The Textual application: screens, flight actions, alerts, and the 20 Hz redraw from the store."""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any, ClassVar

from textual import events
from textual.app import App, ScreenStackError
from textual.binding import Binding, BindingType

from gcs_tui import commands as cmd
from gcs_tui.context import GcsContext
from gcs_tui.errors import CommandRefused, TransactionError
from gcs_tui.link import MAV_AUTOPILOT_ARDUPILOTMEGA, MavClient
from gcs_tui.mav import (
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_LANDING,
    MAV_LANDED_STATE_TAKEOFF,
    Severity,
    mavlink2,
)
from gcs_tui.modes import decode_mode
from gcs_tui.screens.cmdline import CommandLineScreen
from gcs_tui.screens.dashboard import DashboardScreen
from gcs_tui.screens.internals import InternalsScreen
from gcs_tui.screens.map import MapScreen
from gcs_tui.screens.mission import MissionScreen
from gcs_tui.screens.modals import ConfirmScreen, HelpScreen, ModeScreen, PromptScreen
from gcs_tui.screens.offboard import OffboardScreen
from gcs_tui.screens.params import ParamsScreen
from gcs_tui.screens.sticks import SticksScreen
from gcs_tui.store import TelemetryStore, VehicleView

REDRAW_HZ = 20.0  # Textual repaints at most this often; telemetry arrives faster and is merged
IN_AIR_STATES = (MAV_LANDED_STATE_IN_AIR, MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING)
DEBUG_VECT_ID = mavlink2.MAVLINK_MSG_ID_DEBUG_VECT
LOW_BATTERY_PCT = 20.0
FAILSAFE_WORDS = ("failsafe", "fail-safe", "lost", "emergency")
SCREENS = {
    "dashboard": DashboardScreen,
    "internals": InternalsScreen,
    "params": ParamsScreen,
    "mission": MissionScreen,
    "offboard": OffboardScreen,
    "map": MapScreen,
    "sticks": SticksScreen,
}


def check_takeoff_altitude(text: str) -> str:
    """'' if ``text`` is a takeoff altitude in 0.5-500 m, else the reason."""
    try:
        alt = float(text)
    except ValueError:
        return f"{text!r} is not a number"
    if not 0.5 <= alt <= 500.0:  # also rejects NaN
        return "altitude above home must be between 0.5 and 500 m"
    return ""


def in_air(v: VehicleView) -> bool:
    """Whether disarming now would drop the vehicle: its landed state says in the air, taking
    off or landing (PX4 and trirotor-sitl refuse a plain disarm then), or, without a landed
    state, it is armed and above 1 m."""
    if v.landed_state is not None and v.landed_state != 0:
        return v.landed_state in IN_AIR_STATES
    return v.armed and (v.alt_m or 0.0) > 1.0


class GcsApp(App):
    """trirotor-gcs. ``client`` is None when the link could not be opened or for a replay."""

    TITLE = "trirotor-gcs"
    DEFAULT_MODE = "dashboard"
    # The main screens show ?, q and : first in their footers (GcsScreen.BINDINGS); these are
    # the same keys for everywhere else.
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("question_mark", "help", "help", key_display="?", show=False),
        Binding("q", "request_quit", "quit", show=False),
        Binding("colon", "command_line", "cmd", key_display=":", show=False),
        Binding("1", "switch_mode('dashboard')", "dash"),
        Binding("2", "switch_mode('internals')", "internals"),
        Binding("3", "switch_mode('params')", "params"),
        Binding("4", "switch_mode('mission')", "mission"),
        Binding("5", "switch_mode('offboard')", "offboard"),
        Binding("6", "switch_mode('map')", "map"),
        Binding("7", "switch_mode('sticks')", "sticks"),
        Binding("a", "arm", "arm"),
        Binding("D", "disarm", "disarm"),
        Binding("m", "mode", "mode"),
        Binding("t", "takeoff", "takeoff"),
        Binding("l", "land", "land"),
        Binding("r", "rtl", "RTL"),
        Binding("h", "hold", "hold"),
        Binding("ctrl+c", "quit", "quit", show=False, priority=True),
    ]

    def __init__(
        self,
        store: TelemetryStore,
        client: MavClient | None,
        connection_label: str,
        link_error: str = "",
        clock: Callable[[], float] = time.monotonic,
        redraw_hz: float = REDRAW_HZ,
        t_ref: float | None = None,
        offline_reason: str = "no link",
        bell: Callable[[], None] | None = None,
    ) -> None:
        super().__init__()
        self.store = store
        self.client = client
        self.clock = clock
        self.redraw_hz = redraw_hz
        self.ctx = GcsContext(
            store=store,
            client=client,
            connection_label=connection_label,
            clock=clock,
            t_ref=clock() if t_ref is None else t_ref,
            host=self,
            link_error=link_error,
            offline_reason=offline_reason,
        )
        for name, screen in SCREENS.items():
            self.add_mode(name, partial(screen, self.ctx))
        self._bell = bell or self.bell
        self._was_connected = False
        self._epochs = (0, 0)
        self._last_version = -1
        self._last_draw = 0.0
        self._last_screen: object = None
        self._alert_seq = 0
        self._battery_alerted = False
        self.debug_raised = False  # the internals screen asked for DEBUG_VECT at 20 Hz
        self.alerts: list[str] = []  # what rang the bell (for the log and tests)
        self.redraws = 0

    async def on_event(self, event: events.Event) -> None:
        """Keys typed in one go (fast typing, a terminal read that holds several keys, a loaded
        machine) are each routed to the focused widget as they arrive, but a binding runs only
        once its key has bubbled back up to the app. So a key typed right after one that opens a
        dialog ("Enter 7" on the parameter table, "t 1 2" for a take-off height, "u" and a
        path) was routed to the screen under the dialog and came back after the dialog had
        opened; it then ran that screen's or the app's binding (7: the sticks screen, under the
        dialog) and never reached the dialog. Such a key is handed to the screen on top now, as
        if typed after the dialog opened. (Its priority bindings are not run for it: none of
        the dialogs has one for a printable key.)"""
        if isinstance(event, events.Key):
            try:
                top = self.screen
            except ScreenStackError:
                top = None
            if not event.is_forwarded:
                event._gcs_routed_to = top  # type: ignore[attr-defined]
            else:
                routed = getattr(event, "_gcs_routed_to", None)
                if top is not None and routed is not None and routed is not top:
                    again = events.Key(event.key, event.character)
                    again._gcs_routed_to = top  # type: ignore[attr-defined]
                    (self.focused or top)._forward_event(again)
                    return
        await super().on_event(event)

    # convenience for tests and the command line
    @property
    def connection_label(self) -> str:
        return self.ctx.connection_label

    @property
    def link_error(self) -> str:
        return self.ctx.link_error

    @property
    def t_ref(self) -> float:
        return self.ctx.t_ref

    def on_mount(self) -> None:
        if self.ctx.link_error:
            self.log_line(Severity.ERROR, self.ctx.link_error)
        self.set_interval(1.0 / self.redraw_hz, self.tick)
        self.call_after_refresh(self.tick)

    def on_unmount(self) -> None:
        if self.client is not None:
            self.restore_debug_rate(wait=False)
            self.client.close()

    def restore_debug_rate(self, wait: bool = True) -> None:
        """Give DEBUG_VECT back its default rate (interval 0), if the internals screen raised it:
        the vehicle serves other clients too, and its link budget is not ours to keep."""
        c = self.client
        if c is None or not self.debug_raised:
            return
        self.debug_raised = False
        if not wait:
            for _ in range(2):  # quitting: no time for an ack; twice against one lost datagram
                try:
                    c.send_command_nowait(
                        cmd.MAV_CMD_SET_MESSAGE_INTERVAL, (float(DEBUG_VECT_ID), 0.0)
                    )
                except (TransactionError, OSError):
                    return
            return
        self.run_txn(
            "DEBUG_VECT back to its default rate",
            lambda: c.commands.set_message_interval(DEBUG_VECT_ID, 0.0),
            quiet=True,
        )

    def raise_debug_rate(self) -> None:
        c = self.client
        if c is None or self.debug_raised or not self.store.view(self.clock()).connected:
            return

        def raised(_: Any) -> None:
            self.debug_raised = True

        self.debug_raised = True  # set before the ack: leaving quickly must still restore it
        self.run_txn(
            "DEBUG_VECT at 20 Hz",
            lambda: c.commands.set_message_interval(DEBUG_VECT_ID, 20.0),
            raised,
            quiet=True,
        )

    def tick(self) -> None:
        """Redraw the active screen from the store, at most ``redraw_hz`` times a second."""
        wall = time.monotonic()  # pacing uses the wall clock even when ``clock`` is fixed
        version = self.store.version
        try:
            screen = self.screen
        except ScreenStackError:
            return  # shutting down: the interval can fire once more after the screens are gone
        if (
            version == self._last_version
            and screen is self._last_screen
            and wall - self._last_draw < 0.25
        ):
            return  # nothing new; still redraw 4x a second so ages and banners move
        self._last_version, self._last_draw, self._last_screen = version, wall, screen
        now = self.clock()
        v = self.store.view(now)
        if v.connected != self._was_connected and v.ever_connected:
            if v.connected:
                self.log_line(Severity.INFO, f"link up: vehicle {v.system_id} ({v.mode})")
            else:
                self.log_line(Severity.CRITICAL, "LINK LOST: no heartbeat from the vehicle")
                self.alert("LINK LOST")
            self._was_connected = v.connected
        self._check_epochs(v)
        self._check_alerts(v)
        self._guard_streams()
        tick = getattr(screen, "tick", None)
        if tick is not None:
            tick(v, now)
            self.redraws += 1

    def _check_epochs(self, v: VehicleView) -> None:
        epochs = (v.boot_epoch, v.link_epoch)
        if epochs == self._epochs:
            return
        rebooted = v.boot_epoch != self._epochs[0]
        self._epochs = epochs
        if rebooted:
            self.alert("VEHICLE REBOOTED")
            self.notify(
                "The vehicle restarted: parameters, mission and offboard state are refreshed.",
                title="VEHICLE REBOOTED",
                severity="warning",
                timeout=10,
            )
            if self.client is not None and v.connected:
                self.run_txn("download parameters", self.client.params.fetch, quiet=True)

    def _check_alerts(self, v: VehicleView) -> None:
        """The bell (and a toast) for failsafe and low battery; link loss rings in tick."""
        for line in self.store.messages_after(self._alert_seq):
            self._alert_seq = line.seq
            low = line.text.lower()
            if line.source == "vehicle" and (
                line.severity <= Severity.CRITICAL or any(w in low for w in FAILSAFE_WORDS)
            ):
                self.alert(f"vehicle: {line.text}")
        pct = v.battery_pct
        if pct is not None and pct < LOW_BATTERY_PCT and v.connected and not self._battery_alerted:
            self._battery_alerted = True
            self.alert(f"LOW BATTERY {pct:.0f} %")
            self.notify(f"battery at {pct:.0f} %: land soon", title="LOW BATTERY", severity="error")
        elif pct is not None and pct >= LOW_BATTERY_PCT + 5:
            self._battery_alerted = False

    def alert(self, what: str) -> None:
        """Ring the terminal bell for something the pilot must notice now."""
        self.alerts.append(what)
        self._bell()

    def _guard_streams(self) -> None:
        """Offboard setpoints and virtual sticks stream only while their screen is the one shown
        (a dialog over it counts as shown)."""
        if self.client is None:
            return
        if self.client.offboard.running and self.current_mode != "offboard":
            self.client.offboard.stop("left the offboard screen")
            self.log_line(Severity.NOTICE, "offboard streaming stopped: left the offboard screen")
        if self.client.sticks.running and self.current_mode != "sticks":
            self.client.sticks.stop("left the sticks screen")
            self.log_line(Severity.NOTICE, "virtual sticks stopped: left the sticks screen")

    def on_app_blur(self) -> None:
        """The terminal lost focus: the pilot's hands are elsewhere, so the sticks stop."""
        if self.client is not None and self.client.sticks.running:
            self.client.sticks.stop("the terminal lost focus")
            self.log_line(Severity.WARNING, "virtual sticks stopped: the terminal lost focus")

    # ------------------------------------------------------------------------------ helpers
    def log_line(self, severity: Severity | int, text: str) -> None:
        self.ctx.log_line(severity, text)

    def run_txn(
        self,
        label: str,
        work: Callable[[], Any],
        on_done: Callable[[Any], Any] | None = None,
        quiet: bool = False,
        on_error: Callable[[Exception], Any] | None = None,
        report_errors: bool = True,
    ) -> None:
        """Run a blocking link transaction in a worker thread; report the result in the log."""

        def body() -> None:
            try:
                result = work()
            except (TransactionError, OSError, ValueError) as exc:
                self.call_from_thread(self._txn_failed, label, exc, on_error, report_errors)
                return
            self.call_from_thread(self._txn_done, label, result, on_done, quiet)

        self.run_worker(body, thread=True, group="link", exit_on_error=False)

    def _txn_done(self, label: str, result: Any, on_done: Callable | None, quiet: bool) -> None:
        if not quiet:
            self.log_line(Severity.INFO, f"{label}: done")
        if on_done is not None:
            on_done(result)

    def _txn_failed(
        self, label: str, exc: Exception, on_error: Callable | None, report: bool = True
    ) -> None:
        text = str(exc) if str(exc).lower().startswith(label.lower()) else f"{label}: {exc}"
        # One line in the log per refusal: the vehicle's own COMMAND_ACK line is suppressed
        # while the transaction waits (store.quiet_ack), and this line carries its reason.
        if report:
            self.log_line(Severity.ERROR, text)
            self.notify(text, severity="error", timeout=6, markup=False)
        if on_error is not None:
            on_error(exc)

    def _need_client(self) -> MavClient | None:
        if self.client is None:
            self.notify(
                self.ctx.link_error or self.ctx.offline_reason, severity="error", markup=False
            )
        return self.client

    # ------------------------------------------------------------------------------ actions
    def action_arm(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("arm", c.commands.arm)

    def _confirm_force_disarm(self, question: str) -> None:
        c = self.client
        if c is None:
            return

        def confirmed(yes: bool | None) -> None:
            if yes:
                self.run_txn("force disarm", lambda: c.commands.disarm(force=True))

        self.push_screen(ConfirmScreen(question, "Force disarm"), confirmed)

    def action_disarm(self) -> None:
        c = self._need_client()
        if c is None:
            return
        v = self.store.view(self.clock())
        if in_air(v):
            self._confirm_force_disarm(
                "The vehicle is IN THE AIR. Disarming stops the motors and it will fall. "
                "Force disarm?"
            )
            return

        def refused(exc: Exception) -> None:
            if isinstance(exc, CommandRefused) and exc.may_force:
                self._confirm_force_disarm(
                    "The vehicle refused to disarm (it may think it is flying). Force disarm?"
                )

        self.run_txn("disarm", c.commands.disarm, on_error=refused)

    def action_mode(self) -> None:
        v = self.store.view(self.clock())
        if v.autopilot is None:
            self.notify("no vehicle yet", severity="warning")
            return
        if not v.available_modes and self.client is not None and v.connected:
            try:  # ask again: the list fills the menu the next time it is opened
                self.client.commands.request_available_modes()
            except (TransactionError, OSError):
                pass
        modes = self.mode_names(v)
        if not modes:
            self.notify("this vehicle offers no known modes", severity="warning")
            return
        current = next((m.name for m in v.available_modes if m.custom_mode == v.custom_mode),
                       v.mode)  # fmt: skip
        labels = {}
        for m in v.available_modes:  # the vehicle's name, and the one its heartbeat decodes to
            decoded = decode_mode(v.autopilot, v.mav_type or 0, 1, m.custom_mode)
            if decoded.upper() != m.name.upper() and not decoded.startswith("MODE("):
                labels[m.name] = f"{m.name}  ({decoded})"
        self.push_screen(ModeScreen(modes, current, labels), lambda m: m and self.set_mode(m))

    def mode_names(self, v: VehicleView) -> tuple[str, ...]:
        """The vehicle's own selectable modes (AVAILABLE_MODES), else its autopilot's table."""
        from gcs_tui.modes import selectable_modes

        own = tuple(m.name for m in v.available_modes if not m.properties & 2)
        return own or selectable_modes(v.autopilot or 0, v.mav_type or 0)

    def set_mode(self, name: str) -> None:
        if (c := self._need_client()) is None:
            return
        v = self.store.view(self.clock())
        if name == "AUTO.MISSION" and v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            name = "AUTO"
        self.run_txn(f"mode {name}", lambda: c.commands.set_mode(name))

    action_set_mode_named = set_mode

    def action_takeoff(self) -> None:
        if (c := self._need_client()) is None:
            return

        def done(text: str | None) -> None:
            if text is not None:
                alt = float(text)
                self.run_txn(f"takeoff to {alt:g} m", lambda: c.commands.takeoff(alt))

        default = "5"
        p = self.store.param("MIS_TAKEOFF_ALT")
        if p is not None and 0.5 <= p.value <= 500.0:
            default = f"{p.value:g}"
        # The default is selected: typing replaces it, Enter takes it.
        self.push_screen(
            PromptScreen("Take off to altitude above home [m]", default, check_takeoff_altitude),
            done,
        )

    def action_land(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("land", c.commands.land)

    def action_rtl(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("return to launch", c.commands.rtl)

    def action_hold(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("hold", c.commands.hold)

    def action_request_quit(self) -> None:
        """Quit; while the vehicle is armed, ask first (Ctrl-C always quits at once)."""
        v = self.store.view(self.clock())
        if v.connected and v.armed:
            self.push_screen(
                ConfirmScreen("The vehicle is ARMED. Quit the ground station anyway?", "Quit"),
                lambda yes: yes and self.exit(),
            )
            return
        self.exit()

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    def action_command_line(self) -> None:
        self.push_screen(CommandLineScreen(self.ctx, self))
