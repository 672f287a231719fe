"""Failsafe monitor: GCS link loss, low battery, lost motor -> a mode to switch to, and a message.

Pure: the vehicle glue (``autopilot/navigation/vehicle_navigator.py``) feeds it numbers each
slow tick and acts on the :class:`FailsafeEvent` it returns (switch mode, STATUSTEXT). Offboard
setpoint loss is handled by the vehicle itself (``COM_OF_LOSS_T``/``COM_OBL_ACT``).

Parameters (PX4 names and meanings):

- ``NAV_DLL_ACT`` (0 disabled, 1 hold, 2 RTL, 3 land) after ``COM_DL_LOSS_T`` seconds without a
  HEARTBEAT from a ground station (MAV_TYPE_GCS). Only armed and in the air, and only after a
  ground station was heard at least once (PX4 does the same: a vehicle flown by a script
  alone has no link to lose).
- ``COM_LOW_BAT_ACT`` (0 warn only, 1 act): below ``BAT_LOW_THR`` of capacity RTL, below
  ``BAT_CRIT_THR`` land where it is.
- Lost motor: a rotor turning at less than half its commanded speed while commanded above
  ``MOTOR_CHECK_MIN_RAD_S`` for ``MOTOR_CONFIRM_S`` (the ESC telemetry of a dead motor). A
  tri-rotor cannot hover on two rotors: the best effort is to land at once; the controller keeps
  fighting the attitude on the remaining rotors and the vehicle reports the failure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from autopilot.core import FlightMode, Severity

MOTOR_CHECK_MIN_RAD_S = 150.0
MOTOR_CONFIRM_S = 0.3

#: NAV_DLL_ACT (PX4 values of the parameter) -> the mode to switch to
_DLL_ACTION = {1: FlightMode.AUTO_LOITER, 2: FlightMode.AUTO_RTL, 3: FlightMode.AUTO_LAND}


@dataclass(frozen=True)
class FailsafeInputs:
    """One sample of what the monitor watches.

    ``link_now_s`` and ``gcs_last_heard_s`` are on the link's clock (``-inf`` = never heard);
    ``now_s`` is simulated time. ``rotor_speed_rad_s``/``rotor_cmd_rad_s``: ESC telemetry and
    the commanded rotor speeds (3 each).
    """

    now_s: float
    armed: bool
    in_air: bool
    link_now_s: float
    gcs_last_heard_s: float
    battery_remaining: float
    rotor_speed_rad_s: Sequence[float]
    rotor_cmd_rad_s: Sequence[float]


@dataclass(frozen=True)
class FailsafeEvent:
    """What happened: ``kind`` ("gcs_link", "battery_low", ...), the mode to switch to (None =
    only tell), the STATUSTEXT severity and text."""

    kind: str
    mode: FlightMode | None
    severity: Severity
    text: str


class FailsafeMonitor:
    """Edge-triggered failsafes: each fires once per condition, re-arms when it clears."""

    def __init__(self, get_param: Callable[[str], float]) -> None:
        self._p = get_param
        self.active: set[str] = set()
        self._motor_low_since: list[float | None] = [None, None, None]
        self._battery_warned = False

    def reset(self) -> None:
        """Forget fired failsafes (the vehicle disarmed)."""
        self.active.clear()
        self._motor_low_since = [None, None, None]
        self._battery_warned = False

    def check(self, x: FailsafeInputs) -> list[FailsafeEvent]:
        events: list[FailsafeEvent] = []
        if not x.armed:
            if self.active:
                self.reset()
            return events
        events += self._gcs_link(x)
        events += self._battery(x)
        events += self._motors(x)
        return events

    # ------------------------------------------------------------------------------------------
    def _gcs_link(self, x: FailsafeInputs) -> list[FailsafeEvent]:
        action = int(self._p("NAV_DLL_ACT"))
        timeout = self._p("COM_DL_LOSS_T")
        heard = math.isfinite(x.gcs_last_heard_s)
        silent_s = x.link_now_s - x.gcs_last_heard_s if heard else 0.0
        lost = heard and silent_s > timeout
        if "gcs_link" in self.active:
            if not lost:
                self.active.discard("gcs_link")
                return [
                    FailsafeEvent("gcs_link_regained", None, Severity.INFO, "GCS link regained")
                ]
            return []
        if lost and action in _DLL_ACTION and x.in_air:
            self.active.add("gcs_link")
            mode = _DLL_ACTION[action]
            text = f"Failsafe: GCS link lost for {silent_s:.0f} s (COM_DL_LOSS_T), {mode.label}"
            return [FailsafeEvent("gcs_link", mode, Severity.CRITICAL, text)]
        return []

    def _battery(self, x: FailsafeInputs) -> list[FailsafeEvent]:
        rem = x.battery_remaining
        if not math.isfinite(rem):
            return []
        act = int(self._p("COM_LOW_BAT_ACT"))
        low, crit = self._p("BAT_LOW_THR"), self._p("BAT_CRIT_THR")
        pct = f"{rem * 100:.0f}%"
        if rem < crit and "battery_critical" not in self.active:
            self.active.update(("battery_critical", "battery_low"))
            mode = FlightMode.AUTO_LAND if act == 1 and x.in_air else None
            tail = ", landing" if mode else ""
            text = f"Failsafe: battery critical ({pct}, BAT_CRIT_THR){tail}"
            return [FailsafeEvent("battery_critical", mode, Severity.CRITICAL, text)]
        if rem < low and "battery_low" not in self.active:
            self.active.add("battery_low")
            mode = FlightMode.AUTO_RTL if act == 1 and x.in_air else None
            tail = ", returning to launch" if mode else ""
            text = f"Failsafe: battery low ({pct}, BAT_LOW_THR){tail}"
            return [FailsafeEvent("battery_low", mode, Severity.WARNING, text)]
        return []

    def _motors(self, x: FailsafeInputs) -> list[FailsafeEvent]:
        events = []
        for i in range(3):
            cmd, w = float(x.rotor_cmd_rad_s[i]), float(x.rotor_speed_rad_s[i])
            key = f"motor{i + 1}"
            failing = cmd > MOTOR_CHECK_MIN_RAD_S and w < 0.5 * cmd
            if not failing:
                self._motor_low_since[i] = None
                continue
            since = self._motor_low_since[i]
            if since is None:
                self._motor_low_since[i] = x.now_s
                continue
            if x.now_s - since >= MOTOR_CONFIRM_S and key not in self.active:
                self.active.add(key)
                mode = FlightMode.AUTO_LAND if x.in_air else None
                text = f"Failsafe: motor {i + 1} failure ({w:.0f} of {cmd:.0f} rad/s), " + (
                    "landing, best effort" if mode else "on the ground"
                )
                events.append(FailsafeEvent(key, mode, Severity.CRITICAL, text))
        return events
