"""What the per-protocol clients need of the link they run on, as a Protocol.

``CommandClient``, ``ParamClient``, ``MissionClient``, ``FtpClient``, the offboard and stick
streamers are given a :class:`Transport` (``gcs_tui.link.MavClient`` is the one the app
builds). The link builds the clients; the clients never name the link, so there is no import
cycle between them, not even a type-only one (tests/test_architecture.py), and a test can run a
client on another transport.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from gcs_tui.store import TelemetryStore


class Waiter(Protocol):
    """The replies of some message types from the vehicle, for one transaction."""

    def get(self, timeout_s: float, pred: Callable[[Any], bool] | None = None) -> Any | None: ...


class CheckedCommands(Protocol):
    """Sends a COMMAND_LONG and raises unless the vehicle accepts it."""

    def checked(
        self, command: int, params: tuple[float, ...], label: str = "", frame: int | None = None
    ) -> None: ...


class Transport(Protocol):
    """One MAVLink link to one vehicle, shared by every client of it (thread-safe sends)."""

    @property
    def store(self) -> TelemetryStore: ...

    @property
    def clock(self) -> Callable[[], float]: ...

    @property
    def commands(self) -> CheckedCommands: ...

    def send(self, method: str, *args: Any) -> None:
        """Call ``conn.mav.<method>(*args)`` (pymavlink's ``*_send``)."""

    def target(self) -> tuple[int, int]:
        """(system, component) of the vehicle; NoVehicleError without one."""
        ...

    def waiter(self, *types: str) -> Waiter:
        """Start collecting the replies of these message types (give it back with ``drop``)."""
        ...

    def drop(self, w: Any) -> None: ...

    def send_command_nowait(
        self, command: int, params: tuple[float, ...], sysid: int | None = None, compid: int = 1
    ) -> None: ...

    def send_attitude_target(
        self, roll: float, pitch: float, yaw: float, thrust: float
    ) -> None: ...
