"""The MAVLink standard-modes protocol: AVAILABLE_MODES, CURRENT_MODE, DO_SET_STANDARD_MODE.

https://mavlink.io/en/services/standard_modes.html, as PX4 (v1.15+) implements it and current
QGroundControl (``src/Vehicle/StandardModes.cc``) reads it: QGC sends
``REQUEST_MESSAGE(AVAILABLE_MODES, param2 = 0)`` ("all modes") and collects messages until
``mode_index == number_modes``; a client may also ask one mode at a time (param2 = 1..N).
Indices are 1-based. ``custom_mode`` is the PX4 encoding the HEARTBEAT carries, so a client that
knows nothing about PX4 can still name and set every mode.

CURRENT_MODE is sent on every mode change and once a second.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from autopilot.core import FlightMode, Outcome
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, DENIED, UNSUPPORTED, Result
from autopilot.mavlink.modes import ALL_MODES, custom_mode
from autopilot.mavlink.vocabulary import MAV_RESULT

REQUEST_MESSAGE = M.MAV_CMD_REQUEST_MESSAGE
DO_SET_STANDARD_MODE = 262  # MAV_CMD_DO_SET_STANDARD_MODE (development.xml)
AVAILABLE_MODES_ID = M.MAVLINK_MSG_ID_AVAILABLE_MODES
CURRENT_MODE_ID = M.MAVLINK_MSG_ID_CURRENT_MODE
AVAILABLE_MODES_MONITOR_ID = 437

#: PX4's mapping of its modes to MAV_STANDARD_MODE (modes without one are NON_STANDARD = 0).
STANDARD_MODE_OF: dict[FlightMode, int] = {
    FlightMode.POSCTL: M.MAV_STANDARD_MODE_POSITION_HOLD,
    FlightMode.ALTCTL: M.MAV_STANDARD_MODE_ALTITUDE_HOLD,
    FlightMode.AUTO_RTL: M.MAV_STANDARD_MODE_SAFE_RECOVERY,
    FlightMode.AUTO_MISSION: M.MAV_STANDARD_MODE_MISSION,
    FlightMode.AUTO_LAND: M.MAV_STANDARD_MODE_LAND,
    FlightMode.AUTO_TAKEOFF: M.MAV_STANDARD_MODE_TAKEOFF,
    FlightMode.ORBIT: M.MAV_STANDARD_MODE_ORBIT,
}

#: The names PX4 gives its modes in AVAILABLE_MODES (QGC shows these for non-standard modes).
DISPLAY_NAME: dict[FlightMode, str] = {
    FlightMode.MANUAL: "Manual",
    FlightMode.STABILIZED: "Stabilized",
    FlightMode.ALTCTL: "Altitude",
    FlightMode.POSCTL: "Position",
    FlightMode.OFFBOARD: "Offboard",
    FlightMode.AUTO_TAKEOFF: "Takeoff",
    FlightMode.AUTO_LOITER: "Hold",
    FlightMode.AUTO_MISSION: "Mission",
    FlightMode.AUTO_RTL: "Return",
    FlightMode.AUTO_LAND: "Land",
    FlightMode.ORBIT: "Orbit",
}

#: Modes a user cannot select directly (entered by a command or by the vehicle itself).
NOT_USER_SELECTABLE: frozenset[FlightMode] = frozenset({FlightMode.AUTO_TAKEOFF, FlightMode.ORBIT})
ADVANCED: frozenset[FlightMode] = frozenset({FlightMode.OFFBOARD})


def available_modes(modes: tuple[FlightMode, ...] = ALL_MODES) -> list[Any]:
    """One AVAILABLE_MODES message per mode, indices 1..N."""
    out = []
    n = len(modes)
    for i, mode in enumerate(modes, start=1):
        props = 0
        if mode in NOT_USER_SELECTABLE:
            props |= M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
        if mode in ADVANCED:
            props |= M.MAV_MODE_PROPERTY_ADVANCED
        out.append(
            M.MAVLink_available_modes_message(
                n,
                i,
                STANDARD_MODE_OF.get(mode, M.MAV_STANDARD_MODE_NON_STANDARD),
                custom_mode(mode),
                props,
                DISPLAY_NAME.get(mode, mode.label).encode("ascii"),
            )
        )
    return out


def current_mode(mode: FlightMode, intended: FlightMode | None = None) -> Any:
    """CURRENT_MODE for ``mode`` (``intended`` = the mode the user asked for, if different)."""
    intended = intended or mode
    return M.MAVLink_current_mode_message(
        STANDARD_MODE_OF.get(mode, M.MAV_STANDARD_MODE_NON_STANDARD),
        custom_mode(mode),
        custom_mode(intended),
    )


def mode_for_standard(standard_mode: int) -> FlightMode | None:
    """Our mode for a MAV_STANDARD_MODE, or None if we have none."""
    for mode, std in STANDARD_MODE_OF.items():
        if std == standard_mode:
            return mode
    return None


class StandardModesService:
    """Answers REQUEST_MESSAGE(AVAILABLE_MODES / CURRENT_MODE), DO_SET_STANDARD_MODE, and
    streams CURRENT_MODE.

    Hooks into the command service without replacing the runtime's REQUEST_MESSAGE handler: it
    answers the two standard-modes message ids and hands every other request to the handler
    that was registered before. ``get_mode()`` returns the vehicle's current FlightMode;
    ``set_mode(mode)`` returns a MAV_RESULT (and the text to show), as ``Vehicle.set_mode``.
    The messages a request asks for follow its COMMAND_ACK at once (``Result.followups``).
    """

    def __init__(
        self,
        router: Any,
        commands: Any,
        get_mode: Callable[[], FlightMode],
        set_mode: Callable[[FlightMode], Outcome],
        interval_s: float = 1.0,
    ) -> None:
        self.router = router
        self.get_mode = get_mode
        self.set_mode = set_mode
        self.interval_s = interval_s
        self._last_sent: tuple[int, float] | None = None
        self._previous_request = commands.handlers.get(REQUEST_MESSAGE)
        commands.register(REQUEST_MESSAGE, self._on_request_message)
        commands.register(DO_SET_STANDARD_MODE, self._on_set_standard_mode)

    def _on_request_message(self, cmd: Any, peer: Any):
        msg_id = cmd.p(1)
        if msg_id == AVAILABLE_MODES_ID:
            modes = available_modes()
            index = cmd.p(2)
            if not math.isfinite(index) or index == 0:
                chosen = tuple(modes)
            elif float(index).is_integer() and 1 <= index <= len(modes):
                chosen = (modes[int(index) - 1],)
            else:
                return Result(
                    DENIED, text=f"AVAILABLE_MODES index {index:g} out of 1..{len(modes)}"
                )
            return Result(ACCEPTED, result_param2=AVAILABLE_MODES_ID, followups=chosen)
        if msg_id == CURRENT_MODE_ID:
            msg = current_mode(self.get_mode())
            return Result(ACCEPTED, result_param2=CURRENT_MODE_ID, followups=(msg,))
        if self._previous_request is not None:
            return self._previous_request(cmd, peer)
        return Result(UNSUPPORTED)

    def _on_set_standard_mode(self, cmd: Any, peer: Any):
        std = cmd.p(1)
        mode = mode_for_standard(int(std)) if math.isfinite(std) and std.is_integer() else None
        if mode is None:
            return Result(DENIED, text=f"standard mode {std:g} not available")
        res = self.set_mode(mode)
        return Result(MAV_RESULT[res.code], text=res.text)

    def handle(self, msg: Any, peer: Any) -> bool:
        return False  # no messages of its own: requests arrive as commands

    def tick(self, now_s: float) -> None:
        mode = self.get_mode()
        last = self._last_sent
        code = custom_mode(mode)
        if last is None or last[0] != code or now_s - last[1] >= self.interval_s:
            self._last_sent = (code, now_s)
            self.router.send(current_mode(mode))
