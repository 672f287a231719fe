"""Pure discrete-time control: F-Hybrid (RST + MIT + fuzzy), adaptive RST, allocation.

Numbers in, numbers out: nothing here does I/O or knows the clock. See docs/CONTROL.md.
"""

from autopilot.control.allocation import Allocation, Geometry, allocate
from autopilot.control.controllers import (
    ARSTController,
    Controller,
    FHybridController,
    make_controller,
)
from autopilot.control.design import CHANNELS, ChannelDesign, ControlDesign
from autopilot.control.flight import Actuation, FlightControl, Measurement, Setpoint
from autopilot.control.polynomials import DesignError

__all__ = [
    "CHANNELS",
    "ARSTController",
    "Actuation",
    "Allocation",
    "ChannelDesign",
    "ControlDesign",
    "Controller",
    "DesignError",
    "FHybridController",
    "FlightControl",
    "Geometry",
    "Measurement",
    "Setpoint",
    "allocate",
    "make_controller",
]
