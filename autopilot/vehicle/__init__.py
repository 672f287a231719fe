"""The vehicle: flight modes, arming, prearm checks, landed state, loss of control, and one
control sample per tick.

- ``vehicle``: :class:`~autopilot.vehicle.vehicle.Vehicle`, the state machine around them;
- ``setpoints``: the pilot's setpoints (MANUAL, STABILIZED, ALTCTL, OFFBOARD), pure;
- ``land_detector``, ``loss_of_control``, ``prearm``: pure monitors, numbers in, a verdict out.
"""

from autopilot.vehicle.setpoints import ManualInput, OffboardTarget
from autopilot.vehicle.vehicle import Vehicle

__all__ = ["ManualInput", "OffboardTarget", "Vehicle"]
