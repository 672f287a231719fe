"""The flight core's vocabulary: flight modes, request outcomes, severities, landed state.

Owned by the core (vehicle, navigation, failsafes) and spoken by everything above it. No
protocol lives here: ``autopilot/mavlink/modes.py`` encodes a :class:`FlightMode` as PX4's
custom mode and ``autopilot/mavlink/vocabulary.py`` maps the other enums to their MAVLink
numbers (MAV_RESULT, MAV_SEVERITY, MAV_LANDED_STATE). The core compares these enums, never
their names or numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum, unique


@unique
class FlightMode(Enum):
    """A flight mode; ``label`` is the PX4 name the user sees ("AUTO.LOITER")."""

    MANUAL = "MANUAL"
    STABILIZED = "STABILIZED"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    OFFBOARD = "OFFBOARD"
    ACRO = "ACRO"
    AUTO_READY = "AUTO.READY"
    AUTO_TAKEOFF = "AUTO.TAKEOFF"
    AUTO_LOITER = "AUTO.LOITER"
    AUTO_MISSION = "AUTO.MISSION"
    AUTO_RTL = "AUTO.RTL"
    AUTO_LAND = "AUTO.LAND"
    ORBIT = "ORBIT"  # PX4's Orbit (POSCTL main mode, ORBIT sub mode), entered by DO_ORBIT

    @property
    def label(self) -> str:
        return self.value

    @property
    def navigated(self) -> bool:
        """Flown by the navigator on a position estimate (AUTO modes, POSCTL, ORBIT)."""
        return self in _AUTO or self in (FlightMode.POSCTL, FlightMode.ORBIT)

    @property
    def is_auto(self) -> bool:
        return self in _AUTO

    @classmethod
    def from_label(cls, label: str) -> FlightMode:
        """The mode for a PX4 name (``"AUTO.LOITER"``, case and spaces ignored); KeyError if
        there is none."""
        try:
            return cls(label.strip().upper())
        except ValueError:
            raise KeyError(label) from None


_AUTO = frozenset(
    {
        FlightMode.AUTO_READY,
        FlightMode.AUTO_TAKEOFF,
        FlightMode.AUTO_LOITER,
        FlightMode.AUTO_MISSION,
        FlightMode.AUTO_RTL,
        FlightMode.AUTO_LAND,
    }
)
#: Modes the vehicle cannot fly at all (they exist so a request for them gets a clear refusal).
UNSUPPORTED_MODES = frozenset({FlightMode.ACRO, FlightMode.AUTO_READY})
#: Every mode the vehicle knows and may enter (whether or not it can right now), in the order
#: ground stations list them.
FLYABLE_MODES: tuple[FlightMode, ...] = tuple(m for m in FlightMode if m not in UNSUPPORTED_MODES)


class ResultCode(IntEnum):
    """How a request to the vehicle ended (the edge maps it to MAV_RESULT)."""

    ACCEPTED = 1
    TEMPORARILY_REJECTED = 2
    DENIED = 3
    UNSUPPORTED = 4
    FAILED = 5


class Severity(IntEnum):
    """How urgent a message to the user is: the syslog levels (RFC 5424), most severe first.
    Lower is more severe; the edge maps it to MAV_SEVERITY."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class LandedState(IntEnum):
    """What the land detector (and the navigator, for LANDING) says the vehicle is doing."""

    UNDEFINED = 1
    ON_GROUND = 2
    IN_AIR = 3
    TAKEOFF = 4
    LANDING = 5


@dataclass(frozen=True)
class Outcome:
    """Outcome of a request to the vehicle: a :class:`ResultCode` plus the text the user should
    see."""

    code: ResultCode
    text: str = ""

    @property
    def ok(self) -> bool:
        return self.code == ResultCode.ACCEPTED
