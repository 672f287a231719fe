"""The ULog of a mission flight (flown with pymavlink against the real emulator) read with
pyulog's command-line tools, as a PX4 user runs them: ``ulog_info`` lists the topics,
``ulog_messages`` the logged STATUSTEXTs. (MAVSDK's log download: test_px4_logs.py.)"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import gcs_connection
from .test_mission_mavproxy import mavproxy, stop_mavproxy
from .test_px4_land_start import item, upload, wait_msg
from .test_px4_logs import TOPICS

pytestmark = pytest.mark.e2e


def fly_mission(gcs, mav) -> None:
    """Take off to 5 m, fly 8 m north, land there; returns once disarmed."""
    upload(gcs, [item(mav, 0, 22, alt=5.0), item(mav, 1, 16, 8.0, 0.0, 5.0), item(mav, 2, 21)])
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 29, 4, 4, 0, 0, 0, 0)
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    armed = lambda m: m.get_srcComponent() == 1 and m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED  # noqa: E731
    wait_msg(gcs, armed, 30, "armed", ["HEARTBEAT"])
    wait_msg(gcs, lambda m: not armed(m), 240, "landed and disarmed", ["HEARTBEAT"])


def tool(name: str, *args: str) -> str:
    exe = Path(sys.executable).with_name(name)
    out = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_pyulog_cli_reads_a_mission_flight_ulog(sitl_factory, tmp_path):
    from pymavlink import mavutil

    mav = mavutil.mavlink
    logdir = tmp_path / "logs"
    sitl = sitl_factory("--log", str(logdir), speedup="4")
    gcs = gcs_connection(sitl)
    fly_mission(gcs, mav)
    # the log is closed at disarm: the vehicle lists it then (it leaves out the one it writes)
    end = time.monotonic() + 10
    entry = None
    while time.monotonic() < end and (entry is None or entry.num_logs == 0):
        gcs.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        entry = gcs.recv_match(type="LOG_ENTRY", blocking=True, timeout=1)
    assert entry is not None and entry.num_logs == 1
    (ulg,) = sorted(logdir.glob("*/*.ulg"))
    raw = ulg.read_bytes()
    assert entry.size == len(raw)

    # pyulog's CLI, as a PX4 user runs it
    info = tool("ulog_info", str(ulg))
    listed = {line.split()[0] for line in info.splitlines() if line.startswith(" ")}
    assert TOPICS <= listed, TOPICS - listed
    assert "Logging duration" in info or "Logging start time" in info
    messages = tool("ulog_messages", str(ulg))
    assert "armed" in messages.lower() and "mission" in messages.lower()
    gcs.close()

    # MAVProxy's log module over LOG_REQUEST_*, on the ground-station port as users run it
    child = mavproxy(sitl.gcs_port, tmp_path)
    try:
        child.expect(r"Received \d+ parameters", timeout=120)  # its start-up is done
        child.sendline("log list")
        child.expect(r"Log 0  numLogs 1 lastLog 0 size (\d+)", timeout=30)
        assert int(child.match.group(1)) == len(raw)
        target = tmp_path / "mavproxy.ulg"
        child.sendline(f"log download 0 {target}")
        child.expect(r"Finished downloading \S+ \((\d+) bytes", timeout=120)
        assert int(child.match.group(1)) == len(raw)
        assert target.read_bytes() == raw, "MAVProxy's download differs from the vehicle's file"
        child.sendline("log erase")
        end = time.monotonic() + 10
        while list(logdir.glob("*/*.ulg")) and time.monotonic() < end:
            time.sleep(0.1)
        assert not list(logdir.glob("*/*.ulg"))
        child.sendline("log list")
        child.expect("No logs", timeout=30)
    finally:
        stop_mavproxy(child)
