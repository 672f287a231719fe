"""What every screen of the ground station is given: the explicit context object.

Screens receive a :class:`GcsContext` when they are built, instead of reaching into the app
(``self.app.*``) for the store, the link and the transaction runner. The context names exactly
what a screen may use; the app is one implementation of the :class:`TxnHost` behind it, and a
test can build screens around another.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from gcs_tui.mav import Severity
from gcs_tui.store import TelemetryStore, VehicleView

if TYPE_CHECKING:
    from gcs_tui.link import MavClient
    from gcs_tui.missions import MissionItem


class TxnHost(Protocol):
    """Runs blocking link transactions off the UI thread and reports them."""

    def run_txn(
        self,
        label: str,
        work: Callable[[], Any],
        on_done: Callable[[Any], Any] | None = None,
        quiet: bool = False,
        on_error: Callable[[Exception], Any] | None = None,
        report_errors: bool = True,
    ) -> None: ...

    def set_mode(self, name: str) -> None: ...

    def raise_debug_rate(self) -> None: ...

    def restore_debug_rate(self, wait: bool = True) -> None: ...


@dataclass
class GcsContext:
    store: TelemetryStore
    client: MavClient | None
    connection_label: str
    clock: Callable[[], float]
    t_ref: float
    host: TxnHost
    link_error: str = ""
    offline_reason: str = "no link"
    history: list[str] = field(default_factory=list)  # the command line's, newest last
    # The vehicle's plans as last downloaded or uploaded (mission_type -> items), shared by the
    # mission and map screens; dropped when the vehicle reboots.
    plans: dict[int, list[MissionItem]] = field(default_factory=dict)
    plans_epoch: int = 0

    def plan(self, mission_type: int = 0) -> list[MissionItem] | None:
        """The plan if it belongs to the vehicle as it is now (not to one before a restart)."""
        if self.plans_epoch != self.store.epochs[0]:
            self.plans.clear()
            self.plans_epoch = self.store.epochs[0]
        return self.plans.get(mission_type)

    def set_plan(self, mission_type: int, items: list[MissionItem]) -> None:
        self.plan(mission_type)  # drops plans of an earlier boot
        self.plans[mission_type] = list(items)

    def view(self) -> VehicleView:
        return self.store.view(self.clock())

    def log_line(self, severity: Severity | int, text: str) -> None:
        self.store.log(Severity(severity), text, self.clock(), source="gcs")

    def run_txn(
        self,
        label: str,
        work: Callable[[], Any],
        on_done: Callable[[Any], Any] | None = None,
        quiet: bool = False,
        on_error: Callable[[Exception], Any] | None = None,
        report_errors: bool = True,
    ) -> None:
        self.host.run_txn(label, work, on_done, quiet, on_error, report_errors)

    def set_mode(self, name: str) -> None:
        self.host.set_mode(name)
