"""PREFLIGHT_REBOOT_SHUTDOWN against the real emulator, with pymavlink, answered as PX4 does:
reboot (param1 = 1) only disarmed, then a real reboot in the same process (the ground station
sees time_boot_ms start again from 0 and a BOOT heartbeat; parameters re-read from --params,
state fresh); shutdown (2) ends the process; what it cannot do is UNSUPPORTED."""

from __future__ import annotations

import math
import time

import pytest

from .conftest import gcs_connection
from .test_px4_orbit import refused

pytestmark = pytest.mark.e2e
REBOOT = 246


def wait_msg_type(conn, mtype, pred, timeout_s=10.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.5)
        if m is not None and pred(m):
            return m
    raise AssertionError(f"no {mtype} as expected within {timeout_s} s")


def boot_ms(conn) -> int:
    m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=5)
    assert m is not None
    return m.time_boot_ms


def test_reboot_refusals_reboot_in_process_and_shutdown(sitl_factory, tmp_path):
    from pymavlink import mavutil

    mav = mavutil.mavlink
    params = tmp_path / "params.toml"
    sitl = sitl_factory(params_file=params, speedup="2")
    gcs = gcs_connection(sitl)
    # a parameter set over MAVLink is on disk once echoed
    gcs.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", 7.0, mav.MAV_PARAM_TYPE_REAL32)
    wait_msg_type(
        gcs, "PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE" and m.param_value == 7
    )
    assert "MPC_XY_CRUISE = 7.0" in params.read_text()

    # what it cannot or will not do
    assert refused(gcs, 3, cmd=REBOOT)[0] == mav.MAV_RESULT_UNSUPPORTED  # bootloader
    result, text = refused(gcs, 0, 1, cmd=REBOOT)  # onboard computer
    assert result == mav.MAV_RESULT_UNSUPPORTED and "onboard computer" in text
    assert refused(gcs, 7, cmd=REBOOT)[0] == mav.MAV_RESULT_DENIED
    assert refused(gcs, 0.5, cmd=REBOOT)[0] == mav.MAV_RESULT_DENIED
    assert refused(gcs, 0, cmd=REBOOT)[0] == mav.MAV_RESULT_ACCEPTED  # nothing for the autopilot
    # armed: refused with the reason
    assert refused(gcs, 1, 21196, cmd=400)[0] == mav.MAV_RESULT_ACCEPTED  # force-arm
    result, text = refused(gcs, 1, cmd=REBOOT)
    assert result == mav.MAV_RESULT_DENIED and "disarm first" in text
    assert refused(gcs, 0, 21196, cmd=400)[0] == mav.MAV_RESULT_ACCEPTED  # disarm

    # reboot: acknowledged, then the vehicle starts again in the same process
    before = boot_ms(gcs)
    assert before > 1000
    gcs.mav.command_long_send(1, 1, REBOOT, 0, 1, *[math.nan] * 6)
    end = time.monotonic() + 60
    result, texts, booted, restarted = None, [], False, False
    while time.monotonic() < end and not (booted and restarted and result is not None):
        m = gcs.recv_match(
            type=["COMMAND_ACK", "STATUSTEXT", "HEARTBEAT", "ATTITUDE"], blocking=True, timeout=1
        )
        if m is None:
            continue
        if m.get_type() == "COMMAND_ACK" and m.command == REBOOT:
            result = m.result
        elif m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        elif m.get_type() == "HEARTBEAT" and m.system_status == mav.MAV_STATE_BOOT:
            booted = True
        elif m.get_type() == "ATTITUDE" and m.time_boot_ms < before:
            restarted = True
    assert result == mav.MAV_RESULT_ACCEPTED and "Rebooting" in "".join(texts)
    assert booted and restarted, (booted, restarted)
    assert sitl.proc.poll() is None  # the same process
    # parameters come from the file again
    gcs.mav.param_request_read_send(1, 1, b"MPC_XY_CRUISE", -1)
    p = wait_msg_type(gcs, "PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE")
    assert p.param_value == pytest.approx(7.0)
    hb = wait_msg_type(gcs, "HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED

    # shutdown: acknowledged, and the process ends cleanly
    assert refused(gcs, 2, cmd=REBOOT)[0] == mav.MAV_RESULT_ACCEPTED
    assert sitl.proc.wait(timeout=30) == 0
    gcs.close()
