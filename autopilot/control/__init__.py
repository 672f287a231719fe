"""Pure discrete-time control: F-Hybrid (RST + MIT + fuzzy), adaptive RST, allocation.

Numbers in, numbers out: nothing here does I/O or knows the clock. See docs/CONTROL.md.

The public names are imported lazily (PEP 562), so ``python -m autopilot.control.fuzzy``
runs the module once, not twice.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_WHERE = {
    "Allocation": "allocation",
    "Geometry": "allocation",
    "allocate": "allocation",
    "ARSTController": "controllers",
    "Controller": "controllers",
    "CONTROLLER_NAMES": "controllers",
    "PIDController": "pid",
    "RSTController": "controllers",
    "FHybridController": "controllers",
    "make_controller": "controllers",
    "CHANNELS": "design",
    "ChannelDesign": "design",
    "ControlDesign": "design",
    "Actuation": "flight",
    "FlightControl": "flight",
    "Measurement": "flight",
    "Setpoint": "flight",
    "DesignError": "polynomials",
}

__all__ = [
    "CHANNELS",
    "CONTROLLER_NAMES",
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
    "PIDController",
    "RSTController",
    "Setpoint",
    "allocate",
    "make_controller",
]

if TYPE_CHECKING:
    from autopilot.control.allocation import Allocation, Geometry, allocate
    from autopilot.control.controllers import (
        CONTROLLER_NAMES,
        ARSTController,
        Controller,
        FHybridController,
        RSTController,
        make_controller,
    )
    from autopilot.control.design import CHANNELS, ChannelDesign, ControlDesign
    from autopilot.control.flight import Actuation, FlightControl, Measurement, Setpoint
    from autopilot.control.pid import PIDController
    from autopilot.control.polynomials import DesignError


def __getattr__(name: str) -> Any:
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'autopilot.control' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"autopilot.control.{module}"), name)
    globals()[name] = value
    return value
