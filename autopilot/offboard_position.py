"""OFFBOARD by position, velocity and acceleration (SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT),
flown by the same guidance as the AUTO modes (``autopilot/control/guidance.py``) on top of the
attitude and altitude controller.

The link layer (``autopilot/mavlink/offboard_position.py``) resolves every frame into a
:class:`PositionTarget` in local NED relative to home; this module turns the latest target into
a ``Setpoint`` each control sample. Per axis, as PX4's offboard mode reads a setpoint:

- horizontal: a position (north and east, both given) to reach and hold, flown at
  ``MPC_XY_CRUISE`` (or the given velocity's speed when both are sent: position + velocity
  feed-forward); else a velocity; else an acceleration, integrated into the velocity command
  from the vehicle's velocity when the target arrived; else hold where the reference is;
- vertical: an altitude (from z) to reach and hold; else a climb rate (from vz); else an
  acceleration integrated into the climb rate; else hold the altitude;
- heading: a yaw to turn to; else a yaw rate, integrated into the yaw target; else keep it.

Speeds are limited by ``MPC_XY_VEL_MAX``, ``MPC_Z_V_AUTO_UP/DN``, turns by
``MPC_YAWRAUTO_MAX``, tilt by ``MPC_TILTMAX_AIR`` (the guidance's limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.control import Setpoint
from autopilot.control.guidance import Guidance, GuidanceLimits, GuidanceTarget, NavState


@dataclass(frozen=True)
class PositionTarget:
    """One offboard setpoint resolved to local NED (home origin); None = not commanded.

    ``alt_m`` is up-positive above home; ``climb_m_s`` up-positive; ``acc_*`` m/s^2 NED
    (``acc_up_m_s2`` up-positive); ``yaw_rad`` heading from north; ``time_s`` when it arrived
    (the vehicle's clock; the setpoint-loss rule reads it)."""

    time_s: float
    pos_ne_m: tuple[float, float] | None = None
    alt_m: float | None = None
    vel_ne_m_s: tuple[float, float] | None = None
    climb_m_s: float | None = None
    acc_ne_m_s2: tuple[float, float] | None = None
    acc_up_m_s2: float | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    source: str = ""  # what it came from, for messages

    def needs_position(self) -> bool:
        """Position targets need a horizontal position estimate (GPS); velocities too (the
        estimator's horizontal velocity comes from GPS)."""
        return (
            self.pos_ne_m is not None
            or self.vel_ne_m_s is not None
            or (self.acc_ne_m_s2 is not None)
        )


def limits_from(get) -> GuidanceLimits:
    return GuidanceLimits(
        xy_cruise_m_s=get("MPC_XY_CRUISE"),
        xy_vel_max_m_s=get("MPC_XY_VEL_MAX"),
        xy_acc_m_s2=get("MPC_ACC_HOR"),
        z_vel_up_m_s=get("MPC_Z_V_AUTO_UP"),
        z_vel_down_m_s=get("MPC_Z_V_AUTO_DN"),
        tilt_max_rad=math.radians(get("MPC_TILTMAX_AIR")),
        yaw_rate_max_rad_s=math.radians(get("MPC_YAWRAUTO_MAX")),
    )


class OffboardGuidance:
    """The vehicle's ``offboard_position`` seam: ``setpoint(vehicle) -> Setpoint`` for a
    :class:`PositionTarget` in ``vehicle.offboard``. The guidance restarts from the vehicle's
    state whenever it was not stepped on the previous control sample (a new OFFBOARD
    entry)."""

    def __init__(self, get) -> None:
        self.get = get
        self.guidance = Guidance(limits_from(get))
        self._last_t = -math.inf
        self._target_seen: PositionTarget | None = None
        self._vel_cmd = (0.0, 0.0)  # acceleration-only targets: integrated velocity command
        self._climb_cmd = 0.0
        self._yaw_cmd: float | None = None  # yaw-rate targets: integrated heading
        self._hold_alt: float | None = None

    def params_changed(self) -> None:
        self.guidance.set_limits(limits_from(self.get))

    def setpoint(self, vehicle) -> Setpoint:
        e = vehicle.est
        state = NavState(tuple(e.position_ned_m), tuple(e.velocity_ned_m_s), tuple(e.euler_rad))
        dt = vehicle.ts_s
        t: PositionTarget = vehicle.offboard
        fresh_entry = vehicle.time_s - self._last_t > 2.5 * dt
        self._last_t = vehicle.time_s
        if fresh_entry:
            self.guidance.reset(state)
            self._yaw_cmd = None
            self._hold_alt = state.altitude_m
            self._target_seen = None
        if t is not self._target_seen:
            # a new target: accelerations integrate from the vehicle's velocity now
            if t.acc_ne_m_s2 is not None and (
                self._target_seen is None or self._target_seen.acc_ne_m_s2 is None
            ):
                self._vel_cmd = (float(e.velocity_ned_m_s[0]), float(e.velocity_ned_m_s[1]))
            if t.acc_up_m_s2 is not None and (
                self._target_seen is None or self._target_seen.acc_up_m_s2 is None
            ):
                self._climb_cmd = -float(e.velocity_ned_m_s[2])
            self._target_seen = t
        lim = self.guidance.limits
        kw: dict = {}
        if t.pos_ne_m is not None:
            kw["north_m"], kw["east_m"] = t.pos_ne_m
            if t.vel_ne_m_s is not None:
                sp = math.hypot(*t.vel_ne_m_s)
                if sp > 0.1:
                    kw["speed_m_s"] = min(sp, lim.xy_vel_max_m_s)
        elif t.vel_ne_m_s is not None:
            kw["velocity_ne_m_s"] = t.vel_ne_m_s
        elif t.acc_ne_m_s2 is not None:
            vn = self._vel_cmd[0] + t.acc_ne_m_s2[0] * dt
            ve = self._vel_cmd[1] + t.acc_ne_m_s2[1] * dt
            n = math.hypot(vn, ve)
            if n > lim.xy_vel_max_m_s:
                vn, ve = vn * lim.xy_vel_max_m_s / n, ve * lim.xy_vel_max_m_s / n
            self._vel_cmd = (vn, ve)
            kw["velocity_ne_m_s"] = self._vel_cmd
        if t.alt_m is not None:
            kw["altitude_m"] = t.alt_m
            self._hold_alt = t.alt_m
        elif t.climb_m_s is not None:
            kw["climb_m_s"] = t.climb_m_s
            self._hold_alt = None
        elif t.acc_up_m_s2 is not None:
            c = self._climb_cmd + t.acc_up_m_s2 * dt
            self._climb_cmd = max(-lim.z_vel_down_m_s, min(lim.z_vel_up_m_s, c))
            kw["climb_m_s"] = self._climb_cmd
            self._hold_alt = None
        else:
            if self._hold_alt is None:
                self._hold_alt = self.guidance.altitude_reference_m
            kw["altitude_m"] = self._hold_alt
        if t.yaw_rad is not None:
            kw["yaw_rad"] = t.yaw_rad
            self._yaw_cmd = None
        elif t.yaw_rate_rad_s is not None:
            r = max(-lim.yaw_rate_max_rad_s, min(lim.yaw_rate_max_rad_s, t.yaw_rate_rad_s))
            base = self._yaw_cmd if self._yaw_cmd is not None else self.guidance.yaw_reference_rad
            self._yaw_cmd = math.remainder(base + r * dt, 2.0 * math.pi)
            kw["yaw_rad"] = self._yaw_cmd
        return self.guidance.step(state, GuidanceTarget(**kw), dt)
