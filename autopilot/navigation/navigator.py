"""Navigator: the AUTO modes (TAKEOFF, LOITER, MISSION, RTL, LAND) and POSCTL.

Turns the mode the vehicle is in, the stored mission and the commands a ground station sends
(takeoff, land, goto, change speed) into a :class:`~autopilot.control.guidance.GuidanceTarget`
for the guidance loops. Pure: no MAVLink, no clock of its own; the vehicle calls :meth:`step`
at the guidance rate with the simulated time, the estimated state and whether the land
detector says the vehicle is on the ground.

Everything the navigator flies is a short *plan* of activities: ``takeoff`` (climb vertically
to an altitude), ``goto`` (fly to a point and altitude), ``wait`` (hold position for a time),
``land`` (descend at the landing speed until the land detector fires). A mission item becomes a
plan; when its plan is done the item is reached (MISSION_ITEM_REACHED) and the next item starts.

Positions are local NED from home (``autopilot.geo.Home``); altitudes are metres above home,
up-positive; yaw is radians; speeds m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.control.guidance import GuidanceTarget, NavState, wrap_pi
from autopilot.core import FlightMode
from autopilot.geo import Home
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore
from autopilot.navigation.params import NAV_PARAM_DEFS

_FOREVER = math.inf
#: Items that need the vehicle in the air (a takeoff comes first when it is on the ground).
_FLIGHT_ITEMS = frozenset({mi.NAV_WAYPOINT, mi.NAV_LOITER_TIME, mi.NAV_LOITER_UNLIM})


#: The modes the navigator flies.
NAV_MODES: frozenset[FlightMode] = frozenset(
    {
        FlightMode.AUTO_TAKEOFF,
        FlightMode.AUTO_LOITER,
        FlightMode.AUTO_MISSION,
        FlightMode.AUTO_RTL,
        FlightMode.AUTO_LAND,
        FlightMode.POSCTL,
        FlightMode.ORBIT,
    }
)

#: ORBIT_YAW_BEHAVIOUR values the orbit flies (4, RC controlled, needs sticks it has not got).
ORBIT_YAW_CENTRE, ORBIT_YAW_INITIAL, ORBIT_YAW_UNCONTROLLED, ORBIT_YAW_TANGENT = 0, 1, 2, 3
ORBIT_RADIUS_MIN_M, ORBIT_RADIUS_MAX_M = 1.0, 1000.0  # PX4: 1 m .. MC_ORBIT_RAD_MAX (1000 m)
ORBIT_DEFAULT_RADIUS_M, ORBIT_DEFAULT_SPEED_M_S = 10.0, 1.0
_ORBIT_LEAD_S = 0.5  # lag of the yaw loop behind a turning heading (see _orbit_target)
_ORBIT_RADIAL_LEAD_S = 0.1  # lag of the guided velocity's direction behind its command


@dataclass(frozen=True)
class Orbit:
    """A circle to fly: centre (local NED from home), altitude above home, signed radius
    (> 0 clockwise seen from above, < 0 counter-clockwise), tangential speed, yaw behaviour
    (ORBIT_YAW_*) and the heading held by ORBIT_YAW_INITIAL."""

    north_m: float
    east_m: float
    alt_m: float
    radius_m: float
    speed_m_s: float
    yaw_behaviour: int = ORBIT_YAW_CENTRE
    initial_yaw_rad: float = 0.0


@dataclass(frozen=True)
class NavParams:
    """Navigator settings (see NAV_PARAM_DEFS for the parameters they come from)."""

    takeoff_alt_m: float = 2.5
    rtl_return_alt_m: float = 30.0
    rtl_land_delay_s: float = 0.0
    acc_rad_m: float = 2.0
    alt_rad_m: float = 0.8
    cruise_m_s: float = 5.0
    vel_max_m_s: float = 12.0
    descend_m_s: float = 1.5
    land_speed_m_s: float = 0.7
    land_alt1_m: float = 5.0
    man_vel_m_s: float = 5.0
    man_z_vel_m_s: float = 2.0
    man_yaw_rate_rad_s: float = math.radians(90.0)

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> NavParams:
        """Read from a parameter getter (``ParamStore.get``)."""
        return cls(
            takeoff_alt_m=get("MIS_TAKEOFF_ALT"),
            rtl_return_alt_m=get("RTL_RETURN_ALT"),
            rtl_land_delay_s=get("RTL_LAND_DELAY"),
            acc_rad_m=get("NAV_ACC_RAD"),
            alt_rad_m=get("NAV_MC_ALT_RAD"),
            cruise_m_s=get("MPC_XY_CRUISE"),
            vel_max_m_s=get("MPC_XY_VEL_MAX"),
            descend_m_s=get("MPC_Z_V_AUTO_DN"),
            land_speed_m_s=get("MPC_LAND_SPEED"),
            land_alt1_m=get("MPC_LAND_ALT1"),
            man_vel_m_s=get("MPC_VEL_MANUAL"),
            man_z_vel_m_s=get("MPC_Z_VEL_MAX"),
            man_yaw_rate_rad_s=math.radians(get("MPC_MAN_Y_MAX")),
        )


@dataclass
class _Act:
    """One activity of a plan. ``None`` position/altitude fields are resolved when it starts."""

    kind: str  # "takeoff" | "goto" | "wait" | "land"
    north_m: float | None = None
    east_m: float | None = None
    alt_m: float | None = None
    yaw_rad: float | None = None
    radius_m: float | None = None
    duration_s: float = 0.0
    started_s: float | None = None
    arrived: bool = False
    orbit: Orbit | None = None


@dataclass(frozen=True)
class NavOutput:
    """What the vehicle does this step.

    ``target`` is None when the vehicle should stay on the ground with its motors at idle
    (landed, or waiting for a takeoff). ``phase`` feeds EXTENDED_SYS_STATE.landed_state:
    "idle" (on the ground), "takeoff", "in_air", "landing". ``mode_request`` asks the vehicle
    to switch mode (a finished AUTO.TAKEOFF continues in AUTO.LOITER, as PX4 does).
    """

    target: GuidanceTarget | None
    phase: str
    mode_request: FlightMode | None = None


@dataclass
class Sticks:
    """POSCTL sticks, normalised: pitch ``x`` (forward +), roll ``y`` (right +) and yaw ``r``
    in [-1, 1]; throttle ``z`` in [0, 1] with 0.5 = hold altitude."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.5
    r: float = 0.0


class Navigator:
    """AUTO modes and POSCTL (see the module docstring)."""

    def __init__(
        self,
        store: MissionStore,
        home: Home,
        params: NavParams | None = None,
        statustext: Callable[[int, str], None] | None = None,
    ) -> None:
        self.store = store
        self.home = home
        self.params = params or NavParams()
        self._say = statustext or (lambda severity, text: None)
        self.mode: FlightMode | None = None
        self._plan: list[_Act] = []
        self._hold: tuple[float, float, float, float] | None = None  # n, e, alt, yaw
        self._speed_m_s: float | None = None  # DO_CHANGE_SPEED / DO_REPOSITION override
        self._exec_seq: int | None = None  # mission item whose plan is loaded
        self._exec_version = -1
        self._jumps_left: dict[int, int] = {}
        self._mission_done = False
        self._sticks = Sticks()
        # rally points for RTL: () -> [(north_m, east_m), ...] from home (the runtime sets it)
        self.rally_points: Callable[[], list[tuple[float, float]]] | None = None
        self._stick_hold_xy: tuple[float, float] | None = None
        self._stick_hold_alt: float | None = None
        self._stick_yaw: float | None = None
        self._pending_mode: FlightMode | None = None
        self._last_phase = "idle"
        self._last_step_s: float | None = None
        self._dt_s = 0.0

    # ------------------------------------------------------------------------------ control
    def set_params(self, params: NavParams) -> None:
        self.params = params

    @property
    def speed_m_s(self) -> float:
        """Horizontal speed the AUTO modes fly at now (cruise or a DO_CHANGE_SPEED)."""
        s = self._speed_m_s if self._speed_m_s is not None else self.params.cruise_m_s
        return min(s, self.params.vel_max_m_s)

    def activate(self, mode: FlightMode, state: NavState, landed: bool) -> None:
        """Enter ``mode`` (one of NAV_MODES); the vehicle has already decided the switch is
        allowed."""
        if mode not in NAV_MODES:
            raise ValueError(f"{mode.label} is not a navigator mode")
        prev = self.mode
        self.mode = mode
        self._plan = []
        self._pending_mode = None
        here = self._stopping_point(state)
        yaw = state.euler_rad[2]
        if landed:
            self._hold = None
        elif not (
            mode == FlightMode.AUTO_LOITER
            and prev == FlightMode.AUTO_TAKEOFF
            and self._hold is not None
        ):
            # Hold where the vehicle can stop; after a takeoff, hold the takeoff altitude.
            self._hold = (*here, state.altitude_m, yaw)
        if mode == FlightMode.AUTO_TAKEOFF:
            self._plan = self._takeoff_plan(None, state, landed)
        elif mode == FlightMode.AUTO_LAND:
            self._plan = [] if landed else [_Act("land")]
        elif mode == FlightMode.AUTO_RTL:
            self._plan = [] if landed else self._rtl_plan(state)
        elif mode == FlightMode.AUTO_MISSION:
            self.store.mission_mode = 1
            if self.store.state == mi.STATE_COMPLETE:
                self.store.current = 0  # a finished mission starts again from the top
                self.store.state = mi.STATE_NOT_STARTED
            self._exec_seq = None  # (re)load the current item's plan on the next step
        elif mode == FlightMode.POSCTL:
            self._stick_hold_xy = here if not landed else None
            self._stick_hold_alt = None if landed else state.altitude_m
            self._stick_yaw = yaw
        if mode != FlightMode.AUTO_MISSION:
            self.store.mission_mode = 0
            if self.store.state == mi.STATE_ACTIVE:
                self.store.state = mi.STATE_PAUSED

    def deactivate(self) -> None:
        """The vehicle left the navigator's modes (MANUAL, OFFBOARD, ...)."""
        self.mode = None
        self._plan = []
        self.store.mission_mode = 0
        if self.store.state == mi.STATE_ACTIVE:
            self.store.state = mi.STATE_PAUSED

    def takeoff(self, alt_m: float | None, state: NavState) -> None:
        """NAV_TAKEOFF command: climb to ``alt_m`` above home (None/NaN = MIS_TAKEOFF_ALT)."""
        self.mode = FlightMode.AUTO_TAKEOFF
        self._plan = self._takeoff_plan(alt_m, state, False)

    def reposition(
        self,
        north_m: float | None,
        east_m: float | None,
        alt_m: float | None,
        yaw_rad: float | None = None,
        speed_m_s: float | None = None,
    ) -> None:
        """DO_REPOSITION: fly to a point (None keeps the current one) and hold there (LOITER)."""
        self.mode = FlightMode.AUTO_LOITER
        if speed_m_s is not None and speed_m_s > 0:
            self._speed_m_s = speed_m_s
        self._plan = [_Act("goto", north_m, east_m, alt_m, yaw_rad)]
        self.store.mission_mode = 0

    def reposition_global(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        amsl: bool,
        yaw_rad: float,
        speed_m_s: float,
    ) -> None:
        """DO_REPOSITION in geodetic form: NaN fields mean "keep"; ``amsl`` picks the datum."""
        n = e = None
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            n, e, _ = self.home.geodetic_to_ned(lat_deg, lon_deg, self.home.alt_amsl_m)
        alt = None
        if math.isfinite(alt_m):
            alt = alt_m - self.home.alt_amsl_m if amsl else alt_m
        yaw = yaw_rad if math.isfinite(yaw_rad) else None
        speed = speed_m_s if math.isfinite(speed_m_s) and speed_m_s > 0 else None
        self.reposition(n, e, alt, yaw, speed)

    def orbit(self, orbit: Orbit) -> None:
        """DO_ORBIT: fly the circle until the mode changes (ORBIT; the caller checked it)."""
        self.mode = FlightMode.ORBIT
        self._plan = [_Act("orbit", orbit.north_m, orbit.east_m, orbit.alt_m, orbit=orbit)]
        self.store.mission_mode = 0

    @property
    def current_orbit(self) -> Orbit | None:
        """The circle being flown (ORBIT_EXECUTION_STATUS), or None."""
        if self.mode != FlightMode.ORBIT or not self._plan or self._plan[0].kind != "orbit":
            return None
        return self._plan[0].orbit

    def change_speed(self, speed_m_s: float) -> bool:
        """DO_CHANGE_SPEED: new horizontal speed (-1 = back to cruise); False if invalid."""
        if speed_m_s == -1.0:
            self._speed_m_s = None
            return True
        if not (math.isfinite(speed_m_s) and speed_m_s > 0):
            return False
        self._speed_m_s = min(speed_m_s, self.params.vel_max_m_s)
        return True

    def set_sticks(self, sticks: Sticks) -> None:
        """POSCTL stick input (from MANUAL_CONTROL), already normalised by the vehicle."""
        self._sticks = sticks

    @property
    def phase(self) -> str:
        return self._last_phase

    # ------------------------------------------------------------------------------ step
    def step(self, state: NavState, landed: bool, armed: bool, now_s: float) -> NavOutput:
        """One navigator step; ``now_s`` is simulated time in seconds."""
        dt = 0.0 if self._last_step_s is None else max(0.0, now_s - self._last_step_s)
        self._last_step_s = now_s
        self._dt_s = min(dt, 0.1)
        if self.mode is None or not armed:
            self._last_phase = "idle" if landed else "in_air"
            return NavOutput(None if landed else self._hold_target(state), self._last_phase)
        if self.mode == FlightMode.POSCTL:
            out = self._posctl(state, landed, now_s)
        elif self.mode == FlightMode.AUTO_MISSION:
            out = self._mission(state, landed, now_s)
        else:
            target, done = self._run_plan(state, landed, now_s)
            request = None
            if done and self.mode == FlightMode.AUTO_TAKEOFF:
                request = FlightMode.AUTO_LOITER
                self._say(6, "Takeoff complete, holding")
            out = NavOutput(target, self._phase(target, landed), request)
        self._last_phase = out.phase
        return out

    # ------------------------------------------------------------------------------ plans
    def _takeoff_plan(self, alt_m: float | None, state: NavState, landed: bool) -> list[_Act]:
        """Climb to the takeoff altitude; nothing to do (hold) if already at or above it."""
        act = self._takeoff_act(alt_m, state)
        if not landed and state.altitude_m >= act.alt_m - self.params.alt_rad_m:
            return []  # PX4: a takeoff in the air just holds; never descend to "take off"
        return [act]

    def _takeoff_act(self, alt_m: float | None, state: NavState) -> _Act:
        alt = alt_m if alt_m is not None and math.isfinite(alt_m) else self.params.takeoff_alt_m
        alt = max(alt, 1.0)  # below a metre the landing gear would still touch: not a takeoff
        return _Act("takeoff", alt_m=alt)

    def _rtl_plan(self, state: NavState) -> list[_Act]:
        p = self.params
        alt = max(state.altitude_m, p.rtl_return_alt_m)
        plan = []
        if state.altitude_m < p.rtl_return_alt_m - p.alt_rad_m:
            plan.append(_Act("goto", None, None, alt, radius_m=1e9))  # climb first, in place
        # PX4's RTL_TYPE 0: the nearest of home and the rally points (issue 14)
        dest, where = (0.0, 0.0), "home"
        n0, e0 = state.position_ned_m[0], state.position_ned_m[1]
        for i, (rn, re_) in enumerate(self.rally_points() if self.rally_points else ()):
            if math.hypot(rn - n0, re_ - e0) < math.hypot(dest[0] - n0, dest[1] - e0):
                dest, where = (rn, re_), f"rally point {i + 1}"
        plan.append(_Act("goto", dest[0], dest[1], alt))
        if p.rtl_land_delay_s > 0:
            plan.append(_Act("wait", dest[0], dest[1], alt, duration_s=p.rtl_land_delay_s))
        plan.append(_Act("land", dest[0], dest[1]))
        self._say(4, f"RTL: return to {where} at {alt:.0f} m, then land")
        return plan

    def _stopping_point(self, state: NavState) -> tuple[float, float]:
        """Where the vehicle comes to rest if it brakes now (so a hold does not turn back)."""
        vn, ve = state.velocity_ned_m_s[0], state.velocity_ned_m_s[1]
        v = math.hypot(vn, ve)
        d = v * v / (2.0 * 2.5) if v > 0.2 else 0.0
        n, e = state.position_ned_m[0], state.position_ned_m[1]
        if v > 0.2:
            n, e = n + vn / v * d, e + ve / v * d
        return n, e

    def _resolve(self, act: _Act, state: NavState, now_s: float) -> None:
        hold = self._hold
        if act.north_m is None:
            if act.kind in ("goto", "wait", "land") and hold is not None:
                act.north_m, act.east_m = hold[0], hold[1]
            else:
                act.north_m, act.east_m = state.position_ned_m[0], state.position_ned_m[1]
        if act.alt_m is None and act.kind != "land":
            act.alt_m = hold[2] if hold is not None else state.altitude_m
        if act.yaw_rad is None and act.kind in ("wait", "land", "takeoff"):
            act.yaw_rad = hold[3] if hold is not None else state.euler_rad[2]
        act.started_s = now_s

    def _run_plan(self, state: NavState, landed: bool, now_s: float):
        """Advance the plan; returns (target, plan_finished)."""
        while self._plan:
            act = self._plan[0]
            if act.started_s is None:
                self._resolve(act, state, now_s)
            target, done = self._act_step(act, state, landed, now_s)
            if not done:
                return target, False
            self._plan.pop(0)
            if act.kind == "land":
                self._hold = None
            else:
                yaw = act.yaw_rad if act.yaw_rad is not None else state.euler_rad[2]
                self._hold = (act.north_m, act.east_m, act.alt_m, yaw)  # type: ignore[assignment]
        if landed and self._hold is None:
            return None, True
        return self._hold_target(state), True

    def _act_step(self, act: _Act, state: NavState, landed: bool, now_s: float):
        p = self.params
        n, e = state.position_ned_m[0], state.position_ned_m[1]
        h = state.altitude_m
        if act.kind == "takeoff":
            tgt = GuidanceTarget(act.north_m, act.east_m, altitude_m=act.alt_m, yaw_rad=act.yaw_rad)
            return tgt, abs(act.alt_m - h) < min(p.alt_rad_m, 0.1 * act.alt_m + 0.2)
        if act.kind == "goto":
            dn, de = act.north_m - n, act.east_m - e
            dist = math.hypot(dn, de)
            radius = act.radius_m if act.radius_m is not None else p.acc_rad_m
            # Head for the waypoint while far from it; near it keep the heading (or the
            # item's yaw) so the vehicle does not spin over the point.
            yaw = act.yaw_rad
            if yaw is None and dist > max(2.0 * radius, 3.0):
                yaw = math.atan2(de, dn)
            tgt = GuidanceTarget(
                act.north_m, act.east_m, speed_m_s=self.speed_m_s, altitude_m=act.alt_m, yaw_rad=yaw
            )
            if yaw is not None and act.yaw_rad is None and dist <= max(2.0 * radius, 3.0):
                act.yaw_rad = yaw
            arrived = dist <= radius and abs(act.alt_m - h) <= p.alt_rad_m
            if arrived and act.yaw_rad is None:
                act.yaw_rad = state.euler_rad[2]
            return tgt, arrived
        if act.kind == "orbit":
            return self._orbit_target(act.orbit, state), False
        if act.kind == "wait":
            tgt = GuidanceTarget(act.north_m, act.east_m, altitude_m=act.alt_m, yaw_rad=act.yaw_rad)
            return tgt, now_s - act.started_s >= act.duration_s
        if act.kind == "land":
            if landed:
                return None, True
            climb = -(p.descend_m_s if h > p.land_alt1_m else p.land_speed_m_s)
            tgt = GuidanceTarget(act.north_m, act.east_m, climb_m_s=climb, yaw_rad=act.yaw_rad)
            return tgt, False
        raise ValueError(f"unknown activity {act.kind!r}")

    def _orbit_target(self, o: Orbit, state: NavState) -> GuidanceTarget:
        """Velocity along the circle plus a radial correction onto it (PX4's orbit flight task:
        a vehicle off the circle first flies to it, radially, at the cruise speed)."""
        rn, re_ = state.position_ned_m[0] - o.north_m, state.position_ned_m[1] - o.east_m
        d = math.hypot(rn, re_)
        if d > 0.1:
            un, ue = rn / d, re_ / d
        else:  # on the centre: leave along the heading
            un, ue = math.cos(state.euler_rad[2]), math.sin(state.euler_rad[2])
        sgn = 1.0 if o.radius_m > 0 else -1.0
        tn, te = -ue * sgn, un * sgn  # clockwise (seen from above, north up) for a radius > 0
        err = d - abs(o.radius_m)
        approach = max(self.speed_m_s, o.speed_m_s)
        # Tangential speed in full within 1 m of the circle, none beyond 5 m (approach first).
        v_tan = o.speed_m_s * max(0.0, min(1.0, 1.0 - (abs(err) - 1.0) / 4.0))
        # Radial: P onto the circle, plus the lead the turn needs: the velocity the guidance
        # flies lags the command's direction by ~0.1 s of its turn rate v / R (measured: the
        # vehicle sat 0.5 m off a 3 m/s, 8 m circle without the right lead).
        lead_m_s = _ORBIT_RADIAL_LEAD_S * v_tan**2 / abs(o.radius_m)
        v_rad = -max(-approach, min(approach, 1.0 * err + lead_m_s))
        vn, ve = tn * v_tan + un * v_rad, te * v_tan + ue * v_rad
        # The heading of the centre-facing and tangent behaviours turns at v / R: aim it the
        # same lead ahead, or the yaw loop trails it by ~10 deg.
        lead = sgn * _ORBIT_LEAD_S * v_tan / abs(o.radius_m)
        if o.yaw_behaviour == ORBIT_YAW_CENTRE:
            yaw = wrap_pi(math.atan2(-re_, -rn) + lead) if d > 0.5 else None
        elif o.yaw_behaviour == ORBIT_YAW_INITIAL:
            yaw = o.initial_yaw_rad
        elif o.yaw_behaviour == ORBIT_YAW_TANGENT:
            yaw = wrap_pi(math.atan2(te, tn) + lead)
        else:
            yaw = None  # uncontrolled: the yaw reference stays where it is
        return GuidanceTarget(velocity_ne_m_s=(vn, ve), altitude_m=o.alt_m, yaw_rad=yaw)

    def _hold_target(self, state: NavState) -> GuidanceTarget:
        if self._hold is None:
            n, e = self._stopping_point(state)
            self._hold = (n, e, state.altitude_m, state.euler_rad[2])
        n, e, alt, yaw = self._hold
        return GuidanceTarget(n, e, altitude_m=alt, yaw_rad=yaw)

    def _phase(self, target: GuidanceTarget | None, landed: bool) -> str:
        if target is None:
            return "idle"
        act = self._plan[0] if self._plan else None
        if act is not None and act.kind == "land":
            return "landing"
        if act is not None and act.kind == "takeoff":
            return "takeoff"
        return "in_air"

    # ------------------------------------------------------------------------------ mission
    def _item_plan(self, item: MissionItem, state: NavState, landed: bool) -> list[_Act]:
        """The activities one mission item stands for ([] = done at once)."""
        cmd = item.command
        pos = self._item_position(item)
        if cmd == mi.NAV_TAKEOFF:
            alt = pos[2] if item.z > 0 else None
            if landed or state.altitude_m < (alt or self.params.takeoff_alt_m) - 0.5:
                return [self._takeoff_act(alt, state)]
            return []
        if cmd == mi.NAV_WAYPOINT:
            radius = item.param2 if item.param2 > 0 else None  # NaN > 0 is False
            yaw = math.radians(item.param4) if math.isfinite(item.param4) else None
            hold = item.param1 if math.isfinite(item.param1) and item.param1 > 0 else 0.0
            plan = [_Act("goto", pos[0], pos[1], pos[2], yaw, radius)]
            if hold > 0:
                plan.append(_Act("wait", pos[0], pos[1], pos[2], duration_s=hold))
            return plan
        if cmd in (mi.NAV_LOITER_TIME, mi.NAV_LOITER_UNLIM):
            duration = item.param1 if cmd == mi.NAV_LOITER_TIME else _FOREVER
            return [
                _Act("goto", pos[0], pos[1], pos[2]),
                _Act("wait", pos[0], pos[1], pos[2], duration_s=duration),
            ]
        if cmd == mi.NAV_DELAY:
            return [_Act("wait", duration_s=item.param1)]
        if cmd == mi.NAV_LAND:
            plan = []
            if item.has_position:
                plan.append(_Act("goto", pos[0], pos[1], None))
            plan.append(_Act("land", pos[0], pos[1]))
            return plan
        if cmd == mi.NAV_RETURN_TO_LAUNCH:
            return self._rtl_plan(state)
        if cmd == mi.DO_LAND_START:
            return []  # a marker: the landing sequence follows it
        if cmd == mi.DO_CHANGE_SPEED:
            if item.param2 > 0 or item.param2 == -1.0:
                self.change_speed(item.param2)
            return []
        raise ValueError(f"mission item {item.seq}: command {cmd} is not executable")

    def _item_position(self, item: MissionItem) -> tuple[float | None, float | None, float | None]:
        """Local (north, east, altitude above home) of an item; None = "here"."""
        n = e = None
        if item.has_position:
            n, e, _ = self.home.geodetic_to_ned(item.lat_deg, item.lon_deg, self.home.alt_amsl_m)
        alt: float | None = item.z
        if item.frame in mi.AMSL_FRAMES:
            alt = item.z - self.home.alt_amsl_m
        if item.command in (mi.NAV_LAND, mi.NAV_DELAY):
            alt = None
        return n, e, alt

    def _restart_mission_state(self) -> None:
        self._jumps_left = {
            it.seq: int(it.param2) for it in self.store.items if it.command == mi.DO_JUMP
        }
        self._exec_version = self.store.version

    def _load_current(self, state: NavState, landed: bool) -> bool:
        """Load the plan of the current item, following DO_JUMPs; False if the mission ended."""
        items = self.store.items
        for _ in range(2 * len(items) + 2):  # a DO_JUMP chain with no NAV item ends here
            seq = self.store.current
            if seq >= len(items):
                return False
            item = items[seq]
            if item.command == mi.DO_JUMP:
                left = self._jumps_left.get(seq, 0)
                if left == -1 or left > 0:
                    if left > 0:
                        self._jumps_left[seq] = left - 1
                    self.store.current = int(item.param1)
                else:
                    self.store.current = seq + 1
                continue
            plan = self._item_plan(item, state, landed)
            if landed and item.command in _FLIGHT_ITEMS:
                # PX4 takes off to MIS_TAKEOFF_ALT before flying to a point from the ground
                # (a mission without a takeoff item, or resumed after a landing).
                self._say(5, f"Mission: takeoff to {self.params.takeoff_alt_m:.1f} m first")
                plan = [self._takeoff_act(None, state), *plan]
            self._plan = plan
            self._exec_seq = seq
            return True
        self._say(3, "Mission: DO_JUMP loop without a navigation item, holding")
        return False

    def _finish_item(self, seq: int) -> None:
        item = self.store.items[seq]
        if item.command not in (mi.DO_CHANGE_SPEED, mi.DO_JUMP, mi.DO_LAND_START):
            self.store.reached.append(seq)
        self.store.current = seq + 1

    def _mission(self, state: NavState, landed: bool, now_s: float) -> NavOutput:
        s = self.store
        if not s.items:
            if s.state != mi.STATE_NO_MISSION:
                s.state = mi.STATE_NO_MISSION
            target = None if landed else self._hold_target(state)
            return NavOutput(target, "idle" if target is None else "in_air")
        if s.version != self._exec_version:
            self._restart_mission_state()
            self._exec_seq = None
            self._mission_done = False
        if s.state == mi.STATE_COMPLETE:
            target = None if landed else self._hold_target(state)
            return NavOutput(target, "idle" if target is None else "in_air")
        if self._exec_seq != s.current:
            if s.current == 0 and s.state != mi.STATE_ACTIVE:
                self._restart_mission_state()
            if not self._load_current(state, landed):
                return self._mission_complete(state, landed)
        s.state = mi.STATE_ACTIVE
        for _ in range(2 * len(s.items) + 2):
            target, done = self._run_plan(state, landed, now_s)
            if not done:
                return NavOutput(target, self._phase(target, landed))
            seq = self._exec_seq if self._exec_seq is not None else s.current
            self._finish_item(seq)
            if not self._load_current(state, landed):
                return self._mission_complete(state, landed)
        target = None if landed else self._hold_target(state)
        return NavOutput(target, "idle" if target is None else "in_air")

    def _mission_complete(self, state: NavState, landed: bool) -> NavOutput:
        s = self.store
        s.current = max(0, len(s.items) - 1)
        self._exec_seq = s.current
        if s.state != mi.STATE_COMPLETE:
            s.state = mi.STATE_COMPLETE
            self._say(6, "Mission finished" + (", landed" if landed else ", holding position"))
        target = None if landed else self._hold_target(state)
        return NavOutput(target, "idle" if target is None else "in_air")

    # ------------------------------------------------------------------------------ POSCTL
    def _posctl(self, state: NavState, landed: bool, now_s: float) -> NavOutput:
        p = self.params
        st = self._sticks
        dead = 0.05
        x = st.x if abs(st.x) > dead else 0.0
        y = st.y if abs(st.y) > dead else 0.0
        dz = st.z - 0.5 if abs(st.z - 0.5) > dead else 0.0
        r = st.r if abs(st.r) > dead else 0.0
        if landed and dz <= 0.0:
            self._stick_hold_xy = None
            self._stick_hold_alt = None
            self._stick_yaw = state.euler_rad[2]
            return NavOutput(None, "idle")
        yaw = self._stick_yaw if self._stick_yaw is not None else state.euler_rad[2]
        yaw = wrap_pi(yaw + r * p.man_yaw_rate_rad_s * self._dt_s)
        self._stick_yaw = yaw
        if x == 0.0 and y == 0.0:
            if self._stick_hold_xy is None:
                self._stick_hold_xy = self._stopping_point(state)
            n, e = self._stick_hold_xy
            horiz = {"north_m": n, "east_m": e}
        else:
            self._stick_hold_xy = None
            c, s = math.cos(state.euler_rad[2]), math.sin(state.euler_rad[2])
            vf, vr = x * p.man_vel_m_s, y * p.man_vel_m_s
            horiz = {"velocity_ne_m_s": (c * vf - s * vr, s * vf + c * vr)}
        if dz == 0.0:
            if self._stick_hold_alt is None:
                self._stick_hold_alt = state.altitude_m
            vert = {"altitude_m": self._stick_hold_alt}
        else:
            self._stick_hold_alt = None
            vert = {"climb_m_s": 2.0 * dz * p.man_z_vel_m_s}
        tgt = GuidanceTarget(**horiz, **vert, yaw_rad=yaw)
        return NavOutput(tgt, "takeoff" if landed else "in_air")


__all__ = [
    "NAV_MODES",
    "NAV_PARAM_DEFS",
    "NavOutput",
    "NavParams",
    "Navigator",
    "Orbit",
    "Sticks",
]
