"""The vehicle's navigator: AUTO modes and POSCTL (Navigator + Guidance) and the failsafes.

:class:`VehicleNavigator` implements the seam ``autopilot.navigation.seam.NavigatorSeam``
(``handles``, ``can_enter``, ``enter``, ``setpoint``, ``tick``). The vehicle calls ``setpoint``
every control sample (guidance runs at the control rate, 100 Hz by default) and ``tick`` at its
slow rate
(20 Hz: the navigator's mission logic, mode requests and the failsafe monitor).

No MAVLink here: the commands that drive it (takeoff, land, goto, mission start) are mapped in
``autopilot/mavlink/nav_commands.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from autopilot.control import Setpoint
from autopilot.control.guidance import Guidance, GuidanceLimits, GuidanceTarget, NavState
from autopilot.core import FlightMode, LandedState
from autopilot.failsafe import FailsafeInputs, FailsafeMonitor
from autopilot.geo import Home
from autopilot.navigation.mission_items import MissionStore
from autopilot.navigation.navigator import NAV_MODES, Navigator, NavParams, Sticks
from autopilot.navigation.params import register_params
from autopilot.parameters import ParamStore

ON_GROUND, IN_AIR, LANDING = LandedState.ON_GROUND, LandedState.IN_AIR, LandedState.LANDING
_PARAM_PREFIXES = ("MPC_", "NAV_", "RTL_", "MIS_")


def guidance_limits(get: Callable[[str], float]) -> GuidanceLimits:
    """GuidanceLimits from the parameters (PX4 names)."""
    return GuidanceLimits(
        xy_cruise_m_s=get("MPC_XY_CRUISE"),
        xy_vel_max_m_s=get("MPC_XY_VEL_MAX"),
        xy_acc_m_s2=get("MPC_ACC_HOR"),
        z_vel_up_m_s=get("MPC_Z_V_AUTO_UP"),
        z_vel_down_m_s=get("MPC_Z_V_AUTO_DN"),
        tilt_max_rad=math.radians(get("MPC_TILTMAX_AIR")),
        yaw_rate_max_rad_s=math.radians(get("MPC_YAWRAUTO_MAX")),
    )


def nav_state(vehicle: Any) -> NavState:
    e = vehicle.est
    return NavState(tuple(e.position_ned_m), tuple(e.velocity_ned_m_s), tuple(e.euler_rad))


class VehicleNavigator:
    """AUTO modes, POSCTL and failsafes for one :class:`autopilot.vehicle.Vehicle`.

    ``link_clock()`` returns ``(now_s, last_gcs_heartbeat_s)`` on the link's clock (the router);
    without it the GCS link-loss failsafe is off.
    """

    def __init__(
        self,
        store: MissionStore,
        params: ParamStore,
        home: Home,
        notify: Callable[[int, str], None],
        link_clock: Callable[[], tuple[float, float]] | None = None,
    ) -> None:
        register_params(params)
        self.params = params
        self.mission = store
        self.notify = notify
        self.link_clock = link_clock
        self.nav = Navigator(store, home, NavParams.from_params(params.get), notify)
        self.guidance = Guidance(guidance_limits(params.get))
        self.failsafes = FailsafeMonitor(params.get)
        self._target: GuidanceTarget | None = None
        self._guidance_fresh = True  # reset guidance before the next target is flown
        for prefix in _PARAM_PREFIXES:
            params.on_change(prefix, lambda name, value: self._params_changed())

    def _params_changed(self) -> None:
        self.nav.set_params(NavParams.from_params(self.params.get))
        self.guidance.set_limits(guidance_limits(self.params.get))

    # ------------------------------------------------------------------------------ the seam
    def handles(self, mode: FlightMode) -> bool:
        return mode in NAV_MODES

    def can_enter(self, mode: FlightMode, vehicle: Any) -> str | None:
        """Why ``mode`` cannot be entered now, or None."""
        if not self.handles(mode):
            return "not a navigator mode"
        if mode != FlightMode.AUTO_LAND and not vehicle.est.position_valid:
            return "no position estimate (GPS)"
        if mode == FlightMode.AUTO_MISSION and not self.mission.items:
            return "no mission uploaded"
        return None

    def enter(self, mode: FlightMode, vehicle: Any) -> None:
        state = nav_state(vehicle)
        landed = vehicle.landed_state == ON_GROUND
        self.nav.activate(mode, state, landed)
        self._guidance_fresh = True
        self._step_nav(vehicle)

    def setpoint(self, vehicle: Any) -> Setpoint:
        state = nav_state(vehicle)
        if self.nav.mode == FlightMode.POSCTL:
            m = vehicle.manual
            fresh = m is not None and vehicle.time_s - m.time_s <= self.params["COM_MANCTL_LOSS"]
            # Stale or no sticks: centred (hold position and altitude), as PX4 does.
            sticks = Sticks(m.pitch, m.roll, m.throttle, m.yaw) if fresh else Sticks()
            self.nav.set_sticks(sticks)
        target = self._target
        if target is None:
            # On the ground, waiting (for a takeoff, or the auto-disarm): motors at zero thrust.
            self._guidance_fresh = True
            return Setpoint((0.0, 0.0, state.euler_rad[2]), None, 0.0, None)
        if self._guidance_fresh:
            self.guidance.reset(state)
            self._guidance_fresh = False
        return self.guidance.step(state, target, vehicle.ts_s)

    def tick(self, vehicle: Any) -> None:
        if self.handles(vehicle.mode):
            if self.nav.mode != vehicle.mode:
                self.nav.activate(
                    vehicle.mode, nav_state(vehicle), vehicle.landed_state == ON_GROUND
                )
            self._step_nav(vehicle)
        elif self.nav.mode is not None:
            self.nav.deactivate()
            self._target = None
        self._failsafes(vehicle)

    # ------------------------------------------------------------------------------ commands
    def takeoff(self, vehicle: Any, alt_m: float | None) -> Any:
        """NAV_TAKEOFF: enter AUTO.TAKEOFF and climb to ``alt_m`` above home (None = param)."""
        res = vehicle.set_mode(FlightMode.AUTO_TAKEOFF)
        if res.ok:
            self.nav.takeoff(alt_m, nav_state(vehicle))
            self._step_nav(vehicle)
        return res

    def reposition(self, vehicle: Any, **kw: Any) -> Any:
        """DO_REPOSITION in geodetic form (see ``Navigator.reposition_global``), in AUTO.LOITER."""
        res = vehicle.set_mode(FlightMode.AUTO_LOITER)
        if res.ok:
            self.nav.reposition_global(**kw)
            self._step_nav(vehicle)
        return res

    def hold_here(self, vehicle: Any) -> None:
        """Stop where the vehicle can and hold there (a new AUTO.LOITER, e.g. ending a goto)."""
        self.nav.activate(
            FlightMode.AUTO_LOITER, nav_state(vehicle), vehicle.landed_state == ON_GROUND
        )
        self._step_nav(vehicle)

    # ------------------------------------------------------------------------------ internals
    def _step_nav(self, vehicle: Any) -> None:
        state = nav_state(vehicle)
        landed = vehicle.landed_state == ON_GROUND
        out = self.nav.step(state, landed, vehicle.armed, vehicle.time_s)
        if (self._target is None) != (out.target is None):
            self._guidance_fresh = True
        self._target = out.target
        # EXTENDED_SYS_STATE: the vehicle's land detector knows ON_GROUND/TAKEOFF/IN_AIR; the
        # navigator adds LANDING while it is descending to land.
        if out.phase == "landing" and vehicle.landed_state == IN_AIR:
            vehicle.landed_state = LANDING
        elif out.phase != "landing" and vehicle.landed_state == LANDING:
            vehicle.landed_state = IN_AIR
        if out.mode_request is not None and out.mode_request != vehicle.mode:
            vehicle.set_mode(out.mode_request)

    def _failsafes(self, vehicle: Any) -> None:
        if self.link_clock is not None:
            link_now, gcs_last = self.link_clock()
        else:
            link_now, gcs_last = 0.0, -math.inf
        events = self.failsafes.check(
            FailsafeInputs(
                now_s=vehicle.time_s,
                armed=vehicle.armed,
                in_air=vehicle.landed_state != ON_GROUND,
                link_now_s=link_now,
                gcs_last_heard_s=gcs_last,
                battery_remaining=vehicle.battery.remaining,
                rotor_speed_rad_s=vehicle.esc_rad_s,
                rotor_cmd_rad_s=tuple(vehicle.w_ref),
            )
        )
        for ev in events:
            self.notify(ev.severity, ev.text)
            if ev.mode is None:
                continue
            if ev.mode != vehicle.mode and not vehicle.set_mode(ev.mode).ok:
                vehicle.set_mode(FlightMode.AUTO_LAND)  # e.g. RTL without a position: land here
            # Reported until disarm or until the user picks a mode (set_mode clears it).
            vehicle.failsafe = ev.kind
