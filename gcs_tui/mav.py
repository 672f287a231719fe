"""The MAVLink vocabulary of the ground station, taken from pymavlink (never hand-copied).

``mavlink2`` is pymavlink's ``all`` dialect: common + ArduPilot + development (AVAILABLE_MODES,
the standard-modes protocol), so one parser reads PX4, ArduPilot and trirotor-sitl alike.
The enums here are thin :class:`enum.IntEnum` views of pymavlink's numbers, so the code reads
``Severity.WARNING`` and ``MavResult.DENIED`` instead of bare integers.
"""

from __future__ import annotations

import struct
from enum import IntEnum
from typing import ClassVar

from pymavlink.dialects.v20 import all as mavlink2

DIALECT = "all"


def _enum(name: str, prefix: str, skip_end: bool = True) -> dict[str, int]:
    out = {}
    for value, entry in mavlink2.enums[name].items():
        if skip_end and entry.name.endswith("_ENUM_END"):
            continue
        out[entry.name.removeprefix(prefix)] = value
    return out


Severity = IntEnum("Severity", _enum("MAV_SEVERITY", "MAV_SEVERITY_"))  # type: ignore[misc]
Severity.__doc__ = "MAV_SEVERITY: 0 EMERGENCY .. 7 DEBUG (STATUSTEXT and this program's log)."
MavResult = IntEnum("MavResult", _enum("MAV_RESULT", "MAV_RESULT_"))  # type: ignore[misc]
MavResult.__doc__ = "MAV_RESULT of a COMMAND_ACK."
MissionResult = IntEnum("MissionResult", _enum("MAV_MISSION_RESULT", "MAV_MISSION_"))  # type: ignore[misc]
MissionResult.__doc__ = "MAV_MISSION_RESULT of a MISSION_ACK."


# MAV_RESULT_CANCELLED (6, common.xml) is missing from the pymavlink release this project pins.
_RESULT_EXTRA = {6: "CANCELLED"}


def result_name(result: int) -> str:
    """'DENIED' for MAV_RESULT 2, or the number for an unknown one."""
    try:
        return MavResult(result).name
    except ValueError:
        return _RESULT_EXTRA.get(int(result), str(result))


def mission_result_name(result: int) -> str:
    try:
        return MissionResult(result).name
    except ValueError:
        return str(result)


def severity_name(severity: int) -> str:
    """A short tag: EMERG, ALERT, CRIT, ERROR, WARN, NOTICE, INFO, DEBUG."""
    sev = max(0, min(7, int(severity)))
    return ("EMERG", "ALERT", "CRIT", "ERROR", "WARN", "NOTICE", "INFO", "DEBUG")[sev]


def msg_id(name: str) -> int | None:
    """The message id of ``name`` ('DEBUG_VECT' -> 250), None if the dialect lacks it."""
    return getattr(mavlink2, f"MAVLINK_MSG_ID_{name.upper()}", None)


def msg_names() -> list[str]:
    """Every message name of the dialect (for the command line's completion)."""
    return sorted(
        k.removeprefix("MAVLINK_MSG_ID_") for k in vars(mavlink2) if k.startswith("MAVLINK_MSG_ID_")
    )


def cmd_number(name: str) -> int | None:
    """The MAV_CMD number of 'NAV_TAKEOFF' / 'MAV_CMD_NAV_TAKEOFF' / '22', else None."""
    text = name.strip().upper()
    if text.isdigit():
        return int(text)
    return getattr(mavlink2, text if text.startswith("MAV_CMD_") else f"MAV_CMD_{text}", None)


def cmd_names() -> list[str]:
    return sorted(
        e.name.removeprefix("MAV_CMD_")
        for e in mavlink2.enums["MAV_CMD"].values()
        if not e.name.endswith("ENUM_END")
    )


MAV_COMP_ID_AUTOPILOT1 = mavlink2.MAV_COMP_ID_AUTOPILOT1
MAV_TYPE_GCS = mavlink2.MAV_TYPE_GCS
MAV_AUTOPILOT_INVALID = mavlink2.MAV_AUTOPILOT_INVALID
MAV_AUTOPILOT_PX4 = mavlink2.MAV_AUTOPILOT_PX4
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_STATE_ACTIVE = mavlink2.MAV_STATE_ACTIVE
MAV_MODE_FLAG_SAFETY_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_SYS_STATUS_PREARM_CHECK = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
MAV_MISSION_TYPE_MISSION = mavlink2.MAV_MISSION_TYPE_MISSION
MAV_MISSION_TYPE_FENCE = mavlink2.MAV_MISSION_TYPE_FENCE
MAV_MISSION_TYPE_RALLY = mavlink2.MAV_MISSION_TYPE_RALLY
MAV_MISSION_ACCEPTED = mavlink2.MAV_MISSION_ACCEPTED
MAV_PARAM_TYPE_REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
MAV_MODE_PROPERTY_NOT_USER_SELECTABLE = mavlink2.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
MAV_LANDED_STATE_IN_AIR = mavlink2.MAV_LANDED_STATE_IN_AIR
MAV_LANDED_STATE_TAKEOFF = mavlink2.MAV_LANDED_STATE_TAKEOFF
MAV_LANDED_STATE_LANDING = mavlink2.MAV_LANDED_STATE_LANDING


class MAVLink_component_metadata_message(mavlink2.MAVLink_message):
    """COMPONENT_METADATA (397, common.xml): the MAVLink FTP URI and CRC32 of a component's
    general metadata file. The pymavlink release this project pins lacks it, so it is defined
    here with the common.xml layout and registered with the parser."""

    id = 397
    msgname = "COMPONENT_METADATA"
    fieldnames = ("time_boot_ms", "file_crc", "uri")
    ordered_fieldnames = ("time_boot_ms", "file_crc", "uri")
    fieldtypes = ("uint32_t", "uint32_t", "char")
    fielddisplays_by_name: ClassVar[dict[str, str]] = {}
    fieldenums_by_name: ClassVar[dict[str, str]] = {}
    fieldunits_by_name: ClassVar[dict[str, str]] = {"time_boot_ms": "ms"}
    native_format = b"<IIc"
    orders = (0, 1, 2)
    lengths = (1, 1, 1)
    array_lengths = (0, 0, 100)
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes | str) -> None:
        mavlink2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.time_boot_ms = time_boot_ms
        self.file_crc = file_crc
        raw = uri.encode("ascii") if isinstance(uri, str) else bytes(uri)
        self._uri_raw = raw
        self.uri = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.time_boot_ms, self.file_crc, self._uri_raw)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


MSG_ID_COMPONENT_METADATA = MAVLink_component_metadata_message.id
mavlink2.mavlink_map.setdefault(MSG_ID_COMPONENT_METADATA, MAVLink_component_metadata_message)
