"""Flight-mode names from HEARTBEAT and the DO_SET_MODE parameters that select them.

Two conventions exist and their numbers collide (CLIENTS.md):

- PX4 (``autopilot == MAV_AUTOPILOT_PX4``): ``custom_mode`` carries the main mode in byte 2 and
  the sub mode in byte 3; DO_SET_MODE takes p1 = base mode, p2 = main mode, p3 = sub mode.
- ArduPilot (every other autopilot): ``custom_mode`` is one number looked up in a table chosen
  by MAV_TYPE (pymavlink's ``mode_mapping_bynumber``); DO_SET_MODE takes p1 = base mode,
  p2 = the number.

Nothing here sends anything: these are pure lookups, so the link layer and the screens agree.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink import mavutil

from gcs_tui.mav import (
    MAV_AUTOPILOT_PX4,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
)

# PX4 main modes and AUTO sub modes (px4_custom_mode.h).
PX4_MAIN = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
}
PX4_AUTO_SUB = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    7: "RTGS",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
}
# POSCTL sub modes: 1 is Orbit (entered with MAV_CMD_DO_ORBIT, as QGC shows it: "Orbit").
PX4_POSCTL_SUB = {1: "ORBIT"}
# The modes a pilot selects, in menu order; AUTO sub modes are spelled AUTO.<SUB> as QGC shows.
PX4_SELECTABLE = (
    "MANUAL",
    "STABILIZED",
    "ACRO",
    "ALTCTL",
    "POSCTL",
    "OFFBOARD",
    "AUTO.TAKEOFF",
    "AUTO.LOITER",
    "AUTO.MISSION",
    "AUTO.RTL",
    "AUTO.LAND",
)


class ModeError(ValueError):
    """A mode name that this vehicle does not have."""


@dataclass(frozen=True)
class ModeRequest:
    """What DO_SET_MODE needs: p1 base mode flags, p2 and p3 (custom main and sub mode)."""

    base_mode: int
    custom_main: int
    custom_sub: int


def px4_decode(custom_mode: int) -> str:
    """PX4 mode name from a HEARTBEAT ``custom_mode`` (main mode byte 2, sub mode byte 3)."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    name = PX4_MAIN.get(main)
    if name is None:
        return f"MODE({main}.{sub})"
    if main == 4:
        return f"AUTO.{PX4_AUTO_SUB.get(sub, str(sub))}"
    if main == 3 and sub in PX4_POSCTL_SUB:
        return PX4_POSCTL_SUB[sub]
    return name


def px4_encode(name: str) -> tuple[int, int]:
    """(main, sub) for a PX4 mode name such as ``POSCTL`` or ``AUTO.LOITER``."""
    key = name.strip().upper()
    if key.startswith("AUTO."):
        sub_name = key[5:]
        for sub, label in PX4_AUTO_SUB.items():
            if label == sub_name:
                return 4, sub
        raise ModeError(f"unknown PX4 AUTO sub mode {name!r}")
    for main, label in PX4_MAIN.items():
        if label == key and main != 4:
            return main, 0
    raise ModeError(f"unknown PX4 mode {name!r}; known: {', '.join(PX4_SELECTABLE)}")


def decode_mode(autopilot: int, mav_type: int, base_mode: int, custom_mode: int) -> str:
    """The mode name a pilot reads, from the four HEARTBEAT fields that define it."""
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"BASE(0x{base_mode:02x})"
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_decode(custom_mode)
    table = mavutil.mode_mapping_bynumber(mav_type)
    if table and custom_mode in table:
        return str(table[custom_mode])
    return f"MODE({custom_mode})"


def selectable_modes(autopilot: int, mav_type: int) -> tuple[str, ...]:
    """Mode names offered in the mode menu for this vehicle (empty if none are known)."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return PX4_SELECTABLE
    table = mavutil.mode_mapping_bynumber(mav_type)
    if not table:
        return ()
    return tuple(str(v) for _, v in sorted(table.items()))


def encode_mode(autopilot: int, mav_type: int, name: str, armed: bool) -> ModeRequest:
    """DO_SET_MODE parameters for ``name``; keeps the armed flag as PX4 and MAVSDK expect."""
    base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    if autopilot == MAV_AUTOPILOT_PX4:
        main, sub = px4_encode(name)
        return ModeRequest(base, main, sub)
    table = mavutil.mode_mapping_byname(mav_type)
    key = name.strip().upper()
    if not table or key not in table:
        known = ", ".join(sorted(table)) if table else "none"
        raise ModeError(f"unknown mode {name!r} for this vehicle; known: {known}")
    return ModeRequest(base, int(table[key]), 0)
