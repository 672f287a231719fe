"""The seam between the vehicle and its navigator (AUTO modes and POSCTL).

The vehicle knows the navigator only through :class:`NavigatorSeam`; the implementation is
``autopilot.navigation.vehicle_navigator.VehicleNavigator``. Without one, AUTO modes and
POSCTL are refused with UNSUPPORTED.
"""

from __future__ import annotations

from typing import Any, Protocol

from autopilot.control import Setpoint
from autopilot.core import FlightMode

Vehicle = Any  # the vehicle as the navigator reads it (autopilot.vehicle.vehicle.Vehicle)


class NavigatorSeam(Protocol):
    def handles(self, mode: FlightMode) -> bool: ...
    def can_enter(self, mode: FlightMode, vehicle: Vehicle) -> str | None: ...
    def enter(self, mode: FlightMode, vehicle: Vehicle) -> None: ...
    def setpoint(self, vehicle: Vehicle) -> Setpoint: ...
    def tick(self, vehicle: Vehicle) -> None: ...
