"""Mission items, their validation, and the mission store shared by protocol and navigator.

Pure code (no pymavlink, no clock): the MAVLink mission service
(``autopilot/mavlink/mission.py``) fills the store after a completed upload, the navigator
(``autopilot/navigation/navigator.py``) runs it.
The numbers below are the MAVLink enum values (MAV_CMD, MAV_FRAME, MAV_MISSION_RESULT,
MISSION_STATE); they are spelled out here so the vehicle side needs no pymavlink import.

Coordinates follow MISSION_ITEM_INT: ``x`` = latitude x 1e7 (int), ``y`` = longitude x 1e7
(int), ``z`` = altitude in metres (AMSL for the GLOBAL frames, above home for the RELATIVE_ALT
frames). ``x == y == 0`` on a takeoff or land item means "where the vehicle is".
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

# MAV_CMD values we execute.
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_DELAY = 93
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_LAND_START = 189  # marks where the landing sequence starts (DO_LAND_START command jumps there)

SUPPORTED_COMMANDS: frozenset[int] = frozenset(
    {
        NAV_WAYPOINT,
        NAV_LOITER_UNLIM,
        NAV_LOITER_TIME,
        NAV_RETURN_TO_LAUNCH,
        NAV_LAND,
        NAV_TAKEOFF,
        NAV_DELAY,
        DO_JUMP,
        DO_CHANGE_SPEED,
        DO_LAND_START,
    }
)
#: Items that carry a position (x, y, z are lat, lon, alt).
POSITIONAL_COMMANDS: frozenset[int] = frozenset(
    {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF}
)

# MAV_FRAME values.
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
#: Frames whose altitude is AMSL (the others here are relative to home).
AMSL_FRAMES: frozenset[int] = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
POSITION_FRAMES: frozenset[int] = frozenset(
    {FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT}
)
#: Non-positional items (DO_*, NAV_DELAY, RTL) ignore x/y/z; clients send them in MISSION or in
#: the frame of the surrounding waypoints, both are fine.
NON_POSITION_FRAMES: frozenset[int] = POSITION_FRAMES | {FRAME_MISSION}

# MAV_MISSION_RESULT values.
MISSION_ACCEPTED = 0
MISSION_ERROR = 1
MISSION_UNSUPPORTED_FRAME = 2
MISSION_UNSUPPORTED = 3
MISSION_NO_SPACE = 4
MISSION_INVALID = 5
MISSION_INVALID_PARAM1 = 6
MISSION_INVALID_PARAM2 = 7
MISSION_INVALID_PARAM3 = 8
MISSION_INVALID_PARAM4 = 9
MISSION_INVALID_PARAM5_X = 10
MISSION_INVALID_PARAM6_Y = 11
MISSION_INVALID_PARAM7 = 12
MISSION_INVALID_SEQUENCE = 13
MISSION_DENIED = 14
MISSION_OPERATION_CANCELLED = 15

# MISSION_STATE values (MISSION_CURRENT.mission_state).
STATE_NO_MISSION = 1
STATE_NOT_STARTED = 2
STATE_ACTIVE = 3
STATE_PAUSED = 4
STATE_COMPLETE = 5

#: Upper bound on a stored mission; MISSION_COUNT above it is refused with NO_SPACE.
MAX_ITEMS = 1000


@dataclass(frozen=True)
class MissionItem:
    """One mission item in MISSION_ITEM_INT form (see the module docstring for units)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    @property
    def has_position(self) -> bool:
        """False for takeoff/land items that mean "here" (lat = lon = 0)."""
        return not (self.x == 0 and self.y == 0)


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _given(v: float) -> bool:
    """MAVLink sends unused params as NaN (MAVSDK) or 0; NaN means "not given"."""
    return not (isinstance(v, float) and math.isnan(v))


def validate_item(item: MissionItem, count: int) -> int:
    """Check one item of a mission of ``count`` items; return a MAV_MISSION_RESULT.

    MISSION_ACCEPTED when the navigator can execute it exactly as written; otherwise the
    specific refusal (unsupported command or frame, or the offending parameter).
    """
    if item.command not in SUPPORTED_COMMANDS:
        return MISSION_UNSUPPORTED
    positional = item.command in POSITIONAL_COMMANDS
    frames = POSITION_FRAMES if positional else NON_POSITION_FRAMES
    if item.command == DO_LAND_START:
        # A marker: QGC sends it in a global frame with (or without) a position, MAVProxy's
        # `wp add_dls` in MISSION. Its position is not flown.
        frames = POSITION_FRAMES | NON_POSITION_FRAMES
    if item.frame not in frames:
        return MISSION_UNSUPPORTED_FRAME
    for v in (item.param1, item.param2, item.param3, item.param4, item.z):
        if isinstance(v, float) and math.isinf(v):
            return MISSION_INVALID
    if positional:
        if not -900_000_000 <= item.x <= 900_000_000:
            return MISSION_INVALID_PARAM5_X
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return MISSION_INVALID_PARAM6_Y
        if not _finite(item.z) or not -1000.0 <= item.z <= 10_000.0:
            return MISSION_INVALID_PARAM7
        if item.x == 0 and item.y == 0 and item.command not in (NAV_TAKEOFF, NAV_LAND):
            # Null Island is never a real waypoint; a GCS that sends it forgot the position.
            return MISSION_INVALID_PARAM5_X
    cmd = item.command
    if cmd == NAV_WAYPOINT:
        if _given(item.param1) and not (_finite(item.param1) and 0.0 <= item.param1 <= 3600.0):
            return MISSION_INVALID_PARAM1  # hold time, s
        if _given(item.param2) and not (_finite(item.param2) and 0.0 <= item.param2 <= 1000.0):
            return MISSION_INVALID_PARAM2  # acceptance radius, m
    elif cmd == NAV_LOITER_TIME:
        if not (_finite(item.param1) and 0.0 <= item.param1 <= 86_400.0):
            return MISSION_INVALID_PARAM1  # loiter time, s
    elif cmd == NAV_DELAY:
        # param1 >= 0 is a delay in seconds; -1 with hour/min/sec (time of day) is not built.
        if not (_finite(item.param1) and 0.0 <= item.param1 <= 86_400.0):
            return MISSION_INVALID_PARAM1
    elif cmd == DO_JUMP:
        target = item.param1
        if not (_finite(target) and float(target).is_integer() and 0 <= target < count):
            return MISSION_INVALID_PARAM1
        if int(target) == item.seq:
            return MISSION_INVALID_PARAM1  # a jump onto itself never progresses
        if not (_finite(item.param2) and float(item.param2).is_integer() and item.param2 >= -1):
            return MISSION_INVALID_PARAM2  # repeat count, -1 = forever
    elif cmd == DO_CHANGE_SPEED:
        speed = item.param2
        if not (_finite(speed) and (speed == -1.0 or 0.0 < speed <= 100.0)):
            return MISSION_INVALID_PARAM2  # m/s, -1 = no change
    elif cmd == NAV_TAKEOFF:
        if not _finite(item.z):
            return MISSION_INVALID_PARAM7
    return MISSION_ACCEPTED


def land_start_index(items) -> int | None:
    """The first DO_LAND_START of a mission (where its landing sequence starts), or None."""
    for it in items:
        if it.command == DO_LAND_START:
            return it.seq
    return None


def validate_mission(items: list[MissionItem]) -> tuple[int, int]:
    """Validate a whole mission; return (MAV_MISSION_RESULT, offending seq or -1)."""
    for i, item in enumerate(items):
        if item.seq != i:
            return MISSION_INVALID_SEQUENCE, i
        r = validate_item(item, len(items))
        if r != MISSION_ACCEPTED:
            return r, i
    return MISSION_ACCEPTED, -1


@dataclass
class MissionStore:
    """The vehicle's one stored mission, swapped whole, plus execution progress.

    ``items`` is replaced only by :meth:`replace` (a completed upload) or :meth:`clear`;
    ``version`` counts replacements so the navigator notices a new mission. ``current`` is the
    sequence number being executed (MISSION_CURRENT.seq); ``reached`` queues the sequence
    numbers of items the navigator finished, for MISSION_ITEM_REACHED.
    """

    items: tuple[MissionItem, ...] = ()
    current: int = 0
    version: int = 0
    state: int = STATE_NO_MISSION
    mission_mode: int = 0  # 1 while the vehicle flies this mission (MISSION_CURRENT.mission_mode)
    reached: deque[int] = field(default_factory=deque)

    def replace(self, items: list[MissionItem] | tuple[MissionItem, ...]) -> None:
        self.items = tuple(items)
        self.current = 0
        self.version += 1
        self.state = STATE_NOT_STARTED if self.items else STATE_NO_MISSION
        self.reached.clear()

    def clear(self) -> None:
        self.replace(())

    def set_current(self, seq: int) -> bool:
        """Jump to item ``seq``; False (nothing changed) when it is out of range."""
        if not 0 <= seq < len(self.items):
            return False
        self.current = seq
        if self.state == STATE_COMPLETE:
            self.state = STATE_NOT_STARTED
        return True
