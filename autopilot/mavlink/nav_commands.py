"""MAVLink glue of the missions package: mission service, navigation commands, standard modes.

:func:`install` hooks everything into a running vehicle and router:

- ``MissionService``: the mission protocol (``mission.py``) as a router service, sending
  MISSION_CURRENT / MISSION_ITEM_REACHED as the navigator flies.
- Commands (COMMAND_LONG and COMMAND_INT), answered with PX4's results:
  NAV_TAKEOFF (p7 = altitude AMSL, NaN = MIS_TAKEOFF_ALT), NAV_LAND, NAV_RETURN_TO_LAUNCH,
  DO_REPOSITION (p1 speed, p4 yaw in radians as PX4 reads it and MAVSDK sends it, lat/lon/alt;
  NaN = keep), DO_CHANGE_SPEED (p2 m/s),
  MISSION_START (p1 first item), DO_SET_MISSION_CURRENT (p1 seq), DO_PAUSE_CONTINUE
  (p1 0 = hold, 1 = continue the mission).
- ``StandardModesService`` (AVAILABLE_MODES, CURRENT_MODE, DO_SET_STANDARD_MODE).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from autopilot.core import FlightMode, LandedState, Outcome, Severity
from autopilot.mavlink import modes as md
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, DENIED, FAILED, UNSUPPORTED, Command, Result
from autopilot.mavlink.mission import MissionProtocol
from autopilot.mavlink.standard_modes import StandardModesService
from autopilot.mavlink.vocabulary import MAV_RESULT
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionStore
from autopilot.navigation.navigator import (
    ORBIT_DEFAULT_RADIUS_M,
    ORBIT_DEFAULT_SPEED_M_S,
    ORBIT_RADIUS_MAX_M,
    ORBIT_RADIUS_MIN_M,
    ORBIT_YAW_CENTRE,
    Orbit,
)
from autopilot.navigation.vehicle_navigator import VehicleNavigator

_AMSL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}
INT32_MAX = 2**31 - 1


class MissionService:
    """:class:`MissionProtocol` behind the router's service shape.

    ``clock()`` gives the time its retries and timeouts run on. The runtime passes the wall
    clock: the peers' own protocol timers run on the wall clock whatever the simulation
    speed-up, and at ``--speedup max`` simulated seconds pass in milliseconds.
    """

    def __init__(self, router: Any, protocol: MissionProtocol, clock: Callable[[], float]):
        self.router = router
        self.protocol = protocol
        self.clock = clock
        if hasattr(router, "on_peer_expired"):
            router.on_peer_expired.append(protocol.forget)

    def handle(self, msg: Any, peer: Any) -> bool:
        out = self.protocol.handle(msg, peer, self.clock())
        if out is None:
            return False
        self._send(out)
        return True

    def tick(self, now_s: float) -> None:
        self._send(self.protocol.tick(self.clock()))

    def _send(self, out: list) -> None:
        for msg, peer in out:
            self.router.send(msg, peer)


class GcsLinkWatch:
    """When (on ``clock``) the router last heard a ground-station HEARTBEAT.

    The router records GCS heartbeats on the simulated clock; link loss is a wall-clock
    matter (a ground station beats once a wall second), so this service notes the wall time
    at which the router's record changed. Resolution: one services tick (10 ms simulated).
    """

    def __init__(self, router: Any, clock: Callable[[], float]) -> None:
        self.router = router
        self.clock = clock
        self._seen = router.last_gcs_heartbeat_s
        self.last_heard_s = -math.inf

    def handle(self, msg: Any, peer: Any) -> bool:
        return False

    def tick(self, now_s: float) -> None:
        seen = self.router.last_gcs_heartbeat_s
        if seen != self._seen:
            self._seen = seen
            self.last_heard_s = self.clock()

    def link_clock(self) -> tuple[float, float]:
        return self.clock(), self.last_heard_s


def _result(res: Outcome) -> Result:
    """The vehicle's Outcome as a command Result."""
    return Result(MAV_RESULT[res.code], text=res.text)


class NavCommands:
    """Handlers for the navigation commands (registered by :func:`install`)."""

    def __init__(self, vehicle: Any, navigator: VehicleNavigator, protocol: MissionProtocol):
        self.vehicle = vehicle
        self.navigator = navigator
        self.protocol = protocol

    def register(self, commands: Any) -> None:
        commands.register(M.MAV_CMD_NAV_TAKEOFF, self.takeoff)
        commands.register(M.MAV_CMD_NAV_LAND, self.land)
        commands.register(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, self.rtl)
        commands.register(M.MAV_CMD_DO_REPOSITION, self.reposition)
        commands.register(M.MAV_CMD_DO_CHANGE_SPEED, self.change_speed)
        commands.register(M.MAV_CMD_MISSION_START, self.mission_start)
        commands.register(M.MAV_CMD_DO_SET_MISSION_CURRENT, self.set_mission_current)
        commands.register(M.MAV_CMD_DO_PAUSE_CONTINUE, self.pause_continue)
        commands.register(M.MAV_CMD_DO_ORBIT, self.orbit)
        commands.register(M.MAV_CMD_DO_LAND_START, self.land_start)
        self._set_mode = commands.handlers.get(M.MAV_CMD_DO_SET_MODE)
        commands.register(M.MAV_CMD_DO_SET_MODE, self.set_mode)

    def set_mode(self, cmd: Command, peer: Any) -> Result:
        """DO_SET_MODE: AUTO.LOITER while already in AUTO.LOITER means "stop here".

        MAVSDK's ``hold()`` during a ``goto_location`` (which PX4 flies in AUTO.LOITER) sends
        it; the vehicle's own handler treats a same-mode request as done. Everything else goes
        to the vehicle's handler.
        """
        hold = md.px4_code(FlightMode.AUTO_LOITER)
        base = cmd.p(1) if cmd.given(1) else 0.0
        requested = (cmd.p(2), cmd.p(3)) if cmd.given(2) and cmd.given(3) else None
        if (
            self.vehicle.mode == FlightMode.AUTO_LOITER
            and int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            and requested == hold
        ):
            v = self.vehicle
            v.apply_nav(self.navigator.hold_here(v.nav_status()))
            return Result(ACCEPTED)
        if self._set_mode is None:
            return Result(DENIED, text="DO_SET_MODE not available")
        return self._set_mode(cmd, peer)

    # ------------------------------------------------------------------------------------------
    def takeoff(self, cmd: Command, peer: Any) -> Result:
        v = self.vehicle
        if not v.armed:
            return Result(DENIED, text="takeoff refused: arm first")
        alt = None
        if cmd.given(7):
            # PX4 reads NAV_TAKEOFF param7 as AMSL (COMMAND_INT: per its frame).
            amsl = cmd.frame is None or cmd.frame in _AMSL_FRAMES
            alt = cmd.p(7) - v.home.alt_amsl_m if amsl else cmd.p(7)
            if not 1.0 <= alt <= 1000.0:
                return Result(DENIED, text=f"takeoff refused: altitude {alt:.1f} m above home")
        nav = self.navigator
        return _result(v.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: nav.takeoff(s, alt)))

    def land(self, cmd: Command, peer: Any) -> Result:
        return _result(self.vehicle.set_mode(FlightMode.AUTO_LAND))

    def rtl(self, cmd: Command, peer: Any) -> Result:
        return _result(self.vehicle.set_mode(FlightMode.AUTO_RTL))

    def reposition(self, cmd: Command, peer: Any) -> Result:
        v = self.vehicle
        if not v.armed or v.landed_state == LandedState.ON_GROUND:
            return Result(DENIED, text="reposition refused: take off first")
        if cmd.is_int:
            # COMMAND_INT has no NaN for x/y: INT32_MAX (MAVLink's "unset") or 0/0 keep the
            # current position (QGC's "change altitude" sends INT32_MAX).
            unset = (cmd.x == 0 and cmd.y == 0) or INT32_MAX in (cmd.x, cmd.y)
            lat = math.nan if unset else cmd.x * 1e-7
            lon = math.nan if unset else cmd.y * 1e-7
            amsl = cmd.frame in _AMSL_FRAMES
        else:
            lat, lon, amsl = cmd.p(5), cmd.p(6), True
        if math.isfinite(lat) != math.isfinite(lon):
            return Result(DENIED, text="reposition refused: give both latitude and longitude")
        if math.isfinite(lat) and not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            return Result(DENIED, text="reposition refused: coordinates out of range")
        alt = cmd.p(7)
        if math.isfinite(alt):
            rel = alt - v.home.alt_amsl_m if amsl else alt
            if not 1.0 <= rel <= 1000.0:
                return Result(DENIED, text=f"reposition refused: altitude {rel:.1f} m above home")
        for i in (1, 4):
            if math.isinf(cmd.p(i)):
                return Result(DENIED, text=f"reposition refused: param{i} is infinite")
        target = dict(
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            amsl=amsl,
            yaw_rad=cmd.p(4),  # radians, as PX4 reads it (and MAVSDK sends it)
            speed_m_s=cmd.p(1),
        )
        nav = self.navigator
        return _result(v.nav_command(FlightMode.AUTO_LOITER, lambda s: nav.reposition(s, **target)))

    def orbit(self, cmd: Command, peer: Any) -> Result:
        """DO_ORBIT (34), PX4's reading: p1 radius m (> 0 clockwise, < 0 counter-clockwise),
        p2 tangential speed m/s, p3 ORBIT_YAW_BEHAVIOUR, p4 number of orbits (not used: the
        orbit lasts until the mode changes), centre lat/lon (COMMAND_INT degE7, COMMAND_LONG
        degrees) and altitude (AMSL in every frame, as PX4 reads it). NaN (COMMAND_INT:
        INT32_MAX for x/y) = the current orbit's value when already orbiting, else the default:
        10 m clockwise, 1 m/s, face the centre, the vehicle's position and altitude."""
        v = self.vehicle
        if not v.armed or v.landed_state == LandedState.ON_GROUND:
            return Result(DENIED, text="orbit refused: take off first")
        cur = self.navigator.nav.current_orbit
        radius = cmd.p(1) if cmd.given(1) else (cur.radius_m if cur else ORBIT_DEFAULT_RADIUS_M)
        if not ORBIT_RADIUS_MIN_M <= abs(radius) <= ORBIT_RADIUS_MAX_M:
            return Result(
                DENIED,
                text=f"orbit refused: radius {radius:g} m (|radius| must be "
                f"{ORBIT_RADIUS_MIN_M:g}..{ORBIT_RADIUS_MAX_M:g} m; its sign is the direction)",
            )
        speed = cmd.p(2) if cmd.given(2) else (cur.speed_m_s if cur else ORBIT_DEFAULT_SPEED_M_S)
        vmax = self.navigator.params["MPC_XY_VEL_MAX"]
        acc = self.navigator.params["MPC_ACC_HOR"]
        if not 0.0 < speed <= vmax:
            return Result(
                DENIED, text=f"orbit refused: speed {speed:g} m/s (0 < speed <= MPC_XY_VEL_MAX)"
            )
        if speed * speed / abs(radius) > acc:
            return Result(
                DENIED,
                text=f"orbit refused: {speed:g} m/s on {abs(radius):g} m needs "
                f"{speed * speed / abs(radius):.1f} m/s^2 (MPC_ACC_HOR {acc:g})",
            )
        yaw_mode = ORBIT_YAW_CENTRE
        if cmd.given(3):
            ym = cmd.whole(3, 0, 5)
            if ym is None:
                return Result(DENIED, text=f"orbit refused: yaw behaviour {cmd.p(3):g}")
            if ym == 4:
                return Result(
                    UNSUPPORTED, text="orbit: RC-controlled yaw (4) needs an RC; not supported"
                )
            yaw_mode = (cur.yaw_behaviour if cur else ORBIT_YAW_CENTRE) if ym == 5 else ym
        if cmd.is_int:
            unset = INT32_MAX in (cmd.x, cmd.y) or (cmd.x == 0 and cmd.y == 0)
            lat = math.nan if unset else cmd.x * 1e-7
            lon = math.nan if unset else cmd.y * 1e-7
            if cmd.frame not in _AMSL_FRAMES | {
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            }:
                return Result(DENIED, text=f"orbit refused: frame {cmd.frame} (global frames only)")
        else:
            lat, lon = cmd.p(5), cmd.p(6)
        if math.isfinite(lat) != math.isfinite(lon):
            return Result(DENIED, text="orbit refused: give both latitude and longitude")
        if math.isfinite(lat) and not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            return Result(DENIED, text="orbit refused: centre coordinates out of range")
        est = v.est
        if math.isfinite(lat):
            n, e, _ = v.home.geodetic_to_ned(lat, lon, v.home.alt_amsl_m)
            if math.hypot(n - est.position_ned_m[0], e - est.position_ned_m[1]) > 10_000.0:
                return Result(DENIED, text="orbit refused: centre more than 10 km away")
        elif cur is not None:
            n, e = cur.north_m, cur.east_m
        else:
            n, e = float(est.position_ned_m[0]), float(est.position_ned_m[1])
        alt = cmd.p(7)
        if math.isfinite(alt):
            # AMSL in every frame, as PX4 reads it: MAVSDK's do_orbit sends the absolute
            # altitude in a COMMAND_INT framed GLOBAL_RELATIVE_ALT_INT.
            rel = alt - v.home.alt_amsl_m
            if not 1.0 <= rel <= 1000.0:
                return Result(DENIED, text=f"orbit refused: altitude {rel:.1f} m above home")
        else:
            rel = cur.alt_m if cur is not None else -float(est.position_ned_m[2])
        orbit = Orbit(
            float(n),
            float(e),
            float(rel),
            float(radius),
            float(speed),
            yaw_mode,
            float(est.euler_rad[2]),
        )
        nav = self.navigator
        nav.orbit_pending = orbit
        try:
            res = v.nav_command(FlightMode.ORBIT, lambda s: nav.orbit(s, orbit))
        finally:
            nav.orbit_pending = None
        if res.ok:
            turn = "clockwise" if radius > 0 else "counter-clockwise"
            v.notify(Severity.INFO, f"Orbit: {abs(radius):g} m {turn} at {speed:g} m/s")
        return _result(res)

    def land_start(self, cmd: Command, peer: Any) -> Result:
        """DO_LAND_START (189; MAVProxy's ``land``): fly the mission's landing sequence, from
        its first DO_LAND_START item, in AUTO.MISSION. PX4 ACKs ACCEPTED and only warns when
        the mission has none; here that is DENIED with the reason (nothing changes)."""
        v = self.vehicle
        store: MissionStore = self.navigator.mission
        seq = mi.land_start_index(store.items)
        if seq is None:
            why = "no mission uploaded" if not store.items else "the mission has no DO_LAND_START"
            return Result(DENIED, text=f"landing sequence refused: {why}")
        if not v.armed or v.landed_state == LandedState.ON_GROUND:
            return Result(DENIED, text="landing sequence refused: on the ground")
        why = self.navigator.can_enter(FlightMode.AUTO_MISSION, v.nav_status())
        if why:
            return Result(DENIED, text=f"landing sequence refused: {why}")
        store.set_current(seq)
        res = v.set_mode(FlightMode.AUTO_MISSION)
        if res.ok:
            v.notify(Severity.INFO, f"Landing sequence: mission item {seq} (DO_LAND_START)")
        return _result(res)

    def change_speed(self, cmd: Command, peer: Any) -> Result:
        speed = cmd.p(2)
        if not self.navigator.nav.change_speed(speed):
            return Result(DENIED, text=f"change speed refused: {speed:g} m/s")
        return Result(ACCEPTED)

    def mission_start(self, cmd: Command, peer: Any) -> Result:
        store: MissionStore = self.navigator.mission
        if not store.items:
            return Result(DENIED, text="mission start refused: no mission uploaded")
        if cmd.given(1) and cmd.p(1) > 0:
            first = cmd.p(1)
            if not (first.is_integer() and store.set_current(int(first))):
                return Result(DENIED, text=f"mission start refused: no item {first:g}")
        if store.state == mi.STATE_COMPLETE:
            store.current = 0
            store.state = mi.STATE_NOT_STARTED
        return _result(self.vehicle.set_mode(FlightMode.AUTO_MISSION))

    def set_mission_current(self, cmd: Command, peer: Any) -> Result:
        seq = cmd.p(1)
        n = len(self.navigator.mission.items)
        if not (math.isfinite(seq) and seq.is_integer() and 0 <= seq < n):
            return Result(DENIED, text=f"no mission item {seq:g} (mission has {n})")
        # The mission service sees the change on its next tick and sends MISSION_CURRENT.
        self.navigator.mission.set_current(int(seq))
        return Result(ACCEPTED)

    def pause_continue(self, cmd: Command, peer: Any) -> Result:
        if cmd.p(1) == 0:
            return _result(self.vehicle.set_mode(FlightMode.AUTO_LOITER))
        if cmd.p(1) == 1:
            if self.vehicle.mode == FlightMode.AUTO_MISSION:
                return Result(ACCEPTED)
            return _result(self.vehicle.set_mode(FlightMode.AUTO_MISSION))
        return Result(FAILED, text="DO_PAUSE_CONTINUE param1 must be 0 or 1")


def install(
    vehicle: Any, router: Any, commands: Any, clock: Callable[[], float]
) -> VehicleNavigator:
    """Build the vehicle's navigator and hook missions, navigation commands, standard modes and
    the GCS link watch into the router. ``clock()``: the wall clock in seconds (protocol
    timeouts and GCS link loss). Returns the :class:`VehicleNavigator`; the composition root
    gives it to the vehicle (``vehicle.navigator``), this edge never writes the vehicle's."""
    store = MissionStore()
    protocol = MissionProtocol(store, router.sysid, router.compid, statustext=vehicle.notify)
    service = MissionService(router, protocol, clock)
    watch = GcsLinkWatch(router, clock)
    navigator = VehicleNavigator(
        store, vehicle.store, vehicle.home, vehicle.notify, watch.link_clock
    )
    NavCommands(vehicle, navigator, protocol).register(commands)
    modes = StandardModesService(router, commands, lambda: vehicle.mode, vehicle.set_mode)
    router.services.extend([service, modes, watch])
    return navigator
