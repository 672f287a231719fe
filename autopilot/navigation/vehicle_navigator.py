"""The vehicle's navigator: AUTO modes and POSCTL (Navigator + Guidance) and the failsafes.

:class:`VehicleNavigator` implements the seam ``autopilot.navigation.seam.NavigatorSeam``
(``handles``, ``can_enter``, ``enter``, ``setpoint``, ``tick``). The vehicle calls ``setpoint``
every control sample (guidance runs at the control rate, 100 Hz by default) and ``tick`` at its
slow rate (20 Hz: the navigator's mission logic, mode requests and the failsafe monitor). It
reads a frozen :class:`~autopilot.navigation.seam.VehicleStatus` and answers with a
:class:`~autopilot.navigation.seam.NavOutput` (the LANDING state, mode requests, failsafes),
which the vehicle applies: it never writes the vehicle.

No MAVLink here: the commands that drive it (takeoff, land, goto, mission start) are mapped in
``autopilot/mavlink/nav_commands.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.control import Setpoint
from autopilot.control.guidance import Guidance, GuidanceLimits, GuidanceTarget
from autopilot.core import FlightMode, LandedState
from autopilot.failsafe import FailsafeInputs, FailsafeMonitor
from autopilot.geo import Home
from autopilot.navigation.mission_items import MissionStore
from autopilot.navigation.navigator import NAV_MODES, Navigator, NavParams, Orbit, Sticks
from autopilot.navigation.params import register_params
from autopilot.navigation.seam import NOTHING, ModeRequest, NavOutput, VehicleStatus
from autopilot.parameters import ParamStore

ON_GROUND = LandedState.ON_GROUND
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
        # the DO_ORBIT being accepted: ORBIT is entered by that command only, as in PX4
        self.orbit_pending: Orbit | None = None
        for prefix in _PARAM_PREFIXES:
            params.on_change(prefix, lambda name, value: self._params_changed())

    def _params_changed(self) -> None:
        self.nav.set_params(NavParams.from_params(self.params.get))
        self.guidance.set_limits(guidance_limits(self.params.get))

    # ------------------------------------------------------------------------------ the seam
    def handles(self, mode: FlightMode) -> bool:
        return mode in NAV_MODES

    def can_enter(self, mode: FlightMode, status: VehicleStatus) -> str | None:
        """Why ``mode`` cannot be entered now, or None."""
        if not self.handles(mode):
            return "not a navigator mode"
        if mode != FlightMode.AUTO_LAND and not status.position_valid:
            return "no position estimate (GPS)"
        if mode == FlightMode.AUTO_MISSION and not self.mission.items:
            return "no mission uploaded"
        if mode == FlightMode.ORBIT and self.orbit_pending is None:
            return "Orbit is entered with MAV_CMD_DO_ORBIT (it needs a centre and a radius)"
        if mode == FlightMode.ORBIT and status.landed_state == ON_GROUND:
            return "take off first"
        return None

    def enter(self, mode: FlightMode, status: VehicleStatus) -> NavOutput:
        self.nav.activate(mode, status.state, status.landed_state == ON_GROUND)
        self._guidance_fresh = True
        return self._step_nav(status)

    def setpoint(self, status: VehicleStatus) -> Setpoint:
        state = status.state
        if self.nav.mode == FlightMode.POSCTL:
            m = status.sticks
            fresh = (
                m is not None
                and status.time_s - status.sticks_time_s <= self.params["COM_MANCTL_LOSS"]
            )
            # Stale or no sticks: centred (hold position and altitude), as PX4 does.
            self.nav.set_sticks(m if fresh and m is not None else Sticks())
        target = self._target
        if target is None:
            # On the ground, waiting (for a takeoff, or the auto-disarm): motors at zero thrust.
            self._guidance_fresh = True
            return Setpoint((0.0, 0.0, state.euler_rad[2]), None, 0.0, None)
        if self._guidance_fresh:
            self.guidance.reset(state)
            self._guidance_fresh = False
        return self.guidance.step(state, target, status.ts_s)

    def tick(self, status: VehicleStatus) -> NavOutput:
        out = NOTHING
        if self.handles(status.mode):
            if self.nav.mode != status.mode:
                self.nav.activate(status.mode, status.state, status.landed_state == ON_GROUND)
            out = self._step_nav(status)
        elif self.nav.mode is not None:
            self.nav.deactivate()
            self._target = None
        failsafes = self._failsafes(status)
        if failsafes:
            out = NavOutput(out.landing, out.requests + failsafes)
        return out

    # ------------------------------------------------------------------------------ commands
    # Each is called once the vehicle is in the command's mode (AUTO.TAKEOFF, AUTO.LOITER):
    # the command handler asks the vehicle for the mode, then gives the navigator its target.
    def takeoff(self, status: VehicleStatus, alt_m: float | None) -> NavOutput:
        """NAV_TAKEOFF in AUTO.TAKEOFF: climb to ``alt_m`` above home (None = param)."""
        self.nav.takeoff(alt_m, status.state)
        return self._step_nav(status)

    def reposition(
        self,
        status: VehicleStatus,
        *,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        amsl: bool,
        yaw_rad: float,
        speed_m_s: float,
    ) -> NavOutput:
        """DO_REPOSITION in geodetic form (see ``Navigator.reposition_global``), in AUTO.LOITER."""
        self.nav.reposition_global(lat_deg, lon_deg, alt_m, amsl, yaw_rad, speed_m_s)
        return self._step_nav(status)

    def orbit(self, status: VehicleStatus, orbit: Orbit) -> NavOutput:
        """DO_ORBIT in ORBIT: fly ``orbit`` (the command handler set ``orbit_pending`` so that
        ORBIT could be entered)."""
        self.nav.orbit(orbit)
        return self._step_nav(status)

    def hold_here(self, status: VehicleStatus) -> NavOutput:
        """Stop where the vehicle can and hold there (a new AUTO.LOITER, e.g. ending a goto)."""
        self.nav.activate(FlightMode.AUTO_LOITER, status.state, status.landed_state == ON_GROUND)
        return self._step_nav(status)

    # ------------------------------------------------------------------------------ internals
    def _step_nav(self, status: VehicleStatus) -> NavOutput:
        landed = status.landed_state == ON_GROUND
        out = self.nav.step(status.state, landed, status.armed, status.time_s)
        if (self._target is None) != (out.target is None):
            self._guidance_fresh = True
        self._target = out.target
        # EXTENDED_SYS_STATE: the vehicle's land detector knows ON_GROUND/TAKEOFF/IN_AIR; the
        # navigator adds LANDING while it is descending to land.
        requests = () if out.mode_request is None else (ModeRequest(out.mode_request),)
        return NavOutput(out.phase == "landing", requests)

    def _failsafes(self, status: VehicleStatus) -> tuple[ModeRequest, ...]:
        if self.link_clock is not None:
            link_now, gcs_last = self.link_clock()
        else:
            link_now, gcs_last = 0.0, -math.inf
        events = self.failsafes.check(
            FailsafeInputs(
                now_s=status.time_s,
                armed=status.armed,
                in_air=status.landed_state != ON_GROUND,
                link_now_s=link_now,
                gcs_last_heard_s=gcs_last,
                battery_remaining=status.battery_remaining,
                rotor_speed_rad_s=status.rotor_speed_rad_s,
                rotor_cmd_rad_s=status.rotor_cmd_rad_s,
            )
        )
        # the vehicle tells the user and switches, in this order (fallback e.g. RTL without a
        # position: land here)
        return tuple(
            ModeRequest(notice=(ev.severity, ev.text))
            if ev.mode is None
            else ModeRequest(ev.mode, FlightMode.AUTO_LAND, ev.kind, (ev.severity, ev.text))
            for ev in events
        )
