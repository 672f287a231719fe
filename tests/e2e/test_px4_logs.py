"""Flight logs the PX4 way: a mission flight (arm -> disarm) writes a ULog that pyulog opens
with the documented topics, and MAVSDK-Python 4.x ``log_files`` lists it and downloads it
byte-identical; erase empties the list. HIGHRES_IMU follows MAVSDK's ``set_rate_imu``."""

from __future__ import annotations

import asyncio
import time

import pytest

from .test_mission_mavsdk import (
    arm_and_take_off,
    connect,
    geo,
    wait_for,
    wait_landed_disarmed,
)

pytestmark = [pytest.mark.e2e, pytest.mark.asyncio]

TOPICS = {
    "vehicle_attitude",
    "vehicle_angular_velocity",
    "vehicle_attitude_setpoint",
    "vehicle_local_position_setpoint",
    "vehicle_local_position",
    "vehicle_global_position",
    "battery_status",
    "actuator_outputs",
    "sensor_combined",
    "vehicle_status",
    "fhybrid_status",
}


async def test_mission_flight_ulog_downloads_byte_identical(sitl_factory, tmp_path):
    pyulog = pytest.importorskip("pyulog")
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.plugins.log_files import LogFilesError, LogFilesResult
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    logdir = tmp_path / "logs"
    sitl = sitl_factory("--log", str(logdir), speedup="4")
    m, system = await connect(sitl)
    try:
        logs = LogFilesAsync(system)
        with pytest.raises(LogFilesError) as no_logs:  # nothing flown yet: "no logs"
            await logs.get_entries()
        assert no_logs.value.result == LogFilesResult.NO_LOGFILES

        action, telem, _ = await arm_and_take_off(system, 5.0)
        mission = MissionAsync(system)
        items = []
        for n, e in ((8.0, 0.0), (8.0, 8.0)):
            lat, lon = geo(n, e)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=5.0,
                    speed_m_s=3.0,
                    is_fly_through=True,
                    loiter_time_s=float("nan"),
                    acceptance_radius_m=1.0,
                    yaw_deg=float("nan"),
                    camera_action=MissionItem.CameraAction.NONE,
                    vehicle_action=MissionItem.VehicleAction.NONE,
                )
            )
        await mission.set_return_to_launch_after_mission(False)
        await mission.upload_mission(MissionPlan(items))
        await mission.start_mission()
        await wait_for(mission.is_mission_finished, bool, 60, "mission finished")
        await action.land()
        await wait_landed_disarmed(telem, 90)

        entries = await wait_for(logs.get_entries, lambda e: len(e) == 1, 10, "one log entry")
        entry = entries[0]
        on_disk = sorted(logdir.glob("*/*.ulg"))
        assert len(on_disk) == 1
        raw = on_disk[0].read_bytes()
        assert entry.id == 0 and entry.size_bytes == len(raw)

        target = tmp_path / "downloaded.ulg"
        last = None
        async for result, _progress in logs.download_log_file(entry, str(target)):
            last = result
        assert last == LogFilesResult.SUCCESS
        assert target.read_bytes() == raw, "downloaded log differs from the vehicle's file"

        u = pyulog.ULog(str(target))
        names = {d.name for d in u.data_list}
        assert TOPICS <= names, TOPICS - names
        assert u.initial_parameters["MPC_XY_CRUISE"] == pytest.approx(5.0)
        lpos = u.get_dataset("vehicle_local_position").data
        assert max(-lpos["z"]) > 4.0  # it flew to 5 m
        assert max(lpos["x"]) > 6.0  # and along the mission
        st = u.get_dataset("vehicle_status").data
        assert 3 in set(st["nav_state"])  # AUTO.MISSION was logged
        assert any("armed" in msg.message for msg in u.logged_messages)
        fh = u.get_dataset("fhybrid_status").data
        assert any(k.startswith("phi_") for k in fh)

        await logs.erase_all_log_files()
        end = time.monotonic() + 10
        while list(logdir.glob("*/*.ulg")) and time.monotonic() < end:
            await asyncio.sleep(0.1)
        assert not list(logdir.glob("*/*.ulg"))
        with pytest.raises(LogFilesError):
            await logs.get_entries()
    finally:
        await m.__aexit__(None, None, None)


async def test_highres_imu_rate_is_settable(sitl_factory):
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    sitl = sitl_factory(speedup="1")
    m, system = await connect(sitl)
    try:
        telem = TelemetryAsync(system)
        await telem.set_rate_imu(50.0)
        imu = await wait_for(telem.imu, lambda i: i.timestamp_us > 0, 10, "an IMU sample")
        # on the ground, level: specific force ~ -g on body z, no rotation
        assert imu.acceleration_frd.down_m_s2 == pytest.approx(-9.81, abs=0.3)
        assert abs(imu.angular_velocity_frd.forward_rad_s) < 0.05
        # 50 Hz of simulated time, in real time here: count a second of samples
        seen = set()
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            seen.add((await telem.imu()).timestamp_us)
            await asyncio.sleep(0.002)
        assert 25 <= len(seen) <= 75, len(seen)
    finally:
        await m.__aexit__(None, None, None)
