"""MAVSDK-Python 4.x (native API) against the real emulator: connect, health, telemetry,
arm/disarm, and an offboard 10 degree roll that is reached and held (checked on the ATTITUDE
stream a second client reads).

Runs at ``--speedup 2``: MAVSDK streams offboard setpoints at 20 Hz of wall time, 10 Hz of
simulated time here, comfortably inside the vehicle's 0.5 s setpoint-loss timeout.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from .conftest import gcs_connection, wait_sim_time

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]
HOME = (47.3980, 8.5460, 500.0)


async def wait_for(fn, pred, timeout_s, what):
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        last = await fn()
        if pred(last):
            return last
        await asyncio.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}; last {last!r}")


def attitude_window(conn, seconds):
    """Roll/pitch (deg) from the ATTITUDE stream over ``seconds`` of simulated time."""
    first = None
    out = []
    while True:
        m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=2)
        assert m is not None
        first = first if first is not None else m.time_boot_ms
        out.append((math.degrees(m.roll), math.degrees(m.pitch)))
        if m.time_boot_ms - first >= seconds * 1000:
            return out


async def test_mavsdk_health_telemetry_arm_and_offboard_roll(sitl_factory):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import Attitude
    from mavsdk.plugins.telemetry import FixType, FlightMode

    sitl = sitl_factory("--home", ",".join(map(str, HOME)), speedup="2")
    conn = gcs_connection(sitl)  # a second client reading the ATTITUDE stream
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        await m.add_any_connection(f"udpin://0.0.0.0:{sitl.api_port}")
        system = await m.first_autopilot(timeout_s=15)
        assert system is not None
        telem, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)

        await wait_for(telem.health_all_ok, bool, 20, "health all ok")
        health = await telem.health()
        for name in (
            "is_gyrometer_calibration_ok",
            "is_accelerometer_calibration_ok",
            "is_magnetometer_calibration_ok",
            "is_local_position_ok",
            "is_global_position_ok",
            "is_home_position_ok",
            "is_armable",
        ):
            assert getattr(health, name), name

        # telemetry matches the simulation: on the ground at the configured home
        home = await telem.home()
        assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
        assert home.longitude_deg == pytest.approx(HOME[1], abs=1e-6)
        assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.01)
        pos = await telem.position()
        assert pos.latitude_deg == pytest.approx(HOME[0], abs=1e-5)
        assert abs(pos.relative_altitude_m) < 0.1
        gps = await telem.gps_info()
        assert gps.fix_type == FixType.FIX_3D and gps.num_satellites >= 6
        bat = await telem.battery()
        assert 10.0 < bat.voltage_v < 13.0, bat
        assert 90.0 < bat.remaining_percent <= 100.0, bat
        euler = await telem.attitude_euler()
        assert abs(euler.roll_deg) < 0.5 and abs(euler.pitch_deg) < 0.5
        assert await telem.flight_mode() == FlightMode.STABILIZED

        # arm / disarm on the ground
        await action.arm()
        await wait_for(telem.armed, bool, 5, "armed")
        await action.disarm()
        await wait_for(telem.armed, lambda a: not a, 5, "disarmed")

        # offboard: climb on thrust, then roll 10 deg and hold it
        await action.arm()
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.62))
        await offboard.start()
        assert await wait_for(telem.flight_mode, lambda f: f == FlightMode.OFFBOARD, 5, "OFFBOARD")
        await wait_for(telem.position, lambda p: p.relative_altitude_m > 3.0, 30, "3 m")
        hover = 0.5 / math.cos(math.radians(10))  # MPC_THR_HOVER tilted
        await offboard.set_attitude(Attitude(10.0, 0.0, 0.0, hover))
        await asyncio.to_thread(wait_sim_time, conn, 4.0)  # 4 simulated s to settle
        conn.recv_match(type="ATTITUDE", blocking=True, timeout=2)
        while conn.recv_match(blocking=False) is not None:
            continue  # start from fresh samples
        window = await asyncio.to_thread(attitude_window, conn, 2.0)
        rolls = [r for r, _ in window]
        assert min(rolls) > 9.0 and max(rolls) < 11.0, (min(rolls), max(rolls))
        assert sum(abs(r - 10.0) for r in rolls) / len(rolls) < 0.5
        assert max(abs(p) for _, p in window) < 1.0
        mavsdk_roll = (await telem.attitude_euler()).roll_deg
        assert mavsdk_roll == pytest.approx(10.0, abs=1.0)

        await offboard.stop()
        await action.kill()  # flight termination: force disarm
        await wait_for(telem.armed, lambda a: not a, 5, "killed")
