"""Navigator sequencing against an ideal kinematic vehicle.

The vehicle flies exactly what the guidance target asks, within speed limits (horizontal at
the target's speed, vertical at 2.5 m/s up / the commanded rate down), and touches down when its
altitude reaches zero. That isolates the navigator's logic (items, plans, modes, events) from
the loops, which tests/control/test_guidance.py and the e2e flights cover.
"""

from __future__ import annotations

import math

import pytest

from autopilot.control.guidance import GuidanceTarget, NavState
from autopilot.core import FlightMode
from autopilot.geo import Home
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore
from autopilot.navigation.navigator import Navigator, NavParams, Sticks

HOME = Home(47.397742, 8.545594, 488.0)
DT = 0.05


def wp(seq, north, east, alt, cmd=mi.NAV_WAYPOINT, p1=0.0, p2=0.0, p4=math.nan, frame=None):
    lat, lon, _ = HOME.ned_to_geodetic(north, east, 0.0)
    return MissionItem(
        seq,
        frame or mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        p1,
        p2,
        0.0,
        p4,
        round(lat * 1e7),
        round(lon * 1e7),
        alt,
    )


def cmd(seq, command, p1=0.0, p2=0.0, z=0.0):
    return MissionItem(seq, mi.FRAME_MISSION, command, 0, 1, p1, p2, 0.0, 0.0, 0, 0, z)


class Kinematic:
    def __init__(self):
        self.n = self.e = self.h = 0.0
        self.vn = self.ve = self.vh = 0.0
        self.yaw = 0.0
        self.on_ground = True

    def state(self):
        return NavState((self.n, self.e, -self.h), (self.vn, self.ve, -self.vh), (0, 0, self.yaw))

    def fly(self, t: GuidanceTarget | None, dt: float):
        if t is None:
            self.vn = self.ve = self.vh = 0.0
            return
        if t.north_m is not None:
            dn, de = t.north_m - self.n, t.east_m - self.e
            d = math.hypot(dn, de)
            step = min(d, (t.speed_m_s or 5.0) * dt)
            self.vn, self.ve = (dn / d * step / dt, de / d * step / dt) if d > 1e-9 else (0, 0)
        else:
            self.vn, self.ve = t.velocity_ne_m_s
        self.n += self.vn * dt
        self.e += self.ve * dt
        if t.altitude_m is not None:
            dh = t.altitude_m - self.h
            self.vh = max(-1.5, min(2.5, dh / dt))
        elif t.climb_m_s is not None:
            self.vh = t.climb_m_s
        self.h = max(0.0, self.h + self.vh * dt)
        self.on_ground = self.h <= 0.0 and self.vh <= 0.0
        if t.yaw_rad is not None:
            self.yaw = t.yaw_rad


class Rig:
    def __init__(self, items=(), params=None):
        self.store = MissionStore()
        if items:
            self.store.replace(list(items))
        self.texts: list[str] = []
        self.nav = Navigator(
            self.store, HOME, params or NavParams(), statustext=lambda s, t: self.texts.append(t)
        )
        self.v = Kinematic()
        self.t = 0.0
        self.armed = True
        self.log = []

    def mode(self, m):
        self.nav.activate(m, self.v.state(), self.v.on_ground)

    def run(self, seconds, until=None):
        for _ in range(round(seconds / DT)):
            out = self.nav.step(self.v.state(), self.v.on_ground, self.armed, self.t)
            if out.mode_request:
                self.mode(out.mode_request)
            self.v.fly(out.target, DT)
            self.t += DT
            self.log.append((self.t, self.v.n, self.v.e, self.v.h, out, self.store.current))
            if until is not None and until(self):
                return True
        return False

    def reached(self):
        r = list(self.store.reached)
        return r


def test_full_mission_takeoff_waypoints_loiter_rtl_lands_at_home():
    items = [
        MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=10.0),
        wp(1, 20, 0, 10),
        wp(2, 20, 20, 12, p1=3.0),  # hold 3 s
        wp(3, 0, 20, 12),
        wp(4, 0, 0, 10, cmd=mi.NAV_LOITER_TIME, p1=5.0),
        cmd(5, mi.NAV_RETURN_TO_LAUNCH),
    ]
    rig = Rig(items, NavParams(rtl_return_alt_m=15.0))
    rig.mode(FlightMode.AUTO_MISSION)
    assert rig.run(200, until=lambda r: r.store.state == mi.STATE_COMPLETE and r.v.on_ground)
    assert rig.reached() == [0, 1, 2, 3, 4, 5]
    assert math.hypot(rig.v.n, rig.v.e) < 0.5 and rig.v.h == 0.0
    phases = {entry[4].phase for entry in rig.log}
    assert {"takeoff", "in_air", "landing", "idle"} <= phases
    # Every waypoint was actually visited (within the acceptance radius, at its altitude).
    for n, e, alt in ((20, 0, 10), (20, 20, 12), (0, 20, 12)):
        best = min(math.hypot(x - n, y - e) + abs(h - alt) for _, x, y, h, _, _ in rig.log)
        assert best < 2.0
    # The 3 s hold at item 2: time spent inside its acceptance radius while it was current.
    held = [t for t, x, y, _, _, cur in rig.log if cur == 2 and math.hypot(x - 20, y - 20) <= 2]
    assert max(held) - min(held) >= 3.0 - DT
    # RTL climbed to 15 m (within NAV_MC_ALT_RAD) before landing; the loiter was at 10 m.
    rtl = [(x, y, h) for _, x, y, h, _, cur in rig.log if cur == 5]
    assert 15.0 - 0.8 <= max(h for *_, h in rtl) <= 15.0
    assert rig.store.current == 5 and rig.store.state == mi.STATE_COMPLETE


def test_do_jump_repeats_the_loop_body_the_given_number_of_times():
    items = [
        MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
        wp(1, 10, 0, 5),
        wp(2, 0, 0, 5),
        cmd(3, mi.DO_JUMP, p1=1, p2=2),
        cmd(4, mi.NAV_LAND),
    ]
    rig = Rig(items)
    rig.mode(FlightMode.AUTO_MISSION)
    assert rig.run(200, until=lambda r: r.store.state == mi.STATE_COMPLETE)
    assert rig.reached() == [0, 1, 2, 1, 2, 1, 2, 4]
    assert rig.v.on_ground


def test_change_speed_applies_to_the_following_legs():
    items = [
        MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
        cmd(1, mi.DO_CHANGE_SPEED, p1=1, p2=2.0),
        wp(2, 30, 0, 5),
    ]
    rig = Rig(items)
    rig.mode(FlightMode.AUTO_MISSION)
    rig.run(60, until=lambda r: r.store.current == 2)
    rig.run(3)
    speeds = {e[4].target.speed_m_s for e in rig.log[-10:]}
    assert speeds == {2.0}
    assert rig.reached() == [0]  # DO_CHANGE_SPEED is not a place to reach


def test_nav_delay_and_loiter_unlimited():
    items = [
        MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
        cmd(1, mi.NAV_DELAY, p1=4.0),
        wp(2, 5, 0, 5, cmd=mi.NAV_LOITER_UNLIM),
        cmd(3, mi.NAV_LAND),
    ]
    rig = Rig(items)
    rig.mode(FlightMode.AUTO_MISSION)
    rig.run(60, until=lambda r: r.store.current == 1)
    t1 = rig.t
    rig.run(60, until=lambda r: r.store.current == 2)
    assert rig.t - t1 == pytest.approx(4.0, abs=2 * DT)
    rig.run(120)  # loiter unlimited: still on item 2, holding over it
    assert rig.store.current == 2 and rig.store.state == mi.STATE_ACTIVE
    assert math.hypot(rig.v.n - 5, rig.v.e) < 0.1 and rig.v.h == pytest.approx(5.0)


def test_auto_takeoff_climbs_to_default_altitude_then_asks_for_loiter():
    rig = Rig(params=NavParams(takeoff_alt_m=7.0))
    rig.mode(FlightMode.AUTO_TAKEOFF)
    assert rig.run(20, until=lambda r: r.nav.mode == FlightMode.AUTO_LOITER)
    assert rig.v.h == pytest.approx(7.0, abs=0.8)
    rig.run(5)
    assert rig.v.h == pytest.approx(7.0, abs=1e-6) and not rig.v.on_ground
    assert "Takeoff complete, holding" in rig.texts


def test_rtl_climbs_before_returning_and_lands_at_home():
    rig = Rig(params=NavParams(rtl_return_alt_m=20.0, land_alt1_m=5.0))
    rig.v.n, rig.v.e, rig.v.h, rig.v.on_ground = 40.0, -30.0, 8.0, False
    rig.mode(FlightMode.AUTO_RTL)
    assert rig.run(200, until=lambda r: r.v.on_ground)
    # No horizontal motion until 20 m is reached.
    for _, x, y, h, _, _ in rig.log:
        if h < 19.0 and math.hypot(x - 40, y + 30) > 0.01:
            assert math.hypot(x, y) < 1.0  # ... except the descent over home
    assert math.hypot(rig.v.n, rig.v.e) < 0.5
    # Descent: 1.5 m/s above MPC_LAND_ALT1, 0.7 m/s below it.
    climbs = [
        (h, e[4].target.climb_m_s)
        for e in rig.log
        if e[4].target is not None and e[4].target.climb_m_s is not None
        for h in [e[3]]
    ]
    assert {c for h, c in climbs if h > 6} == {-1.5}
    assert {c for h, c in climbs if h < 4} == {-0.7}
    assert rig.log[-1][4].phase == "landing"
    rig.run(1)
    assert rig.log[-1][4].target is None and rig.log[-1][4].phase == "idle"


def test_reposition_flies_there_and_holds_in_loiter():
    rig = Rig()
    rig.v.h, rig.v.on_ground = 10.0, False
    rig.mode(FlightMode.AUTO_LOITER)
    lat, lon, _ = HOME.ned_to_geodetic(30.0, 40.0, 0.0)
    rig.nav.reposition_global(lat, lon, HOME.alt_amsl_m + 15.0, True, math.nan, math.nan)
    assert rig.nav.mode == FlightMode.AUTO_LOITER
    rig.run(40)
    assert (rig.v.n, rig.v.e, rig.v.h) == pytest.approx((30.0, 40.0, 15.0), abs=0.05)


def test_new_mission_mid_flight_restarts_and_set_current_jumps():
    rig = Rig(
        [
            MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
            wp(1, 50, 0, 5),
            wp(2, 50, 50, 5),
        ]
    )
    rig.mode(FlightMode.AUTO_MISSION)
    rig.run(60, until=lambda r: r.store.current == 1)
    rig.run(2)
    rig.store.set_current(2)
    rig.run(60, until=lambda r: r.store.state == mi.STATE_COMPLETE)
    assert rig.reached() == [0, 2]
    assert (rig.v.n, rig.v.e) == pytest.approx((50.0, 50.0), abs=2.0)
    rig.store.replace([wp(0, 0, 0, 8, cmd=mi.NAV_LOITER_TIME, p1=1.0)])
    rig.run(60, until=lambda r: r.store.state == mi.STATE_COMPLETE)
    assert list(rig.store.reached) == [0]
    assert (rig.v.n, rig.v.e, rig.v.h) == pytest.approx((0.0, 0.0, 8.0), abs=0.1)


def test_mission_from_the_ground_without_takeoff_item_takes_off_first():
    rig = Rig([wp(0, 10, 0, 6)], NavParams(takeoff_alt_m=3.0))
    rig.mode(FlightMode.AUTO_MISSION)
    assert rig.run(60, until=lambda r: r.store.state == mi.STATE_COMPLETE)
    assert any("takeoff to 3.0 m first" in t for t in rig.texts)
    first_moves = next(h for _, x, _, h, _, _ in rig.log if x > 0.01)
    assert first_moves >= 3.0 - 0.8


def test_disarmed_vehicle_gets_no_target_and_mission_waits():
    rig = Rig([MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0)])
    rig.armed = False
    rig.mode(FlightMode.AUTO_MISSION)
    rig.run(5)
    assert all(e[4].target is None for e in rig.log) and rig.v.h == 0.0
    assert rig.store.state == mi.STATE_NOT_STARTED


def test_posctl_holds_on_centred_sticks_and_flies_heading_relative_velocity():
    rig = Rig(params=NavParams(man_vel_m_s=4.0))
    rig.v.h, rig.v.on_ground, rig.v.yaw = 5.0, False, math.pi / 2  # facing east
    rig.mode(FlightMode.POSCTL)
    rig.run(2)
    assert (rig.v.n, rig.v.e, rig.v.h) == pytest.approx((0.0, 0.0, 5.0), abs=1e-6)
    rig.nav.set_sticks(Sticks(x=0.5))  # half forward = 2 m/s east when facing east
    rig.run(2)
    tgt = rig.log[-1][4].target
    assert tgt.velocity_ne_m_s == pytest.approx((0.0, 2.0), abs=1e-9)
    rig.nav.set_sticks(Sticks(z=1.0))  # full up: MPC_Z_VEL_MAX climb, position held
    rig.run(1)
    assert rig.log[-1][4].target.climb_m_s == pytest.approx(2.0)
    assert rig.log[-1][4].target.north_m is not None


def test_takeoff_in_the_air_above_the_altitude_just_holds():
    rig = Rig(params=NavParams(takeoff_alt_m=5.0))
    rig.v.h, rig.v.on_ground = 12.0, False
    rig.mode(FlightMode.AUTO_TAKEOFF)
    rig.run(2)
    assert rig.nav.mode == FlightMode.AUTO_LOITER
    assert min(h for _, _, _, h, _, _ in rig.log) == pytest.approx(12.0)  # never descended
