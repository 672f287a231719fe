"""Missions: figures for the guidance/navigator cost, mission transfer times and flight accuracy.

    .venv/bin/python benchmarks/bench_missions.py            # everything (about a minute)
    .venv/bin/python benchmarks/bench_missions.py --quick    # skip the emulator transfers

Prints:
- Guidance.step and Navigator.step cost (microseconds per call; guidance runs at the control
  rate, 100 Hz, the navigator at 20 Hz);
- a 10-waypoint square mission flown in the full simulation (physics, estimator, F-Hybrid,
  guidance): simulated flight time, worst distance from the straight legs (cross-track), how
  close each waypoint was passed, landing distance from home, wall time;
- mission upload + download of 100 items to the real emulator over UDP, clean and through the
  30 % drop/duplicate/reorder proxy (wall time, from MISSION_COUNT to MISSION_ACK).
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def bench_kernels() -> None:
    from autopilot.control.guidance import Guidance, GuidanceTarget, NavState
    from autopilot.core import FlightMode
    from autopilot.geo import DEFAULT_HOME, Home
    from autopilot.navigation.mission_items import MissionItem, MissionStore
    from autopilot.navigation.navigator import Navigator

    g = Guidance()
    st = NavState((1.0, 2.0, -10.0), (0.5, 0.1, 0.0), (0.01, -0.02, 0.3))
    tgt = GuidanceTarget(30.0, 5.0, altitude_m=12.0, yaw_rad=0.5)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        g.step(st, tgt, 0.01)
    dt_g = (time.perf_counter() - t0) / n
    store = MissionStore()
    home = Home(*DEFAULT_HOME)
    lat, lon, _ = home.ned_to_geodetic(30.0, 5.0, 0.0)
    store.replace([MissionItem(0, 6, 16, x=round(lat * 1e7), y=round(lon * 1e7), z=12.0)])
    nav = Navigator(store, home)
    nav.activate(FlightMode.AUTO_MISSION, st, False)
    t0 = time.perf_counter()
    for k in range(n):
        nav.step(st, False, True, k * 0.05)
    dt_n = (time.perf_counter() - t0) / n
    print(f"Guidance.step  : {dt_g * 1e6:7.1f} us/call ({dt_g * 1e4:.2f} % of a core at 100 Hz)")
    print(f"Navigator.step : {dt_n * 1e6:7.1f} us/call ({dt_n * 2e3:.3f} % of a core at 20 Hz)")


def bench_flight() -> None:
    from autopilot.core import FlightMode
    from autopilot.geo import DEFAULT_HOME, Home
    from autopilot.navigation import mission_items as mi
    from autopilot.navigation.mission_items import MissionItem, MissionStore
    from autopilot.navigation.params import register_params
    from autopilot.navigation.vehicle_navigator import VehicleNavigator
    from autopilot.parameters import ParamStore
    from autopilot.sim_io import headless_flight

    home = Home(*DEFAULT_HOME)
    store = ParamStore()
    register_params(store)
    store.set("SIM_NOISE", 1)
    flight = headless_flight(noise=True, store=store, home=home)
    v, sim = flight.vehicle, flight.bridge.sim
    ms = MissionStore()
    v.navigator = VehicleNavigator(ms, store, home, v.notify)
    corners = [(0, 0), (40, 0), (40, 40), (0, 40), (0, 0)]
    pts = []
    for i in range(len(corners) - 1):  # 10 waypoints: corners and leg midpoints
        (a, b), (c, d) = corners[i], corners[i + 1]
        pts += [((a + c) / 2, (b + d) / 2), (c, d)]
    pts = pts[:10]
    items = [MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=10.0)]
    for i, (n, e) in enumerate(pts, start=1):
        lat, lon, _ = home.ned_to_geodetic(n, e, 0.0)
        items.append(
            MissionItem(
                i,
                mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
                mi.NAV_WAYPOINT,
                x=round(lat * 1e7),
                y=round(lon * 1e7),
                z=10.0,
            )
        )
    items.append(MissionItem(len(items), mi.FRAME_MISSION, mi.NAV_LAND))
    ms.replace(items)
    trace = []

    def run(sec, until=None):
        def watch(_flight) -> bool:
            trace.append((v.time_s, *sim.truth().position_ned_m, ms.current))
            return bool(until and until())

        flight.run(sec, until=watch)

    run(1.0)
    v.set_mode(FlightMode.AUTO_MISSION)
    v.arm()
    t_start = flight.time_s
    w0 = time.perf_counter()
    run(400, until=lambda: not v.armed)
    wall = time.perf_counter() - w0
    # Cross-track: distance from the straight line between consecutive waypoints while the
    # later one is current (after the first 3 m of each leg, where the turn is flown).
    worst_xt = 0.0
    closest = []
    prev = (0.0, 0.0)
    for i, (n, e) in enumerate(pts, start=1):
        leg = [(x, y) for _, x, y, _, cur in trace if cur == i]
        closest.append(min(math.hypot(x - n, y - e) for x, y in leg))
        ln = math.hypot(n - prev[0], e - prev[1])
        for x, y in leg:
            s = ((x - prev[0]) * (n - prev[0]) + (y - prev[1]) * (e - prev[1])) / ln
            if 3.0 < s < ln - 3.0:
                xt = abs((x - prev[0]) * (e - prev[1]) - (y - prev[1]) * (n - prev[0])) / ln
                worst_xt = max(worst_xt, xt)
        prev = (n, e)
    _, n_end, e_end, _, _ = trace[-1]
    flown = flight.time_s - t_start
    print(
        f"10-waypoint square (40 m, 10 m alt, 5 m/s, noise on): flight {flown:.1f} s "
        f"simulated in {wall:.2f} s wall; worst cross-track {worst_xt:.2f} m; waypoints passed "
        f"within {max(closest):.2f} m (acceptance 2 m); NAV_LAND touched down "
        f"{math.hypot(n_end - pts[-1][0], e_end - pts[-1][1]):.2f} m from the last waypoint"
    )


def bench_transfer() -> None:
    from tests.e2e.conftest import start_sitl
    from tests.e2e.lossy_proxy import LossyUdpProxy
    from tests.e2e.test_mission_lossy import Client, mission, same

    with tempfile.TemporaryDirectory() as d:
        sitl = start_sitl(Path(d), speedup="1")
        try:
            items = mission(100, 10.0)
            c = Client(sitl.listen_port)
            t0 = time.perf_counter()
            assert c.upload(items) == 0
            t_up = time.perf_counter() - t0
            t0 = time.perf_counter()
            assert same(c.download(), items)
            t_down = time.perf_counter() - t0
            print(f"100-item upload clean: {t_up * 1e3:.0f} ms, download {t_down * 1e3:.0f} ms")
            for seed in (1, 2, 3):
                with LossyUdpProxy(sitl.listen_port, seed=seed) as proxy:
                    lc = Client(proxy.port)
                    t0 = time.perf_counter()
                    res = lc.upload(items)
                    t_up = time.perf_counter() - t0
                    ok = same(lc.download(), items)
                    print(
                        f"100-item upload, 30 % drop/dup/reorder (seed {seed}): ack {res}, "
                        f"{t_up:.1f} s; read back identical: {ok}"
                    )
        finally:
            sitl.stop()


if __name__ == "__main__":
    bench_kernels()
    bench_flight()
    if "--quick" not in sys.argv:
        bench_transfer()
