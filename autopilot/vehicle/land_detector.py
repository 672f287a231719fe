"""Land detector: ON_GROUND / TAKEOFF / IN_AIR from the estimate and the thrust asked.

Pure: numbers in (time, estimated height and climb rate, armed, commanded thrust), a landed
state out. The vehicle feeds it at its slow rate (20 Hz) and acts on what it says (auto-disarm,
the "landed" message); the navigator adds LANDING while it descends to land.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.core import LandedState

LANDED_ALT_M = 0.25  # estimate below this height with little vertical speed = on the ground
LANDED_CLIMB_M_S = 0.3
LANDED_CONFIRM_S = 0.5
TAKEOFF_ALT_M = 1.0  # leaving the ground: in the air from this height
PUSHING_FRACTION = 0.9  # thrust above this share of hover weight: not landed, whatever the height


@dataclass(frozen=True)
class LandInputs:
    """One slow sample: ``height_m`` above home (up) and ``climb_m_s`` (up) from the estimate,
    ``thrust_cmd_n`` what the controller asked last, ``hover_thrust_n`` the vehicle's weight."""

    t_s: float
    height_m: float
    climb_m_s: float
    armed: bool
    thrust_cmd_n: float
    hover_thrust_n: float


class LandDetector:
    """Debounced landed state; ``ground_since_s`` is when the vehicle came to rest low (None
    while it is not), ``took_off`` whether it left the ground since arming."""

    def __init__(self) -> None:
        self.ground_since_s: float | None = 0.0
        self.took_off = False

    def step(self, state: LandedState, x: LandInputs) -> LandedState:
        """The landed state after this sample, from the state before it (which the navigator
        may have turned into LANDING)."""
        low = x.height_m < LANDED_ALT_M and abs(x.climb_m_s) < LANDED_CLIMB_M_S
        pushing = x.armed and x.thrust_cmd_n > PUSHING_FRACTION * x.hover_thrust_n
        if low and not pushing:
            if self.ground_since_s is None:
                self.ground_since_s = x.t_s
        else:
            self.ground_since_s = None
        new = state
        if self.ground_since_s is not None:
            # low and idle: on the ground once that has lasted LANDED_CONFIRM_S
            if state != LandedState.ON_GROUND and (
                x.t_s - self.ground_since_s >= LANDED_CONFIRM_S or not x.armed
            ):
                new = LandedState.ON_GROUND
        elif state == LandedState.ON_GROUND:
            new = LandedState.TAKEOFF  # thrust up (or lifted): leaving the ground
        elif state in (LandedState.TAKEOFF, LandedState.UNDEFINED) and x.height_m >= TAKEOFF_ALT_M:
            new = LandedState.IN_AIR
        if new in (LandedState.TAKEOFF, LandedState.IN_AIR):
            self.took_off = True
        return new

    def on_ground_for_s(self, t_s: float) -> float:
        """How long the vehicle has rested on the ground at ``t_s`` (0 if it is not resting)."""
        since = self.ground_since_s if self.ground_since_s is not None else t_s
        return t_s - since
