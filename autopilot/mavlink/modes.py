"""PX4 custom-mode encoding and the MAVLink standard-modes table.

Three clients read flight modes from the HEARTBEAT: MAVSDK (PX4 decoding for every non-ArduPilot
autopilot), pymavlink/MAVProxy (PX4 table when the autopilot is MAV_AUTOPILOT_PX4) and QGC's PX4
plugin. They all decode ``custom_mode`` the PX4 way: main mode in byte 2, sub mode in byte 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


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


@dataclass(frozen=True, slots=True)
class FlightMode:
    """One flight mode: PX4 (main, sub) plus its user-facing name."""

    name: str
    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT ``custom_mode`` word: main in byte 2, sub in byte 3."""
        return encode_custom_mode(self.main, self.sub)

    @property
    def is_auto(self) -> bool:
        return self.main == MainMode.AUTO


MANUAL = FlightMode("MANUAL", MainMode.MANUAL)
STABILIZED = FlightMode("STABILIZED", MainMode.STABILIZED)
ALTCTL = FlightMode("ALTCTL", MainMode.ALTCTL)
POSCTL = FlightMode("POSCTL", MainMode.POSCTL)
OFFBOARD = FlightMode("OFFBOARD", MainMode.OFFBOARD)
ACRO = FlightMode("ACRO", MainMode.ACRO)
AUTO_READY = FlightMode("AUTO.READY", MainMode.AUTO, AutoSubMode.READY)
AUTO_TAKEOFF = FlightMode("AUTO.TAKEOFF", MainMode.AUTO, AutoSubMode.TAKEOFF)
AUTO_LOITER = FlightMode("AUTO.LOITER", MainMode.AUTO, AutoSubMode.LOITER)
AUTO_MISSION = FlightMode("AUTO.MISSION", MainMode.AUTO, AutoSubMode.MISSION)
AUTO_RTL = FlightMode("AUTO.RTL", MainMode.AUTO, AutoSubMode.RTL)
AUTO_LAND = FlightMode("AUTO.LAND", MainMode.AUTO, AutoSubMode.LAND)

#: Every mode the vehicle knows by name (whether or not it can enter it right now).
ALL_MODES: tuple[FlightMode, ...] = (
    MANUAL,
    STABILIZED,
    ALTCTL,
    POSCTL,
    OFFBOARD,
    AUTO_TAKEOFF,
    AUTO_LOITER,
    AUTO_MISSION,
    AUTO_RTL,
    AUTO_LAND,
)

_BY_NAME = {m.name: m for m in (*ALL_MODES, ACRO, AUTO_READY)}
_BY_CODE = {(m.main, m.sub): m for m in (*ALL_MODES, ACRO, AUTO_READY)}


def encode_custom_mode(main: int, sub: int = 0) -> int:
    """PX4 ``custom_mode``: ``main << 16 | sub << 24``."""
    return ((int(main) & 0xFF) << 16) | ((int(sub) & 0xFF) << 24)


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """Inverse of :func:`encode_custom_mode`: returns ``(main, sub)``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_by_name(name: str) -> FlightMode:
    """Look a mode up by its PX4 name (``"OFFBOARD"``, ``"AUTO.LOITER"``); KeyError if unknown."""
    return _BY_NAME[name.strip().upper()]


def mode_from_px4(main: int, sub: int = 0) -> FlightMode | None:
    """The mode for a PX4 (main, sub) pair, or None if there is no such mode.

    A non-AUTO main mode ignores ``sub`` (MAVSDK sends 0, others may send anything); AUTO with
    sub 0 is not a mode.
    """
    if main != MainMode.AUTO:
        sub = 0
    return _BY_CODE.get((int(main), int(sub)))


def mode_from_custom(custom_mode: int) -> FlightMode | None:
    """The mode for a HEARTBEAT ``custom_mode`` word."""
    return mode_from_px4(*decode_custom_mode(custom_mode))
