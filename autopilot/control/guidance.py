"""Guidance: position, velocity and altitude targets -> the attitude/altitude ``Setpoint``.

Pure discrete-time code on top of the F-Hybrid attitude and altitude loops: numbers in, numbers
out, no clock (``dt_s`` is an argument). One :class:`Guidance` object holds the few states the
loops need (horizontal reference and integrator, shaped altitude and yaw references) and is
stepped at the guidance rate by the scheduler.

Structure (PX4's multicopter position controller, scaled to the slower F-Hybrid attitude loop):

- Horizontal, world NED. A reference point moves toward the target (or at the commanded
  velocity) with the speed limit, the acceleration limit ``xy_acc_m_s2`` and the braking law
  ``sqrt(2 a_max d)``, so it stops exactly on the target; the vehicle tracks it with
  acceleration feed-forward (the reference's own plus the nominal drag), PD on the position and
  velocity errors and a bounded integral on the position error (wind). The acceleration is
  limited so the tilt stays within ``tilt_max_rad``, rotated into the heading frame and turned
  into roll/pitch for a thrust vector that keeps 1 g vertical:
  ``theta = -atan(a_fwd / g)``, ``phi = atan(a_right cos(theta) / g)`` (body FRD, Euler ZYX).
- Vertical. The altitude loop itself is the F-Hybrid ``h`` channel inside FlightControl; guidance
  hands it a *shaped* altitude reference: a trajectory that moves toward the target altitude with
  the climb/descent speed and acceleration limits, braking so it stops on the target. In a
  climb-rate command (landing) the reference moves at that rate but never leads the measured
  altitude by more than ``z_leash_m`` (so it cannot wind up below the ground).
- Yaw. The yaw reference turns toward the target heading at most ``yaw_rate_max_rad_s``; it is
  handed over unwrapped next to the measured yaw so the yaw channel never sees a 2 pi jump.

Altitude ``h`` is up-positive (``h = -down``); angles in radians; speeds m/s; accelerations m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control import Setpoint

GRAVITY_M_S2 = 9.80665


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class GuidanceLimits:
    """Limits and gains (PX4 parameter names in brackets; units in the names)."""

    xy_cruise_m_s: float = 5.0  # [MPC_XY_CRUISE] default horizontal speed in AUTO modes
    xy_vel_max_m_s: float = 12.0  # [MPC_XY_VEL_MAX] hard horizontal speed limit
    xy_acc_m_s2: float = 2.5  # [MPC_ACC_HOR] horizontal acceleration limit
    z_vel_up_m_s: float = 2.5  # [MPC_Z_V_AUTO_UP] climb speed
    z_vel_down_m_s: float = 1.5  # [MPC_Z_V_AUTO_DN] descent speed
    z_acc_m_s2: float = 2.0  # vertical acceleration of the shaped altitude reference
    tilt_max_rad: float = math.radians(25.0)  # [MPC_TILTMAX_AIR]
    yaw_rate_max_rad_s: float = math.radians(45.0)  # [MPC_YAWRAUTO_MAX]
    # Jerk limit of the horizontal reference while it speeds up (0 = off), PX4's MPC_JERK_AUTO
    # in role (not a parameter here). 1 m/s^3 with xy_vel_d below keeps the square mission
    # within 3.5 % of its speed (tests/px4/test_guidance_speed.py).
    xy_jerk_m_s3: float = 1.0
    xy_ref_p: float = 1.0  # 1/s, the reference's approach rate in the last metre(s)
    # Tracking of the reference. With the attitude loop's lag (double pole near 6 rad/s) the
    # error dynamics s^2 + kv s + kp with kp = 1.5 1/s^2, kv = 2.5 1/s are well damped (zeta 1),
    # tuned in the full simulation (F-Hybrid, estimator, drag): see docs/MISSIONS.md.
    xy_pos_p: float = 1.5  # 1/s^2, position error -> acceleration
    xy_vel_p: float = 2.5  # 1/s, velocity error -> acceleration
    # D on the velocity error (PX4's MPC_XY_VEL_D_ACC in role): reference minus measured
    # acceleration, the latter differenced from the velocity estimate and low-passed over
    # xy_acc_tau_s; the
    # damping the velocity loop lacks against the attitude loop's lag. Without it a speed-up
    # after a waypoint overshot the speed limit by 0.6 m/s (issue 14).
    xy_vel_d: float = 1.0  # s
    xy_acc_tau_s: float = 0.1  # s
    xy_vel_i: float = 0.2  # 1/s^3, integral of the position error while holding (wind)
    # Anti-windup bound of the integral term: 5 m/s^2 (27 deg of tilt) holds position in a
    # 5 m/s wind, whose drag on this airframe is g / 15 * 5 = 3.3 m/s^2.
    xy_int_max_m_s2: float = 5.0
    xy_leash_m: float = 5.0  # largest lead of the reference over the vehicle
    # Nominal linear drag c_d / m (1/s): the simulator's ArduPilot-style drag g / v_term with
    # v_term = 15 m/s. Fed forward on the velocity setpoint so the integrator only has to learn
    # the residual (wind, model error) and does not wind up during every cruise.
    drag_ff_1_s: float = GRAVITY_M_S2 / 15.0
    z_pos_p: float = 1.0  # 1/s, altitude error -> reference climb speed (near the target)
    # Largest lead of the altitude reference over the measurement. The altitude loop (a double
    # pole near 1.5 rad/s) lags a 2.5 m/s climb by about 2 v / w = 3.3 m, so the leash sits
    # above that and only bites when the vehicle cannot follow (on the ground, thrust-limited).
    z_leash_m: float = 4.0
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"GuidanceLimits.{name} must be finite and >= 0, got {v!r}")
        positive: tuple[str, ...] = ("xy_acc_m_s2", "xy_vel_p", "z_acc_m_s2", "z_vel_up_m_s")
        positive += ("z_vel_down_m_s",)
        positive += ("gravity_m_s2",)
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"GuidanceLimits.{name} must be > 0")
        if not 0.0 < self.tilt_max_rad < math.radians(80.0):
            raise ValueError("GuidanceLimits.tilt_max_rad must be in (0, 80 deg)")


@dataclass(frozen=True)
class NavState:
    """What guidance needs to know about the vehicle (estimator output).

    ``position_ned_m`` and ``velocity_ned_m_s`` in world NED relative to home; ``euler_rad`` =
    (phi, theta, psi), ZYX; altitude is ``-position_ned_m[2]``.
    """

    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    euler_rad: tuple[float, float, float]

    @property
    def altitude_m(self) -> float:
        return -self.position_ned_m[2]


@dataclass(frozen=True)
class GuidanceTarget:
    """What the navigator asks for. ``None`` fields mean "not commanded".

    Horizontal: ``north_m``/``east_m`` (both or neither) is a position to reach and hold;
    without it, ``velocity_ne_m_s`` is flown (default zero: brake and stay). ``speed_m_s`` caps
    the horizontal speed (DO_CHANGE_SPEED), clipped to the limits' ``xy_vel_max_m_s``.
    Vertical: ``altitude_m`` (up-positive, above home) to reach and hold, or ``climb_m_s``
    (up-positive) to move at. Yaw: ``yaw_rad`` to turn to, or hold the current reference.
    """

    north_m: float | None = None
    east_m: float | None = None
    velocity_ne_m_s: tuple[float, float] = (0.0, 0.0)
    speed_m_s: float | None = None
    altitude_m: float | None = None
    climb_m_s: float | None = None
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        if (self.north_m is None) != (self.east_m is None):
            raise ValueError("GuidanceTarget: give both north_m and east_m, or neither")
        vals = [self.north_m, self.east_m, self.speed_m_s, self.altitude_m, self.climb_m_s]
        vals += [self.yaw_rad, *self.velocity_ne_m_s]
        if any(v is not None and not math.isfinite(v) for v in vals):
            raise ValueError(f"GuidanceTarget: every field must be finite, got {self!r}")
        if self.speed_m_s is not None and self.speed_m_s <= 0.0:
            raise ValueError("GuidanceTarget.speed_m_s must be > 0")


class Guidance:
    """Outer loops: :meth:`step` turns a :class:`GuidanceTarget` into a ``Setpoint``.

    Call :meth:`reset` with the vehicle's state when the loops take over (arming, a mode change
    from a non-guided mode), so the shaped references start where the vehicle is.
    """

    def __init__(self, limits: GuidanceLimits | None = None) -> None:
        self.limits = limits or GuidanceLimits()
        self._int = np.zeros(2)
        self._p_ref = np.zeros(2)
        self._v_ref = np.zeros(2)
        self._a_mag = 0.0
        self._vel_prev: np.ndarray | None = None
        self._acc_f = np.zeros(2)
        self._h_ref = 0.0
        self._vz_ref = 0.0
        self._yaw_ref = 0.0
        self.reset_done = False

    def set_limits(self, limits: GuidanceLimits) -> None:
        """New limits (a parameter change); the loop states carry over."""
        self.limits = limits

    def reset(self, state: NavState) -> None:
        """Start the references at the vehicle's current altitude, velocity and heading."""
        self._int[:] = 0.0
        self._p_ref[:] = state.position_ned_m[:2]
        self._v_ref[:] = state.velocity_ned_m_s[:2]
        self._a_mag = 0.0
        self._vel_prev = None
        self._acc_f[:] = 0.0
        self._h_ref = state.altitude_m
        self._vz_ref = -state.velocity_ned_m_s[2]
        self._yaw_ref = wrap_pi(state.euler_rad[2])
        self.reset_done = True

    @property
    def altitude_reference_m(self) -> float:
        """The shaped altitude reference handed to the altitude loop, m above home."""
        return self._h_ref

    @property
    def yaw_reference_rad(self) -> float:
        return self._yaw_ref

    # ------------------------------------------------------------------------------------------
    def step(self, state: NavState, target: GuidanceTarget, dt_s: float) -> Setpoint:
        """One guidance step of ``dt_s`` seconds; returns the attitude/altitude setpoint."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        if not self.reset_done:
            self.reset(state)
        acc_ne = self._horizontal(state, target, dt_s)
        h_ref = self._vertical(state, target, dt_s)
        yaw_out = self._yaw(state, target, dt_s)
        phi, theta = self.tilt_from_acceleration(acc_ne, state.euler_rad[2])
        return Setpoint(
            euler_rad=(phi, theta, yaw_out), altitude_m=h_ref, thrust_n=None, yaw_rate_rad_s=None
        )

    # ------------------------------------------------------------------------------------------
    def _horizontal(self, state: NavState, target: GuidanceTarget, dt_s: float) -> np.ndarray:
        lim = self.limits
        pos = np.array(state.position_ned_m[:2], dtype=float)
        vel = np.array(state.velocity_ned_m_s[:2], dtype=float)
        speed = min(target.speed_m_s or lim.xy_cruise_m_s, lim.xy_vel_max_m_s)
        # 1. The reference: a point that moves toward the target at most ``speed``, changes its
        #    velocity at most ``xy_acc_m_s2`` and brakes so that it stops on the target.
        if target.north_m is not None:
            err = np.array([target.north_m, target.east_m], dtype=float) - self._p_ref
            dist = float(np.hypot(*err))
            brake = math.sqrt(2.0 * lim.xy_acc_m_s2 * dist)
            v_mag = min(speed, brake, lim.xy_ref_p * dist)
            v_cmd = err / dist * v_mag if dist > 1e-9 else np.zeros(2)
        else:
            v_cmd = np.array(target.velocity_ne_m_s, dtype=float)
            n = float(np.hypot(*v_cmd))
            if n > lim.xy_vel_max_m_s:
                v_cmd *= lim.xy_vel_max_m_s / n
        dv = v_cmd - self._v_ref
        n = float(np.hypot(*dv))
        a_max = lim.xy_acc_m_s2
        speeding_up = float(np.hypot(*v_cmd)) >= float(np.hypot(*self._v_ref))
        if target.north_m is not None and speeding_up and lim.xy_jerk_m_s3 > 0.0:
            # Speeding up (or turning) toward a position: the acceleration ramps in and out at
            # most at the jerk limit, tapering to zero as the velocity reaches the command, so
            # the vehicle, whose tilt lags the command by the attitude loop's settling, does
            # not sail past the
            # speed limit when the acceleration stops (the square mission at cruise 5 peaked at
            # 5.8 m/s with an acceleration step). Braking keeps the full MPC_ACC_HOR, so the
            # braking law still stops the reference on the target. A velocity command (POSCTL
            # sticks, offboard velocity, orbit) keeps the full acceleration: it is the pilot's.
            j = lim.xy_jerk_m_s3
            a_max = min(a_max, self._a_mag + j * dt_s, math.sqrt(2.0 * j * n))
        dv_max = a_max * dt_s
        if n > dv_max:
            dv *= dv_max / n
        self._v_ref += dv
        a_ref = dv / dt_s
        self._a_mag = float(np.hypot(*a_ref))
        p_new = self._p_ref + self._v_ref * dt_s
        if target.north_m is not None:
            goal = np.array([target.north_m, target.east_m], dtype=float)
            if float(np.dot(goal - p_new, goal - self._p_ref)) <= 0.0 or (
                float(np.hypot(*(goal - p_new))) < 1e-3 and float(np.hypot(*self._v_ref)) < 0.05
            ):
                p_new, self._v_ref, a_ref = goal, np.zeros(2), np.zeros(2)  # arrived
        # The leash: a vehicle that cannot follow (wind, saturation) holds the reference back.
        lead = p_new - pos
        n = float(np.hypot(*lead))
        if n > lim.xy_leash_m:
            p_new = pos + lead * (lim.xy_leash_m / n)
        self._p_ref = p_new
        # 2. Track it, cascaded as PX4's position controller: the position error becomes a
        #    velocity correction on top of the reference velocity, and that velocity setpoint
        #    is limited to the speed (MPC_XY_CRUISE / DO_CHANGE_SPEED for a position target,
        #    MPC_XY_VEL_MAX for a velocity one), so catching up a lagging reference never asks
        #    for more than the limit (it asked up to 1.2x it: issue 14). Then acceleration
        #    feed-forward (the reference's own, plus nominal drag at the reference speed), P on
        #    the velocity error, I on the position error. Unlimited, this is the same law as
        #    PD on (e_p, e_v): kv (v_ref + kp / kv e_p - v) = kp e_p + kv e_v.
        e_p = self._p_ref - pos
        v_sp = self._v_ref + (lim.xy_pos_p / lim.xy_vel_p) * e_p
        v_lim = speed if target.north_m is not None else lim.xy_vel_max_m_s
        n = float(np.hypot(*v_sp))
        if n > v_lim:
            v_sp *= v_lim / n
        if self._vel_prev is not None:
            k = dt_s / (lim.xy_acc_tau_s + dt_s)
            self._acc_f += k * ((vel - self._vel_prev) / dt_s - self._acc_f)
        self._vel_prev = vel
        acc = a_ref + lim.drag_ff_1_s * self._v_ref
        acc = acc + lim.xy_vel_p * (v_sp - vel) + lim.xy_vel_d * (a_ref - self._acc_f)
        acc = acc + self._int
        acc_max = lim.gravity_m_s2 * math.tan(lim.tilt_max_rad)
        n = float(np.hypot(*acc))
        if n > acc_max:
            acc *= acc_max / n
        elif float(np.hypot(*self._v_ref)) < 0.5:
            # Integrate only while holding (a steady disturbance shows as a steady position
            # error there; in transit the error is mostly lag and would wind the integrator
            # up into an overshoot) and not saturated, bounded.
            self._int += lim.xy_vel_i * e_p * dt_s
            m = float(np.hypot(*self._int))
            if m > lim.xy_int_max_m_s2:
                self._int *= lim.xy_int_max_m_s2 / m
        return acc

    def tilt_from_acceleration(self, acc_ne: np.ndarray, yaw_rad: float) -> tuple[float, float]:
        """Roll and pitch (rad) that point the thrust to give ``acc_ne`` (m/s^2) at 1 g vertical."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        a_fwd = c * acc_ne[0] + s * acc_ne[1]
        a_right = -s * acc_ne[0] + c * acc_ne[1]
        g = self.limits.gravity_m_s2
        theta = -math.atan(a_fwd / g)
        phi = math.atan(a_right * math.cos(theta) / g)
        t = self.limits.tilt_max_rad
        return max(-t, min(t, phi)), max(-t, min(t, theta))

    def _vertical(self, state: NavState, target: GuidanceTarget, dt_s: float) -> float:
        lim = self.limits
        if target.altitude_m is not None:
            err = target.altitude_m - self._h_ref
            # Braking law on the reference itself: arrive at the target with zero climb rate.
            v_des = math.copysign(
                min(lim.z_pos_p * abs(err), math.sqrt(2.0 * lim.z_acc_m_s2 * abs(err))), err
            )
        elif target.climb_m_s is not None:
            v_des = target.climb_m_s
        else:
            v_des = 0.0
        v_des = max(-lim.z_vel_down_m_s, min(lim.z_vel_up_m_s, v_des))
        dv = max(-lim.z_acc_m_s2 * dt_s, min(lim.z_acc_m_s2 * dt_s, v_des - self._vz_ref))
        self._vz_ref += dv
        h_new = self._h_ref + self._vz_ref * dt_s
        if target.altitude_m is not None:
            before, after = target.altitude_m - self._h_ref, target.altitude_m - h_new
            if before * after < 0.0 or abs(after) < 1e-3:
                h_new, self._vz_ref = target.altitude_m, 0.0  # arrived: never overshoot
        # The leash: the reference stays within z_leash_m of the measured altitude, so a
        # vehicle that cannot follow (on the ground, thrust-limited) does not wind it up.
        h_meas = state.altitude_m
        h_clamped = max(h_meas - lim.z_leash_m, min(h_meas + lim.z_leash_m, h_new))
        if h_clamped != h_new:
            self._vz_ref = (h_clamped - self._h_ref) / dt_s
            self._vz_ref = max(-lim.z_vel_down_m_s, min(lim.z_vel_up_m_s, self._vz_ref))
        self._h_ref = h_clamped
        return h_clamped

    def _yaw(self, state: NavState, target: GuidanceTarget, dt_s: float) -> float:
        if target.yaw_rad is not None:
            err = wrap_pi(target.yaw_rad - self._yaw_ref)
            step = self.limits.yaw_rate_max_rad_s * dt_s
            self._yaw_ref = wrap_pi(self._yaw_ref + max(-step, min(step, err)))
        psi = state.euler_rad[2]
        return psi + wrap_pi(self._yaw_ref - psi)
