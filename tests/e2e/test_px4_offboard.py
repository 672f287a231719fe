"""OFFBOARD by position and velocity with MAVSDK-Python 4.x, the calls of the official examples
(offboard_position_ned, offboard_velocity_ned, offboard_velocity_body,
offboard_position_velocity_ned) plus set_position_global: arm, send a first setpoint,
``offboard.start()``, fly, ``offboard.stop()``, land. Positions are checked on MAVSDK's own
telemetry. Before the setpoints arrive, start() is refused with the reason.
"""

from __future__ import annotations

import math

import pytest

from .test_mission_mavsdk import HOME, connect, geo, local, wait_for, wait_landed_disarmed

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]
SPEEDUP = "2"  # MAVSDK streams setpoints at 20 Hz wall = 10 Hz simulated: inside 0.5 s


async def ned(telem):
    p = await telem.position_velocity_ned()
    return p.position.north_m, p.position.east_m, p.position.down_m


def near(target, tol):
    def pred(p):
        return math.dist(p, target) < tol

    return pred


async def test_offboard_position_velocity_body_and_global(sitl_factory):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import (
        OffboardError,
        PositionGlobalYaw,
        PositionNedYaw,
        VelocityBodyYawspeed,
        VelocityNedYaw,
    )
    from mavsdk.plugins.telemetry import FlightMode

    sitl = sitl_factory(speedup=SPEEDUP)
    m, system = await connect(sitl)
    try:
        action, offboard, telem = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
        await wait_for(telem.health_all_ok, bool, 20, "health all ok")
        await action.arm()

        # the examples' order: a setpoint first, then start (no setpoint: refused)
        with pytest.raises(OffboardError):
            await offboard.start()
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
        await offboard.start()
        await wait_for(telem.flight_mode, lambda f: f == FlightMode.OFFBOARD, 5, "OFFBOARD")

        # offboard_position_ned: climb, then fly north-east, turning to 90 deg
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
        await wait_for(lambda: ned(telem), near((0, 0, -5), 0.5), 60, "5 m up")
        await offboard.set_position_ned(PositionNedYaw(10.0, 5.0, -6.0, 90.0))
        await wait_for(lambda: ned(telem), near((10, 5, -6), 0.5), 60, "(10, 5, -6)")
        att = await wait_for(telem.attitude_euler, lambda a: abs(a.yaw_deg - 90) < 3, 20, "yaw 90")
        assert abs(att.yaw_deg - 90.0) < 3.0

        # offboard_velocity_ned: 2 m/s north for a while, then stop
        await offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 90.0))
        await wait_for(
            telem.position_velocity_ned,
            lambda p: abs(p.velocity.north_m_s - 2.0) < 0.2,
            30,
            "2 m/s north",
        )
        # it settles on the commanded velocity (within 0.1 m/s, no drift across)
        await wait_for(
            telem.position_velocity_ned,
            lambda p: abs(p.velocity.north_m_s - 2.0) < 0.1 and abs(p.velocity.east_m_s) < 0.1,
            30,
            "settled at 2 m/s north",
        )
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 90.0))
        await wait_for(
            telem.position_velocity_ned,
            lambda p: math.hypot(p.velocity.north_m_s, p.velocity.east_m_s) < 0.1,
            30,
            "stopped",
        )

        # offboard_velocity_body: heading 90 (east), forward 2 m/s = east in NED
        await offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, 0.0, 0.0))
        await wait_for(
            telem.position_velocity_ned,
            lambda p: abs(p.velocity.east_m_s - 2.0) < 0.25,
            30,
            "body forward = east",
        )
        await wait_for(
            telem.position_velocity_ned,
            lambda p: abs(p.velocity.east_m_s - 2.0) < 0.1 and abs(p.velocity.north_m_s) < 0.1,
            30,
            "settled at 2 m/s forward (east)",
        )
        # yaw speed: turns at the commanded rate
        await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))
        await wait_for(
            telem.attitude_euler,
            lambda a: abs(a.yaw_deg - 180) < 20 or a.yaw_deg < -160,
            30,
            "turned toward 180",
        )

        # offboard_position_velocity_ned: position with a velocity feed-forward
        await offboard.set_position_velocity_ned(
            PositionNedYaw(0.0, 0.0, -5.0, 0.0), VelocityNedYaw(1.5, 1.5, 0.0, 0.0)
        )
        await wait_for(lambda: ned(telem), near((0, 0, -5), 0.6), 60, "back over home")

        # set_position_global: 15 m south-west of home, 8 m above it
        lat, lon = geo(-10.0, -10.0)
        await offboard.set_position_global(
            PositionGlobalYaw(lat, lon, 8.0, 0.0, PositionGlobalYaw.AltitudeType.REL_HOME)
        )

        def there(p):
            n, e = local(p.latitude_deg, p.longitude_deg)
            return math.hypot(n + 10, e + 10) < 0.6 and abs(p.relative_altitude_m - 8) < 0.4

        await wait_for(telem.position, there, 60, "global target")
        pos = await telem.position()
        assert pos.absolute_altitude_m == pytest.approx(HOME.alt_amsl_m + 8.0, abs=0.5)

        await offboard.stop()
        await wait_for(telem.flight_mode, lambda f: f != FlightMode.OFFBOARD, 5, "not OFFBOARD")
        await action.land()
        await wait_landed_disarmed(telem, 90)
    finally:
        await m.__aexit__(None, None, None)


async def test_offboard_setpoint_loss_triggers_the_failsafe(sitl_factory):
    """The stream stops (the script dies): after COM_OF_LOSS_T the vehicle leaves OFFBOARD
    for COM_OBL_ACT's mode and says so."""
    from .conftest import gcs_connection

    sitl = sitl_factory(speedup="1")
    conn = gcs_connection(sitl)
    from pymavlink import mavutil

    M = mavutil.mavlink

    # pymavlink client streams SET_POSITION_TARGET_LOCAL_NED (velocity zero, climb) at 10 Hz
    def send(vz: float = -1.0) -> None:
        conn.mav.set_position_target_local_ned_send(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111000111, 0, 0, 0, 0, 0, vz, 0, 0, 0, 0, 0
        )

    import time

    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        send()
        time.sleep(0.1)
    conn.mav.command_long_send(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0)  # arm (forced)
    conn.mav.command_long_send(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)  # OFFBOARD
    end = time.monotonic() + 4.0
    while time.monotonic() < end:
        send()
        time.sleep(0.1)
    offboard = False
    end = time.monotonic() + 3.0
    while time.monotonic() < end and not offboard:
        send()
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
        offboard = hb is not None and (hb.custom_mode >> 16) & 0xFF == 6 and hb.base_mode & 128
    assert offboard, "not armed in OFFBOARD"
    # stop streaming: the failsafe fires within COM_OF_LOSS_T (0.5 s) and says so
    texts = []
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if m is not None:
            texts.append(m.text)
            if "offboard setpoints lost" in m.text:
                break
    assert any("offboard setpoints lost" in t for t in texts), texts
