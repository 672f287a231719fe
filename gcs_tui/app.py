"""The Textual application: screens, flight actions, and the 20 Hz redraw from the store."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, ClassVar

from textual.app import App, ScreenStackError
from textual.binding import Binding, BindingType

from gcs_tui.link import MAV_AUTOPILOT_ARDUPILOTMEGA, MavClient, TransactionError
from gcs_tui.modes import selectable_modes
from gcs_tui.screens.dashboard import DashboardScreen
from gcs_tui.screens.internals import InternalsScreen
from gcs_tui.screens.mission import MissionScreen
from gcs_tui.screens.modals import ConfirmScreen, HelpScreen, ModeScreen, PromptScreen
from gcs_tui.screens.offboard import OffboardScreen
from gcs_tui.screens.params import ParamsScreen
from gcs_tui.store import TelemetryStore, VehicleView

REDRAW_HZ = 20.0  # Textual repaints at most this often; telemetry arrives faster and is merged
IN_AIR_STATES = (2, 3, 4)  # EXTENDED_SYS_STATE: in air, taking off, landing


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
    MODES: ClassVar[dict[str, Any]] = {
        "dashboard": DashboardScreen,
        "internals": InternalsScreen,
        "params": ParamsScreen,
        "mission": MissionScreen,
        "offboard": OffboardScreen,
    }
    DEFAULT_MODE = "dashboard"
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("1", "switch_mode('dashboard')", "dash"),
        Binding("2", "switch_mode('internals')", "internals"),
        Binding("3", "switch_mode('params')", "params"),
        Binding("4", "switch_mode('mission')", "mission"),
        Binding("5", "switch_mode('offboard')", "offboard"),
        Binding("a", "arm", "arm"),
        Binding("D", "disarm", "disarm"),
        Binding("m", "mode", "mode"),
        Binding("t", "takeoff", "takeoff"),
        Binding("l", "land", "land"),
        Binding("r", "rtl", "RTL"),
        Binding("h", "hold", "hold"),
        Binding("question_mark", "help", "help"),
        Binding("q", "request_quit", "quit"),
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
    ) -> None:
        super().__init__()
        self.store = store
        self.client = client
        self.connection_label = connection_label
        self.link_error = link_error
        self.offline_reason = offline_reason  # why actions are refused when client is None
        self.clock = clock
        self.redraw_hz = redraw_hz
        self.t_ref = clock() if t_ref is None else t_ref  # log times are shown relative to this
        self._was_connected = False
        self._last_version = -1
        self._last_draw = 0.0
        self._last_screen: object = None
        self.redraws = 0

    def on_mount(self) -> None:
        if self.link_error:
            self.log_line(3, self.link_error)
        self.set_interval(1.0 / self.redraw_hz, self.tick)
        self.call_after_refresh(self.tick)

    def on_unmount(self) -> None:
        if self.client is not None:
            self.client.close()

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
                self.log_line(6, f"link up: vehicle {v.system_id} ({v.mode})")
            else:
                self.log_line(2, "LINK LOST: no heartbeat from the vehicle")
            self._was_connected = v.connected
        self._guard_offboard(screen)
        tick = getattr(screen, "tick", None)
        if tick is not None:
            tick(v, now)
            self.redraws += 1

    def _guard_offboard(self, screen: object) -> None:
        """Offboard setpoints stream only while the offboard screen is the one shown (a dialog
        over it counts as shown)."""
        if self.client is None or not self.client.offboard.running:
            return
        if self.current_mode != "offboard":
            self.client.offboard.stop("left the offboard screen")
            self.log_line(5, "offboard streaming stopped: left the offboard screen")

    # ------------------------------------------------------------------------------ helpers
    def log_line(self, severity: int, text: str) -> None:
        self.store.log(severity, text, self.clock(), source="gcs")

    def run_txn(
        self,
        label: str,
        work: Callable[[], Any],
        on_done: Callable[[Any], Any] | None = None,
        quiet: bool = False,
        on_error: Callable[[Exception], Any] | None = None,
    ) -> None:
        """Run a blocking link transaction in a worker thread; report the result in the log."""

        def body() -> None:
            try:
                result = work()
            except (TransactionError, OSError, ValueError) as exc:
                self.call_from_thread(self._txn_failed, label, exc, on_error)
                return
            self.call_from_thread(self._txn_done, label, result, on_done, quiet)

        self.run_worker(body, thread=True, group="link", exit_on_error=False)

    def _txn_done(self, label: str, result: Any, on_done: Callable | None, quiet: bool) -> None:
        if not quiet:
            self.log_line(6, f"{label}: done")
        if on_done is not None:
            on_done(result)

    def _txn_failed(self, label: str, exc: Exception, on_error: Callable | None) -> None:
        text = str(exc) if str(exc).lower().startswith(label.lower()) else f"{label}: {exc}"
        self.log_line(3, text)
        self.notify(text, severity="error", timeout=6, markup=False)
        if on_error is not None:
            on_error(exc)

    def _need_client(self) -> MavClient | None:
        if self.client is None:
            self.notify(self.link_error or self.offline_reason, severity="error", markup=False)
        return self.client

    # ------------------------------------------------------------------------------ actions
    def action_arm(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("arm", c.arm)

    def action_disarm(self) -> None:
        c = self._need_client()
        if c is None:
            return
        v = self.store.view(self.clock())
        if in_air(v):

            def confirmed(yes: bool | None) -> None:
                if yes:
                    self.run_txn("force disarm", lambda: c.disarm(force=True))

            self.push_screen(
                ConfirmScreen(
                    "The vehicle is IN THE AIR. Disarming stops the motors and it will "
                    "fall. Force disarm?",
                    "Force disarm",
                ),
                confirmed,
            )
            return

        def refused(exc: Exception) -> None:
            if "DENIED" in str(exc) or "TEMPORARILY_REJECTED" in str(exc):
                self.push_screen(
                    ConfirmScreen(
                        "The vehicle refused to disarm (it may think it is flying). Force disarm?",
                        "Force disarm",
                    ),
                    lambda yes: yes and self.run_txn("force disarm", lambda: c.disarm(force=True)),
                )

        self.run_txn("disarm", c.disarm, on_error=refused)

    def action_mode(self) -> None:
        v = self.store.view(self.clock())
        if v.autopilot is None:
            self.notify("no vehicle yet", severity="warning")
            return
        modes = selectable_modes(v.autopilot, v.mav_type or 0)
        if not modes:
            self.notify("this vehicle offers no known modes", severity="warning")
            return
        self.push_screen(ModeScreen(modes, v.mode), lambda m: m and self.action_set_mode_named(m))

    def action_set_mode_named(self, name: str) -> None:
        if (c := self._need_client()) is None:
            return
        v = self.store.view(self.clock())
        if name == "AUTO.MISSION" and v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            name = "AUTO"
        self.run_txn(f"mode {name}", lambda: c.set_mode(name))

    def action_takeoff(self) -> None:
        if (c := self._need_client()) is None:
            return

        def done(text: str | None) -> None:
            if text is not None:
                alt = float(text)
                self.run_txn(f"takeoff to {alt:g} m", lambda: c.takeoff(alt))

        self.push_screen(
            PromptScreen("Take off to altitude above home [m]", "5", check_takeoff_altitude), done
        )

    def action_land(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("land", c.land)

    def action_rtl(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("return to launch", c.rtl)

    def action_hold(self) -> None:
        if (c := self._need_client()) is not None:
            self.run_txn("hold", c.hold)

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
