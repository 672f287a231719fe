"""DO_ORBIT with MAVSDK-Python 4.x (``action.do_orbit``, the call of the official do_orbit
example) against the real emulator, pymavlink beside it on the ground-station port: the vehicle
reports PX4's Orbit mode (POSCTL main mode, ORBIT sub mode), streams ORBIT_EXECUTION_STATUS
and circles at the commanded radius and speed; bad orbits are refused with a reason."""

from __future__ import annotations

import asyncio
import itertools
import math
import time

import pytest

from .conftest import drain, gcs_connection
from .test_mission_mavsdk import HOME, arm_and_take_off, connect, geo, local, wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]
SPEEDUP = "4"
ORBIT_CUSTOM_MODE = 3 << 16 | 1 << 24  # PX4: POSCTL main mode, POSCTL_ORBIT sub mode
DO_ORBIT = 34


async def in_thread(fn, *args, **kw):
    return await asyncio.get_running_loop().run_in_executor(None, lambda: fn(*args, **kw))


def refused(conn, *params, cmd: int = DO_ORBIT) -> tuple[int, str]:
    """A COMMAND_LONG (unused params NaN); returns (result, the STATUSTEXTs around its ACK)."""
    p = list(params) + [math.nan] * (7 - len(params))
    drain(conn)
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    result, texts = None, []
    end = time.monotonic() + 5
    while time.monotonic() < end:
        msg = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.2)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)
        elif msg.command == cmd and result is None:
            result = msg.result
            end = min(end, time.monotonic() + 0.5)  # its STATUSTEXT goes out with it
    assert result is not None, f"no COMMAND_ACK for {cmd}"
    return result, "".join(texts)  # a long text comes in 50-character chunks


async def test_mavsdk_do_orbit_circles_at_radius_and_speed(sitl_factory):
    from mavsdk.asyncio.plugins.action import ActionError
    from mavsdk.plugins.action import OrbitYawBehavior
    from pymavlink import mavutil

    mav = mavutil.mavlink
    sitl = sitl_factory(speedup=SPEEDUP)
    m, system = await connect(sitl)
    gcs = await in_thread(gcs_connection, sitl)
    try:
        from mavsdk.asyncio.plugins.action import ActionAsync

        lat_c, lon_c = geo(15.0, 0.0)
        alt = HOME.alt_amsl_m + 10.0
        center = OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER
        # on the ground: refused (MAVSDK raises)
        with pytest.raises(ActionError):
            await ActionAsync(system).do_orbit(10.0, 2.0, center, lat_c, lon_c, alt)
        action, telem, _ = await arm_and_take_off(system, 10.0)

        # bad orbits, each refused with its reason and nothing flown
        nan = math.nan
        bad = [
            ((0.5, 2.0), mav.MAV_RESULT_DENIED, "radius"),
            ((2000.0, 2.0), mav.MAV_RESULT_DENIED, "radius"),
            ((10.0, -1.0), mav.MAV_RESULT_DENIED, "speed"),
            ((5.0, 10.0), mav.MAV_RESULT_DENIED, "MPC_ACC_HOR"),
            ((10.0, math.inf), mav.MAV_RESULT_DENIED, "infinite"),
            ((10.0, 2.0, 4.0), mav.MAV_RESULT_UNSUPPORTED, "RC"),
            ((10.0, 2.0, 7.0), mav.MAV_RESULT_DENIED, "yaw"),
            ((10.0, 2.0, 0.0, nan, 47.3, nan), mav.MAV_RESULT_DENIED, "latitude and longitude"),
        ]
        for params, want, why in bad:
            result, text = await in_thread(refused, gcs, *params)
            assert result == want, (params, result, text)
            assert why in text, (params, text)
        hb = await in_thread(gcs.recv_match, type="HEARTBEAT", blocking=True, timeout=3)
        assert hb.custom_mode != ORBIT_CUSTOM_MODE

        # the example's call: 10 m clockwise at 2 m/s around a point 15 m north, facing it
        await action.do_orbit(10.0, 2.0, center, lat_c, lon_c, alt)

        def orbit_seen():
            drain(gcs)
            end = time.monotonic() + 10
            mode = status = None
            while time.monotonic() < end and (mode is None or status is None):
                msg = gcs.recv_match(
                    type=["HEARTBEAT", "ORBIT_EXECUTION_STATUS"], blocking=True, timeout=1
                )
                if msg is None:
                    continue
                if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
                    mode = msg.custom_mode
                elif msg.get_type() == "ORBIT_EXECUTION_STATUS":
                    status = msg
            return mode, status

        mode, status = await in_thread(orbit_seen)
        assert mode == ORBIT_CUSTOM_MODE
        assert status is not None and status.radius == pytest.approx(10.0)
        assert status.x == round(lat_c * 1e7) and status.y == round(lon_c * 1e7)
        assert status.z == pytest.approx(alt, abs=0.01)

        async def on_circle():
            p = await telem.position()
            n, e = local(p.latitude_deg, p.longitude_deg)
            return abs(math.hypot(n - 15.0, e) - 10.0)

        await wait_for(on_circle, lambda d: d < 0.5, 60, "on the 10 m circle")
        await asyncio.sleep(3.0)  # the turn settles (12 s simulated)
        radius_err, speeds, bearings, yaw_err = [], [], [], []
        end = time.monotonic() + 10.0  # 40 s simulated: more than one lap (31 s)
        while time.monotonic() < end:
            p = await telem.position()
            pv = await telem.position_velocity_ned()
            att = await telem.attitude_euler()
            n, e = local(p.latitude_deg, p.longitude_deg)
            radius_err.append(abs(math.hypot(n - 15.0, e) - 10.0))
            speeds.append(math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s))
            bearings.append(math.atan2(e, n - 15.0))
            to_centre = math.degrees(math.atan2(-e, 15.0 - n))
            yaw_err.append(abs(math.remainder(att.yaw_deg - to_centre, 360.0)))
            assert abs(p.relative_altitude_m - 10.0) < 0.5
            await asyncio.sleep(0.05)
        mean_speed = sum(speeds) / len(speeds)
        print(
            f"orbit 10 m at 2 m/s: radius error max {max(radius_err):.2f} m, mean "
            f"{sum(radius_err) / len(radius_err):.2f} m; speed mean {mean_speed:.2f} m/s, "
            f"{min(speeds):.2f}..{max(speeds):.2f}; yaw off the centre max {max(yaw_err):.1f} deg"
        )
        assert max(radius_err) < 0.5
        assert abs(mean_speed - 2.0) < 0.15
        assert max(yaw_err) < 10.0
        swept = sum(math.remainder(b - a, math.tau) for a, b in itertools.pairwise(bearings))
        assert swept > math.pi  # clockwise (bearing from the centre increasing), over half a lap

        # leaving the orbit (hold) ends the status stream
        await action.hold()

        def status_stops():
            drain(gcs)
            gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
            drain(gcs)
            return gcs.recv_match(type="ORBIT_EXECUTION_STATUS", blocking=True, timeout=2)

        assert await in_thread(status_stops) is None
    finally:
        gcs.close()
        await m.__aexit__(None, None, None)
