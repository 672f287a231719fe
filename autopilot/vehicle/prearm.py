"""Prearm checks: the reasons the vehicle may not arm now (pure)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.core import FlightMode

if TYPE_CHECKING:
    from autopilot.vehicle.params import VehicleParams


@dataclass(frozen=True)
class PrearmInputs:
    """What the checks look at: the controller (None = no design, ``design_error`` says why),
    the estimate, the battery, the mode to arm in and whether OFFBOARD setpoints are fresh."""

    controller_ready: bool
    design_error: str
    estimator_aligned: bool
    roll_rad: float
    pitch_rad: float
    battery_remaining: float
    mode: FlightMode
    position_valid: bool
    offboard_fresh: bool


def prearm_failures(x: PrearmInputs, s: VehicleParams) -> list[str]:
    """Reasons the vehicle may not arm (empty = ready); ``s`` are the parameters."""
    why: list[str] = []
    if not x.controller_ready:
        why.append(f"controller unavailable: {x.design_error or 'not designed'}")
    if not x.estimator_aligned:
        why.append("attitude estimate not ready")
    if max(abs(x.roll_rad), abs(x.pitch_rad)) > math.radians(s.arm_tilt_max_deg):
        why.append(f"tilt above COM_ARM_TILT {s.arm_tilt_max_deg:g} deg")
    if x.battery_remaining < s.battery_arm_min:
        why.append(f"battery {x.battery_remaining * 100:.0f}% below BAT_ARM_MIN")
    needs_pos = x.mode.navigated
    if needs_pos and not x.position_valid:
        why.append(f"{x.mode.label} needs a GPS position")
    if x.mode == FlightMode.OFFBOARD and not x.offboard_fresh:
        why.append("no offboard setpoints")
    return why
