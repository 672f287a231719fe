"""MAVLink command numbers this ground station sends, and readable names for COMMAND_ACK."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
FORCE_DISARM_MAGIC = 21196.0  # PX4's "force" value for param2 of COMPONENT_ARM_DISARM

_SHORT = {
    MAV_CMD_COMPONENT_ARM_DISARM: "ARM/DISARM",
    MAV_CMD_DO_SET_MODE: "SET MODE",
    MAV_CMD_NAV_TAKEOFF: "TAKEOFF",
    MAV_CMD_NAV_LAND: "LAND",
    MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
}


def command_name(command: int) -> str:
    """A short readable name for a MAV_CMD number (the enum name without MAV_CMD_)."""
    if command in _SHORT:
        return _SHORT[command]
    entry = mavlink2.enums.get("MAV_CMD", {}).get(command)
    if entry is not None:
        return entry.name.removeprefix("MAV_CMD_")
    return f"COMMAND {command}"
