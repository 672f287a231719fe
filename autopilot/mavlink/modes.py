"""PX4 custom-mode encoding of the core's :class:`~autopilot.core.FlightMode`.

Three clients read flight modes from the HEARTBEAT: MAVSDK (PX4 decoding for every non-ArduPilot
autopilot), pymavlink/MAVProxy (PX4 table when the autopilot is MAV_AUTOPILOT_PX4) and QGC's PX4
plugin. They all decode ``custom_mode`` the PX4 way: main mode in byte 2, sub mode in byte 3.
This module is the only place that knows those numbers.
"""

from __future__ import annotations

from enum import IntEnum

from autopilot.core import FLYABLE_MODES, FlightMode


class MainMode(IntEnum):
    """PX4 main modes (``px4_custom_mode.h``)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    """PX4 AUTO sub modes."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


#: PX4's (main, sub) for every mode.
PX4_CODE: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (MainMode.MANUAL, 0),
    FlightMode.STABILIZED: (MainMode.STABILIZED, 0),
    FlightMode.ALTCTL: (MainMode.ALTCTL, 0),
    FlightMode.POSCTL: (MainMode.POSCTL, 0),
    FlightMode.OFFBOARD: (MainMode.OFFBOARD, 0),
    FlightMode.ACRO: (MainMode.ACRO, 0),
    FlightMode.AUTO_READY: (MainMode.AUTO, AutoSubMode.READY),
    FlightMode.AUTO_TAKEOFF: (MainMode.AUTO, AutoSubMode.TAKEOFF),
    FlightMode.AUTO_LOITER: (MainMode.AUTO, AutoSubMode.LOITER),
    FlightMode.AUTO_MISSION: (MainMode.AUTO, AutoSubMode.MISSION),
    FlightMode.AUTO_RTL: (MainMode.AUTO, AutoSubMode.RTL),
    FlightMode.AUTO_LAND: (MainMode.AUTO, AutoSubMode.LAND),
    FlightMode.ORBIT: (MainMode.POSCTL, 1),  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT
}

#: Every mode the vehicle knows by name (whether or not it can enter it right now), in the
#: order AVAILABLE_MODES lists them.
ALL_MODES: tuple[FlightMode, ...] = FLYABLE_MODES

_BY_CODE = {code: m for m, code in PX4_CODE.items()}
#: ``custom_mode`` word of every mode (computed once: the HEARTBEAT reads it at 1 Hz and up).
_CUSTOM: dict[FlightMode, int] = {}


def encode_custom_mode(main: int, sub: int = 0) -> int:
    """PX4 ``custom_mode``: ``main << 16 | sub << 24``."""
    return ((int(main) & 0xFF) << 16) | ((int(sub) & 0xFF) << 24)


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """Inverse of :func:`encode_custom_mode`: returns ``(main, sub)``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def custom_mode(mode: FlightMode) -> int:
    """The HEARTBEAT ``custom_mode`` word of ``mode``."""
    return _CUSTOM[mode]


def px4_code(mode: FlightMode) -> tuple[int, int]:
    """PX4's ``(main, sub)`` of ``mode``."""
    return PX4_CODE[mode]


def mode_from_px4(main: int, sub: int = 0) -> FlightMode | None:
    """The mode for a PX4 (main, sub) pair, or None if there is no such mode.

    A non-AUTO main mode ignores ``sub`` (MAVSDK sends 0, others may send anything), except
    POSCTL's ORBIT sub mode (1); AUTO with sub 0 is not a mode.
    """
    if main == MainMode.POSCTL and sub == 1:
        return FlightMode.ORBIT  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT
    if main != MainMode.AUTO:
        sub = 0
    return _BY_CODE.get((int(main), int(sub)))


def mode_from_custom(custom_mode: int) -> FlightMode | None:
    """The mode for a HEARTBEAT ``custom_mode`` word."""
    return mode_from_px4(*decode_custom_mode(custom_mode))


_CUSTOM.update({m: encode_custom_mode(*code) for m, code in PX4_CODE.items()})
