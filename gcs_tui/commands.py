"""MAVLink command numbers this ground station sends (pymavlink's), and readable names."""

from __future__ import annotations

from gcs_tui.mav import mavlink2

MAV_CMD_COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
MAV_CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
MAV_CMD_NAV_TAKEOFF = mavlink2.MAV_CMD_NAV_TAKEOFF
MAV_CMD_NAV_LAND = mavlink2.MAV_CMD_NAV_LAND
MAV_CMD_NAV_RETURN_TO_LAUNCH = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
MAV_CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
MAV_CMD_REQUEST_MESSAGE = mavlink2.MAV_CMD_REQUEST_MESSAGE
MAV_CMD_DO_REPOSITION = mavlink2.MAV_CMD_DO_REPOSITION
MAV_CMD_DO_PAUSE_CONTINUE = mavlink2.MAV_CMD_DO_PAUSE_CONTINUE
MAV_CMD_DO_CHANGE_SPEED = mavlink2.MAV_CMD_DO_CHANGE_SPEED
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN = mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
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
