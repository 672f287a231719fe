"""Failure injection as a PX4 user does it with MAVSDK-Python 4.x: refused until SYS_FAILURE_EN
is set, then GPS off in flight (the vehicle reports the lost position, MAVSDK's health drops
it), a motor off (the motor failsafe lands or the vehicle comes down), and UNSUPPORTED for
what is not simulated."""

from __future__ import annotations

import asyncio

import pytest

from .conftest import gcs_connection
from .test_mission_mavsdk import arm_and_take_off, connect, wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]


def statustexts(conn, seconds: float = 0.5) -> list[str]:
    import time

    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
        if m is not None:
            out.append(m.text)
    return out


async def test_failure_injection_gps_and_motor(sitl_factory):
    from mavsdk.asyncio.plugins.failure import FailureAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.failure import FailureError, FailureType, FailureUnit

    sitl = sitl_factory(speedup="2")
    conn = gcs_connection(sitl)
    m, system = await connect(sitl)
    try:
        failure, param = FailureAsync(system), ParamAsync(system)
        texts: list[str] = []

        async def collect():
            async for t in TelemetryAsync(system).subscribe_status_text():
                texts.append(t.text)

        collector = asyncio.create_task(collect())
        await asyncio.sleep(0.2)
        with pytest.raises(FailureError) as e:
            await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        assert e.value.result.name == "DENIED"
        # the refusal says why, to the asking client
        await wait_for(
            lambda: asyncio.sleep(0, texts),
            lambda t: any("SYS_FAILURE_EN" in x for x in t),
            5,
            "the reason",
        )

        await param.set_param_float("SYS_FAILURE_EN", 1.0)
        with pytest.raises(FailureError) as e:
            await failure.inject(FailureUnit.SYSTEM_BATTERY, FailureType.OFF, 0)
        assert e.value.result.name == "UNSUPPORTED"
        with pytest.raises(FailureError) as e:
            await failure.inject(FailureUnit.SENSOR_AIRSPEED, FailureType.WRONG, 0)
        assert e.value.result.name == "UNSUPPORTED"

        _, telem, _ = await arm_and_take_off(system, 6.0)
        assert (await telem.health()).is_global_position_ok
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        gps = await wait_for(telem.gps_info, lambda g: g.fix_type.value < 3, 10, "GPS no fix")
        assert gps.num_satellites == 0
        assert any("GPS position lost" in t for t in statustexts(conn, 2.0))
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
        await wait_for(telem.gps_info, lambda g: g.fix_type.value >= 3, 10, "GPS back")

        # a motor off: the plant loses the rotor; the vehicle sees it through its ESC
        # telemetry (motor failsafe) and comes down
        await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 3)
        texts = statustexts(conn, 3.0)
        assert any("motor 3 off" in t for t in texts), texts
        assert any("motor" in t and "fail" in t.lower() for t in texts), texts
        await wait_for(telem.position, lambda p: p.relative_altitude_m < 1.0, 30, "vehicle down")
        collector.cancel()
    finally:
        await m.__aexit__(None, None, None)
