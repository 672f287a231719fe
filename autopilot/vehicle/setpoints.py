"""The pilot's setpoints: MANUAL / STABILIZED (attitude and thrust from the sticks), ALTCTL
(attitude from the sticks, altitude held, throttle stick = climb rate) and OFFBOARD
(SET_ATTITUDE_TARGET).

Pure: the inputs (:class:`ManualInput`, :class:`OffboardTarget`), the estimate and the
parameters in, a :class:`~autopilot.control.Setpoint` out. The only state is the altitude
target that ALTCTL and altitude-holding OFFBOARD move, and OFFBOARD's slewed yaw target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.control import Setpoint
from autopilot.estimator import Estimate

if TYPE_CHECKING:
    from autopilot.vehicle.params import VehicleParams

ALT_LEAD_M = 1.0  # ALTCTL: largest distance between the altitude target and the vehicle
STICK_DEADBAND = 0.05


@dataclass
class OffboardTarget:
    """Last SET_ATTITUDE_TARGET: euler rad, thrust 0..1 (None = hold altitude), body rates."""

    euler_rad: tuple[float, float, float]
    thrust: float | None
    body_rates_rad_s: tuple[float | None, float | None, float | None]
    attitude_given: bool
    time_s: float


@dataclass
class ManualInput:
    """Last MANUAL_CONTROL normalised: roll, pitch, yaw in -1..1, throttle 0..1."""

    roll: float
    pitch: float
    yaw: float
    throttle: float
    time_s: float


class ManualSetpoints:
    """Setpoints of the pilot's modes for a vehicle that hovers at ``hover_thrust_n`` and can
    make at most ``max_thrust_n``. ``alt_sp`` is the altitude target (None = take the current
    height when next needed)."""

    def __init__(self, hover_thrust_n: float, max_thrust_n: float) -> None:
        self.hover_thrust_n = hover_thrust_n
        self.max_thrust_n = max_thrust_n
        self.alt_sp: float | None = None
        self.yaw_slew: float | None = None  # OFFBOARD yaw target after the slew limit [rad]

    def reset(self) -> None:
        """A new mode (or a new flight): targets start from where the vehicle is."""
        self.alt_sp = None
        self.yaw_slew = None

    def manual(
        self,
        s: VehicleParams,
        m: ManualInput | None,
        time_s: float,
        est: Estimate,
        hold_altitude: bool,
        on_ground: bool,
        ts_s: float,
    ) -> Setpoint:
        """MANUAL / STABILIZED (``hold_altitude`` False) or ALTCTL; ``s``: the parameters."""
        fresh = m is not None and time_s - m.time_s <= s.manual_loss_s
        roll = pitch = yaw = 0.0
        throttle = 0.5
        if fresh:
            assert m is not None
            roll, pitch, yaw, throttle = m.roll, m.pitch, m.yaw, m.throttle
        tilt = math.radians(min(s.man_tilt_max_deg, s.tilt_max_air_deg))
        yaw_rate = yaw * math.radians(s.man_yaw_max_deg_s)
        if hold_altitude:
            h = -est.position_ned_m[2]
            if self.alt_sp is None:
                self.alt_sp = h
            # throttle stick: centre holds, full deflection = MPC_Z_VEL_MAX (5 % dead band)
            stick = (throttle - 0.5) * 2.0
            if abs(stick) < STICK_DEADBAND:
                stick = 0.0
            # the target may lead the vehicle by at most 1 m: pushing down on the ground then
            # lowers the thrust (so the land detector sees it) without winding up
            self.alt_sp = min(
                max(self.alt_sp + stick * s.z_vel_max_m_s * ts_s, h - ALT_LEAD_M),
                h + ALT_LEAD_M,
            )
            if on_ground and stick <= 0.0:
                # landed with the stick not raised: stay down (low thrust) like PX4, instead
                # of hovering at zero height and confusing the land detector
                self.alt_sp = h - ALT_LEAD_M
            return Setpoint((roll * tilt, -pitch * tilt, 0.0), self.alt_sp, None, yaw_rate)
        self.alt_sp = None
        thrust = (throttle if fresh else 0.0) / s.thr_hover * self.hover_thrust_n
        return Setpoint(
            (roll * tilt, -pitch * tilt, 0.0), None, min(thrust, self.max_thrust_n), yaw_rate
        )

    def offboard(
        self,
        s: VehicleParams,
        o: OffboardTarget,
        est: Estimate,
        previous: Setpoint,
        ts_s: float,
    ) -> Setpoint:
        """OFFBOARD from the last target ``o``; ``previous`` is the setpoint flown last sample
        (a rates-only target integrates from it)."""
        lim = math.radians(s.tilt_max_air_deg)
        yaw_max = math.radians(s.man_yaw_max_deg_s)
        yaw_rate: float | None
        if o.attitude_given:
            phi, theta, psi = o.euler_rad
            yaw_rate = None
            # The yaw target moves at most MPC_MAN_Y_MAX (the short way), as PX4 limits yaw
            # rate (MC_YAWRATE_MAX): a heading step of tens of degrees (e.g. psi = 0 sent
            # while heading 54 deg) saturates the tail servo for a quarter second, and on the
            # paper preset that saturation tumbled the vehicle (roll -146 deg).
            prev = self.yaw_slew if self.yaw_slew is not None else float(est.euler_rad[2])
            step = yaw_max * ts_s
            d = math.remainder(float(psi) - prev, 2.0 * math.pi)
            psi = math.remainder(prev + min(max(d, -step), step), 2.0 * math.pi)
            self.yaw_slew = psi
        else:
            self.yaw_slew = None
            # rates only: integrate them into the attitude target (body ~ Euler rates near level)
            p, q, r = (0.0 if v is None else v for v in o.body_rates_rad_s)
            phi = previous.euler_rad[0] + p * ts_s
            theta = previous.euler_rad[1] + q * ts_s
            psi = 0.0
            yaw_rate = r
        if o.attitude_given and o.body_rates_rad_s[2] is not None:
            yaw_rate = o.body_rates_rad_s[2]
            self.yaw_slew = None
        if yaw_rate is not None:
            yaw_rate = min(max(yaw_rate, -yaw_max), yaw_max)
        phi = min(max(phi, -lim), lim)
        theta = min(max(theta, -lim), lim)
        if o.thrust is None:
            if self.alt_sp is None:
                self.alt_sp = -est.position_ned_m[2]
            return Setpoint((phi, theta, psi), self.alt_sp, None, yaw_rate)
        self.alt_sp = None
        thrust = o.thrust / s.thr_hover * self.hover_thrust_n
        return Setpoint((phi, theta, psi), None, min(thrust, self.max_thrust_n), yaw_rate)
