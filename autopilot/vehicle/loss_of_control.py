"""Loss-of-control monitor: a diverging controller or a vehicle out of control (pure).

See docs/MAVLINK.md "Loss of control". Commands: the collective or a moment beyond
``LOC_CMD_FACTOR`` times what the airframe can make (or non-finite) for ``LOC_CMD_CONFIRM_S``
(F-Hybrid stayed below 0.85 of it in every golden flight; a diverging ARST passes 1.5 a second
before it tumbles). Attitude: roll or pitch beyond MPC_TILTMAX_AIR + ``LOC_TILT_MARGIN_DEG`` (no
target may ask that) for ``LOC_ATT_CONFIRM_S``. Both only from ``LOC_GRACE_S`` after arming or
the last recovery. Time is counted in control samples (simulated time): one seed, the same
detection tick.

A rotor far behind its command (ESC telemetry) is a lost actuator, not a lost controller: a new
controller cannot help, the motor failsafe (``autopilot/failsafe.py``) reports it and lands, so
the monitor waits for it instead of asking for a recovery.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

LOC_CMD_FACTOR = 1.5
LOC_CMD_CONFIRM_S = 0.05
LOC_TILT_MARGIN_DEG = 25.0
LOC_ATT_CONFIRM_S = 0.3
LOC_GRACE_S = 1.0
LOC_ROTOR_CONFIRM_S = 0.03  # a rotor slowing while commanded above: lost, not the controller


@dataclass(frozen=True)
class Reach:
    """What the airframe can make at most: total thrust [N] and |L|, |M|, |N| [N m] (the
    allocation's input box, autopilot/control/allocation.py)."""

    thrust_n: float
    roll_nm: float
    pitch_nm: float
    yaw_nm: float

    @classmethod
    def of(cls, max_thrust_n: float, arm_length_m: float, kf: float, km: float) -> Reach:
        """From one rotor's largest thrust, the arm length and the rotor coefficients."""
        fmax = max_thrust_n
        kq = km / kf
        l = arm_length_m
        b = l * math.sin(math.pi / 3.0)
        return cls(3.0 * fmax, b * fmax, (1.5 * l + kq) * fmax, (l + 3.0 * kq) * fmax)


class LossOfControlMonitor:
    """Counts how long the commands and the tilt have been out of bounds; says when to recover.

    ``rotor_margin_rad_s``: how far a rotor may lag its command before it counts as slowing
    (10 % of the largest rotor speed)."""

    def __init__(self, reach: Reach, rotor_margin_rad_s: float) -> None:
        self.reach = reach
        self.margin = rotor_margin_rad_s
        self.cmd_s = 0.0  # how long the commands have been beyond reach [s]
        self.att_s = 0.0  # how long the tilt has been beyond its bound [s]
        self.since_s = 0.0  # detection runs from LOC_GRACE_S after this time [s]
        self._w_seen: tuple[float, float, float] | None = None  # rotor speeds last sample
        self._rotor_dead_s = [0.0, 0.0, 0.0]  # how long each rotor slowed below its command
        self.rotor_lost = [False, False, False]  # until disarmed or seen responding again

    def restart(self, t_s: float) -> None:
        """Armed or recovered at ``t_s``: the grace period starts again."""
        self.since_s = t_s
        self.cmd_s = self.att_s = 0.0

    def forget_rotors(self) -> None:
        """Disarmed: no rotor is lost any more."""
        self.rotor_lost = [False, False, False]

    def check(
        self,
        t_s: float,
        ts_s: float,
        thrust_n: float,
        torque_nm: Sequence[float] | np.ndarray,
        euler_rad: Sequence[float] | np.ndarray,
        tilt_max_deg: float,
        w_cmd_rad_s: Sequence[float] | np.ndarray,
        rotor_speeds: Callable[[], Sequence[float]],
        motor_failsafe: bool,
    ) -> str | None:
        """One control sample: why the vehicle lost control, or None.

        ``thrust_n``/``torque_nm``: what the controller asked; ``w_cmd_rad_s``: the rotor
        speeds commanded last sample; ``rotor_speeds()`` the ESC telemetry (read only while
        something is wrong); ``motor_failsafe``: the motor failsafe is already active."""
        if t_s - self.since_s < LOC_GRACE_S:
            self.cmd_s = self.att_s = 0.0
            return None
        reach = self.reach
        limits = (reach.roll_nm, reach.pitch_nm, reach.yaw_nm)
        k = LOC_CMD_FACTOR
        col = thrust_n
        tq = torque_nm
        wild = not (-k * reach.thrust_n <= col <= k * reach.thrust_n)
        for i in range(3):
            if not abs(tq[i]) <= k * limits[i]:  # also true for NaN
                wild = True
        self.cmd_s = self.cmd_s + ts_s if wild else 0.0
        e = euler_rad
        tilt = max(abs(e[0]), abs(e[1]))
        bound = math.radians(tilt_max_deg + LOC_TILT_MARGIN_DEG)
        self.att_s = self.att_s + ts_s if tilt > bound else 0.0
        if wild or tilt > bound:
            self._watch_rotors(ts_s, w_cmd_rad_s, rotor_speeds())  # only while wrong (4 us)
        else:
            self._w_seen = None
            self._rotor_dead_s = [0.0, 0.0, 0.0]
        due = self.cmd_s >= LOC_CMD_CONFIRM_S - 1e-9 or self.att_s >= LOC_ATT_CONFIRM_S - 1e-9
        if due and (motor_failsafe or any(self.rotor_lost)):
            return None  # a lost rotor: the motor failsafe lands
        if self.cmd_s >= LOC_CMD_CONFIRM_S - 1e-9:
            return (
                f"commands beyond reach (thrust {col:.3g} N, torque "
                f"{max(abs(float(x)) for x in tq):.3g} N m)"
            )
        if self.att_s >= LOC_ATT_CONFIRM_S - 1e-9:
            return f"tilt {math.degrees(tilt):.0f} deg"
        return None

    def _watch_rotors(
        self, ts_s: float, w_cmd: Sequence[float] | np.ndarray, w: Sequence[float]
    ) -> None:
        """While a loss of control is building up: is a rotor lost? A healthy motor commanded
        well above its speed speeds up; one that slows down instead for LOC_ROTOR_CONFIRM_S is
        lost, and stays so until it is seen speeding up toward its command again (the
        failsafe's own test, w < cmd / 2 for 0.3 s, takes a windmilling rotor a second or
        more)."""
        prev = self._w_seen
        margin = self.margin
        if prev is not None:
            for i in range(3):
                below = w_cmd[i] - w[i] > margin
                if below and w[i] < prev[i]:
                    self._rotor_dead_s[i] += ts_s
                    if self._rotor_dead_s[i] >= LOC_ROTOR_CONFIRM_S - 1e-9:
                        self.rotor_lost[i] = True
                else:
                    self._rotor_dead_s[i] = 0.0
                    if below and w[i] > prev[i]:
                        self.rotor_lost[i] = False  # responding again
        self._w_seen = (float(w[0]), float(w[1]), float(w[2]))
