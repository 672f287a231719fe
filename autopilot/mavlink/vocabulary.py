"""The core's enums as MAVLink numbers: MAV_RESULT, MAV_SEVERITY, MAV_LANDED_STATE.

The flight core (``autopilot/core.py``) has its own vocabulary and never sees a MAVLink
number; this table is where the edge translates, in both directions where a client can send one.
"""

from __future__ import annotations

from autopilot.core import LandedState, ResultCode, Severity
from autopilot.mavlink.codec import M

MAV_RESULT: dict[ResultCode, int] = {
    ResultCode.ACCEPTED: M.MAV_RESULT_ACCEPTED,
    ResultCode.TEMPORARILY_REJECTED: M.MAV_RESULT_TEMPORARILY_REJECTED,
    ResultCode.DENIED: M.MAV_RESULT_DENIED,
    ResultCode.UNSUPPORTED: M.MAV_RESULT_UNSUPPORTED,
    ResultCode.FAILED: M.MAV_RESULT_FAILED,
}

MAV_SEVERITY: dict[Severity, int] = {
    Severity.EMERGENCY: M.MAV_SEVERITY_EMERGENCY,
    Severity.ALERT: M.MAV_SEVERITY_ALERT,
    Severity.CRITICAL: M.MAV_SEVERITY_CRITICAL,
    Severity.ERROR: M.MAV_SEVERITY_ERROR,
    Severity.WARNING: M.MAV_SEVERITY_WARNING,
    Severity.NOTICE: M.MAV_SEVERITY_NOTICE,
    Severity.INFO: M.MAV_SEVERITY_INFO,
    Severity.DEBUG: M.MAV_SEVERITY_DEBUG,
}
SEVERITY_OF: dict[int, Severity] = {v: k for k, v in MAV_SEVERITY.items()}

MAV_LANDED_STATE: dict[LandedState, int] = {
    LandedState.UNDEFINED: M.MAV_LANDED_STATE_UNDEFINED,
    LandedState.ON_GROUND: M.MAV_LANDED_STATE_ON_GROUND,
    LandedState.IN_AIR: M.MAV_LANDED_STATE_IN_AIR,
    LandedState.TAKEOFF: M.MAV_LANDED_STATE_TAKEOFF,
    LandedState.LANDING: M.MAV_LANDED_STATE_LANDING,
}
