"""Missions and failsafes flown in the full simulation: physics, estimator, F-Hybrid, guidance.

No sockets: the vehicle flies the runtime's own schedule (``autopilot.loop.HeadlessFlight``:
control every Ts through the SITL bridge, slow logic every 50 ms), so these check the closed loop
itself: waypoints reached where they are, landed
state following the physics, failsafes ending landed and disarmed.
"""

from __future__ import annotations

import math

import pytest

from autopilot.core import FlightMode, LandedState
from autopilot.geo import DEFAULT_HOME, Home
from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore
from autopilot.navigation.params import register_params
from autopilot.navigation.vehicle_navigator import VehicleNavigator
from autopilot.parameters import ParamStore

from .conftest import fly

HOME = Home(*DEFAULT_HOME)


class Flight:
    """A vehicle with its navigator on the runtime's schedule (``autopilot.loop``), tracing the
    true position at every slow tick."""

    def __init__(self, overrides=None, params=None, link_clock=None):
        self.store = ParamStore()
        register_params(self.store)
        for k, v in (params or {}).items():
            assert self.store.set(k, v) is None
        self.events: list[tuple[int, str]] = []
        self.flight = fly(seed=1, store=self.store, overrides=overrides, events=self.events)
        self.vehicle = self.flight.vehicle
        self.sim = self.flight.bridge.sim
        self.mission = MissionStore()
        self.nav = VehicleNavigator(self.mission, self.store, HOME, self.vehicle.notify, link_clock)
        self.vehicle.navigator = self.nav
        self.trace = []  # (t, north, east, alt, landed_state, mission current)
        self.run(1.0)  # estimator alignment

    @property
    def t(self) -> float:
        """Simulated time of the next control sample."""
        return self.flight.time_s

    @property
    def texts(self) -> list[str]:
        return [t for _, t in self.events]

    def run(self, seconds, until=None):
        v = self.vehicle

        def watch(flight) -> bool:
            n, e, d = self.sim.truth().position_ned_m
            self.trace.append((v.time_s, n, e, -d, v.landed_state, self.mission.current))
            return until is not None and until(self)

        return self.flight.run(seconds, until=watch)


def wp(seq, north, east, alt, cmd=mi.NAV_WAYPOINT, p1=0.0):
    lat, lon, _ = HOME.ned_to_geodetic(north, east, 0.0)
    return MissionItem(
        seq,
        mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        p1,
        0.0,
        0.0,
        math.nan,
        round(lat * 1e7),
        round(lon * 1e7),
        alt,
    )


def test_mission_in_full_physics_visits_every_waypoint_and_lands_home():
    f = Flight(params={"RTL_RETURN_ALT": 15.0})
    square = [(25, 0), (25, 25), (0, 25)]
    items = [MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=10.0)]
    items += [wp(i + 1, n, e, 10.0) for i, (n, e) in enumerate(square)]
    items.append(wp(4, 0, 0, 10.0, cmd=mi.NAV_LOITER_TIME, p1=3.0))
    items.append(MissionItem(5, mi.FRAME_MISSION, mi.NAV_RETURN_TO_LAUNCH))
    f.mission.replace(items)
    assert f.vehicle.set_mode(FlightMode.AUTO_MISSION).ok
    assert f.vehicle.arm().ok
    assert f.run(150, until=lambda f: not f.vehicle.armed)
    assert list(f.mission.reached) == [0, 1, 2, 3, 4, 5]
    # Each waypoint was passed inside the 2 m acceptance radius (judged on the estimate; the
    # true position, traced here, is within the estimator's few-cm error of it), at 10 m.
    for i, (n, e) in enumerate(square, start=1):
        d = min(math.hypot(x - n, y - e) for _, x, y, _, _, cur in f.trace if cur == i)
        assert d <= 2.0 + 0.15
        alts = [h for _, x, y, h, _, cur in f.trace if cur == i and math.hypot(x - n, y - e) < 2]
        assert all(abs(h - 10.0) < 0.8 for h in alts)
    _, n, e, h, state, _ = f.trace[-1]
    assert math.hypot(n, e) < 1.0 and h < 0.05 and state == LandedState.ON_GROUND
    # Landed state followed the flight: on the ground, taking off, in the air, landing, landed.
    seq = [s for i, (*_, s, _) in enumerate(f.trace) if i == 0 or s != f.trace[i - 1][4]]
    assert seq == [
        LandedState.ON_GROUND,
        LandedState.TAKEOFF,
        LandedState.IN_AIR,
        LandedState.LANDING,
        LandedState.ON_GROUND,
    ]
    assert "auto-disarmed after landing" in f.texts


def test_lost_motor_is_reported_and_ends_on_the_ground_disarmed():
    f = Flight()
    assert f.vehicle.set_mode(FlightMode.AUTO_LOITER).ok and f.vehicle.arm().ok
    f.vehicle.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 15.0))
    assert f.run(20, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    f.run(2)
    assert f.store.set("SIM_MOT2_EFF", 0.0) is None
    assert f.run(30, until=lambda f: not f.vehicle.armed)
    assert any(t.startswith("Failsafe: motor 2 failure") for t in f.texts)
    assert f.vehicle.failsafe in ("motor2", "")  # cleared again by the disarm
    assert f.trace[-1][3] < 0.1 and f.vehicle.landed_state == LandedState.ON_GROUND


def test_low_battery_returns_home_and_lands():
    # A 2.2 Ah pack takes too long to drain in a unit test; a 0.2 Ah one lasts about a minute.
    f = Flight(
        overrides={"battery": {"capacity_ah": 0.2}},
        params={"BAT_LOW_THR": 0.5, "BAT_CRIT_THR": 0.02, "RTL_RETURN_ALT": 12.0},
    )
    assert f.vehicle.set_mode(FlightMode.AUTO_LOITER).ok and f.vehicle.arm().ok
    f.vehicle.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 10.0))
    f.run(15, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    lat, lon, _ = HOME.ned_to_geodetic(30, 0, 0)
    goto = dict(lat_deg=lat, lon_deg=lon, alt_m=math.nan, amsl=True)
    goto.update(yaw_rad=math.nan, speed_m_s=math.nan)
    f.vehicle.nav_command(FlightMode.AUTO_LOITER, lambda s: f.nav.reposition(s, **goto))
    assert f.run(200, until=lambda f: f.vehicle.mode == FlightMode.AUTO_RTL)
    assert any(t.startswith("Failsafe: battery low") for t in f.texts)
    assert f.run(120, until=lambda f: not f.vehicle.armed)
    _, n, e, h, state, _ = f.trace[-1]
    assert math.hypot(n, e) < 1.5 and h < 0.05 and state == LandedState.ON_GROUND


@pytest.mark.parametrize(
    ("action", "mode"), [(1, FlightMode.AUTO_LOITER), (3, FlightMode.AUTO_LAND)]
)
def test_gcs_link_loss_switches_mode(action, mode):
    clock = {"now": 0.0, "heard": 0.0}
    f = Flight(
        params={"NAV_DLL_ACT": float(action), "COM_DL_LOSS_T": 5.0},
        link_clock=lambda: (clock["now"], clock["heard"]),
    )
    assert f.vehicle.set_mode(FlightMode.AUTO_LOITER).ok and f.vehicle.arm().ok
    f.vehicle.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 8.0))
    f.run(15, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    clock["now"] = clock["heard"] = 100.0
    f.run(1)
    assert f.vehicle.mode == FlightMode.AUTO_LOITER and not f.vehicle.failsafe
    clock["now"] = 105.5
    f.run(0.2)
    assert any(t.startswith("Failsafe: GCS link lost") for t in f.texts)
    assert f.vehicle.mode == mode and f.vehicle.failsafe == "gcs_link"


def test_posctl_sticks_fly_heading_relative_and_centre_holds():
    from autopilot.vehicle import ManualInput

    f = Flight()
    assert f.vehicle.set_mode(FlightMode.AUTO_LOITER).ok and f.vehicle.arm().ok
    f.vehicle.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 8.0))
    assert f.run(20, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    assert f.vehicle.set_mode(FlightMode.POSCTL).ok
    yaw = f.sim.truth().euler_rad[2]

    def sticks(pitch, roll=0.0, throttle=0.5):
        f.vehicle.set_manual_input(ManualInput(roll, pitch, 0.0, throttle, f.t))

    n0, e0 = f.sim.truth().position_ned_m[:2]
    for _ in range(60):  # 3 s of half forward stick, refreshed like a 20 Hz joystick
        sticks(0.5)
        f.run(0.05)
    n1, e1 = f.sim.truth().position_ned_m[:2]
    moved = math.hypot(n1 - n0, e1 - e0)
    assert moved > 3.0  # MPC_VEL_MANUAL 5 m/s at half stick: 2.5 m/s once up to speed
    heading = math.atan2(e1 - e0, n1 - n0)
    assert abs(math.remainder(heading - yaw, 2 * math.pi)) < math.radians(10)  # forward
    for _ in range(100):  # centred sticks: brake and hold
        sticks(0.0)
        f.run(0.05)
    p_a = f.sim.truth().position_ned_m
    f.run(3.0)  # no input at all (stale after COM_MANCTL_LOSS): still holding
    p_b = f.sim.truth().position_ned_m
    assert math.hypot(p_b[0] - p_a[0], p_b[1] - p_a[1]) < 0.3
    assert abs(p_b[2] - p_a[2]) < 0.2 and -p_b[2] > 7.0


def test_hold_position_in_a_steady_wind():
    # 5 m/s from the west pushes with g/15 * 5 = 3.3 m/s^2; the hold integrator takes it up.
    f = Flight(params={"SIM_WIND_E": 5.0})
    assert f.vehicle.set_mode(FlightMode.AUTO_LOITER).ok and f.vehicle.arm().ok
    f.vehicle.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 10.0))
    assert f.run(20, until=lambda f: f.vehicle.mode == FlightMode.AUTO_LOITER)
    f.run(30)
    last = f.trace[-200:]  # the last 10 s
    assert max(math.hypot(n, e) for _, n, e, *_ in last) < 0.3
    assert all(abs(h - 10.0) < 0.3 for *_, h, _, _ in last)
