"""What the vehicle reads besides its sensors: the battery monitor and the ESC telemetry."""

from __future__ import annotations

from dataclasses import dataclass

#: ESC telemetry: the three rotor speeds [rad/s].
RotorSpeeds = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """The battery monitor: terminal voltage [V], current [A], remaining charge (0..1)."""

    voltage_v: float
    current_a: float
    remaining: float
