"""The seam between the vehicle and its navigator (AUTO modes and POSCTL): one way each.

The navigator reads the vehicle only as a frozen :class:`VehicleStatus` (built by
``Vehicle.nav_status()`` when it calls the navigator) and never writes it: everything it wants
of the vehicle comes back in a :class:`NavOutput`, which the vehicle applies
(``Vehicle.apply_nav``). The vehicle is the one owner of its mode, landed state and failsafe.

The vehicle knows the navigator only through :class:`NavigatorSeam`; the implementation is
``autopilot.navigation.vehicle_navigator.VehicleNavigator``. Without one, AUTO modes and
POSCTL are refused with UNSUPPORTED.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from autopilot.control import Setpoint
from autopilot.control.guidance import NavState
from autopilot.core import FlightMode, LandedState, Severity
from autopilot.navigation.navigator import Sticks


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """What the navigator may know of the vehicle, at one instant (simulated seconds)."""

    time_s: float
    ts_s: float  # the control period
    mode: FlightMode
    armed: bool
    landed_state: LandedState
    position_valid: bool
    state: NavState  # the estimate: position, velocity (NED, from home), Euler angles
    sticks: Sticks | None  # the pilot's last MANUAL_CONTROL, in POSCTL's terms
    sticks_time_s: float  # when it came (simulated seconds)
    battery_remaining: float  # 0..1
    rotor_speed_rad_s: tuple[float, ...]  # ESC telemetry
    rotor_cmd_rad_s: tuple[float, ...]  # what the controller commanded last


@dataclass(frozen=True, slots=True)
class ModeRequest:
    """Tell the user ``notice`` (severity, text); switch to ``mode`` unless already in it, and
    if the vehicle refuses, to ``fallback``; report ``failsafe`` (its name) as active, until
    disarm or until the user picks a mode. Each part optional, applied in that order."""

    mode: FlightMode | None = None
    fallback: FlightMode | None = None
    failsafe: str | None = None
    notice: tuple[Severity, str] | None = None


@dataclass(frozen=True, slots=True)
class NavOutput:
    """What the navigator asks of the vehicle after a step, in order: the landed state's
    LANDING (``landing``: True while descending to land, False when not, None when the
    navigator has no say), then the mode requests one after the other."""

    landing: bool | None = None
    requests: tuple[ModeRequest, ...] = ()


NOTHING = NavOutput()


class NavigatorSeam(Protocol):
    def handles(self, mode: FlightMode) -> bool: ...
    def can_enter(self, mode: FlightMode, status: VehicleStatus) -> str | None: ...
    def enter(self, mode: FlightMode, status: VehicleStatus) -> NavOutput: ...
    def setpoint(self, status: VehicleStatus) -> Setpoint: ...
    def tick(self, status: VehicleStatus) -> NavOutput: ...
