"""The real ``trirotor-sitl`` process driven with pymavlink over UDP and a serial pty."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from .conftest import barrier, command, drain, gcs_connection, wait_heartbeat

pytestmark = pytest.mark.e2e
M = mavutil.mavlink
NAN = float("nan")


def _params(conn, timeout=10.0) -> dict[str, tuple[float, int, int]]:
    conn.mav.param_request_list_send(1, 0)  # QGC sends it to component 0
    got: dict[str, tuple[float, int, int]] = {}
    count = None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is None:
            continue
        got[m.param_id] = (m.param_value, m.param_index, m.param_count)
        count = m.param_count
        if count is not None and len(got) == count:
            break
    return got


def _read(conn, name):
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.3)
        if m is not None and m.param_id == name:
            return m
    raise TimeoutError(name)


def _set(conn, name, value):
    conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.3)
        if m is not None and m.param_id == name:
            return m
    raise TimeoutError(name)


def _heartbeat(conn):
    return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)


def test_identity_boot_then_standby(sitl_factory):
    sitl = sitl_factory(wait=False)
    conn = wait_heartbeat(sitl.gcs_port, ready=False, timeout=30)
    hb = conn.messages["HEARTBEAT"]
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_TRICOPTER, M.MAV_AUTOPILOT_PX4)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        hb = _heartbeat(conn)
        if hb is not None and hb.system_status == M.MAV_STATE_STANDBY:
            break
    assert hb.system_status == M.MAV_STATE_STANDBY
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "STABILIZED"
    assert hb.get_header().mlen > 0 and conn.mavlink20()


def test_parameters_list_set_refuse_and_persist_across_restart(sitl_factory, tmp_path):
    params_file = tmp_path / "persist.toml"
    sitl = sitl_factory(params_file=params_file, sub="a")
    conn = gcs_connection(sitl)
    got = _params(conn)
    (count,) = {c for _, _, c in got.values()}
    assert len(got) == count > 60
    assert sorted(i for _, i, _ in got.values()) == list(range(count))
    echo = _set(conn, "SIM_WIND_N", 3.5)
    assert echo.param_value == 3.5 and echo.param_type == M.MAV_PARAM_TYPE_REAL32
    refused = _set(conn, "SIM_WIND_N", 1e6)
    assert refused.param_value == 3.5  # the old value: the set was refused
    assert _set(conn, "SIM_WIND_E", NAN).param_value == 0.0
    assert _read(conn, "SIM_WIND_N").param_value == 3.5
    conn.close()
    assert sitl.stop() == 0
    assert "SIM_WIND_N = 3.5" in params_file.read_text()
    again = sitl_factory(params_file=params_file, sub="b")
    conn = gcs_connection(again)
    assert _read(conn, "SIM_WIND_N").param_value == 3.5
    assert _read(conn, "SIM_WIND_E").param_value == 0.0


def test_command_acks_and_no_repeated_side_effects(sitl):
    conn = gcs_connection(sitl)
    assert command(conn, M.MAV_CMD_DO_SET_MODE, 1, 2, 0).result == M.MAV_RESULT_ACCEPTED
    assert command(conn, 400, 1, 0).result == M.MAV_RESULT_ACCEPTED
    assert command(conn, 400, 1, 0, confirmation=1).result == M.MAV_RESULT_ACCEPTED  # a retry
    hb = _heartbeat(conn)
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "ALTCTL"
    assert command(conn, 31000).result == M.MAV_RESULT_UNSUPPORTED
    assert command(conn, 400, NAN).result == M.MAV_RESULT_DENIED
    assert command(conn, M.MAV_CMD_DO_SET_MODE, 1, 77, 0).result == M.MAV_RESULT_DENIED
    assert command(conn, 400, 0, 0).result == M.MAV_RESULT_ACCEPTED
    assert not _heartbeat(conn).base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_message_interval_in_simulated_time_and_one_shot_requests(sitl):
    conn = gcs_connection(sitl)
    ack = command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 4000)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    command(conn, M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    mi = conn.recv_match(type="MESSAGE_INTERVAL", blocking=True, timeout=2)
    assert (mi.message_id, mi.interval_us) == (M.MAVLINK_MSG_ID_ATTITUDE, 4000)
    first = conn.recv_match(type="ATTITUDE", blocking=True, timeout=2).time_boot_ms
    while conn.recv_match(type="ATTITUDE", blocking=True, timeout=2).time_boot_ms < first + 200:
        continue  # drain what was sent at the old rate
    stamps = []
    while len(stamps) < 500:
        m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=2)
        assert m is not None
        stamps.append(m.time_boot_ms)
    # 250 Hz on the vehicle's clock: the stamps (the estimate's time, 100 Hz control) span
    # 2 s of simulated time for 500 messages, none missing
    assert (stamps[-1] - stamps[0]) / 1000.0 == pytest.approx(500 / 250, abs=0.011)
    ack = command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    av = conn.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=2)
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    ack = command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
    home = conn.recv_match(type="HOME_POSITION", blocking=True, timeout=2)
    assert ack.result == M.MAV_RESULT_ACCEPTED and home.latitude == 473977420


def test_attitude_at_250_hz_reaches_three_clients(sitl):
    a = gcs_connection(sitl)
    b = wait_heartbeat(sitl.api_port)
    c = wait_heartbeat(sitl.listen_port, listen=False)
    # Defect 12 was here: a's socket, unread while b and c connected (~2 s of telemetry),
    # was full, and the kernel dropped the ACK. command() now reads the backlog first and the
    # clients ask for 4 MiB buffers.
    command(a, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 4000)
    for conn in (a, b, c):
        drain(conn)
        conn.recv_match(type="ATTITUDE", blocking=True, timeout=2)
    stamps = {id(x): [] for x in (a, b, c)}
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        for conn in (a, b, c):
            while (m := conn.recv_match(type="ATTITUDE", blocking=False)) is not None:
                stamps[id(conn)].append(m.time_boot_ms)
        time.sleep(0.005)
    # a common window on the vehicle's clock, after the rate change reached everyone
    t0 = max(seq[0] for seq in stamps.values()) + 200
    t1 = min(seq[-1] for seq in stamps.values())
    assert t1 - t0 >= 1000
    for seq in stamps.values():
        n = sum(1 for t in seq if t0 <= t < t1)
        # every 4 ms sample reached every client (stamps carry the 100 Hz estimate's time)
        assert n == pytest.approx(250 * (t1 - t0) / 1000.0, abs=2)


def test_bad_input_is_counted_dropped_and_changes_nothing(sitl):
    conn = gcs_connection(sitl)
    mav = conn.mav
    good = mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)
    corrupt = bytearray(good)
    corrupt[-1] ^= 0xFF
    conn.write(bytes(corrupt))  # bad CRC: must not arm
    conn.write(good[: len(good) // 2])  # truncated
    conn.write(os.urandom(300))  # noise
    mav.command_long_send(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # for another system
    mav.command_long_send(1, 42, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # for another component
    mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    mav.set_attitude_target_send(0, 1, 1, 0x07, [NAN, 0, 0, 0], 0, 0, 0, 0.5)
    barrier(conn)  # everything above was handled
    drain(conn)
    hb = _heartbeat(conn)
    assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "STABILIZED"
    st = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
    assert st.errors_comm >= 2 and st.drop_rate_comm > 0
    err = None
    deadline = time.monotonic() + 2
    mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    while err is None and time.monotonic() < deadline:
        err = conn.recv_match(type="PARAM_ERROR", blocking=True, timeout=0.3)
    assert err is not None and err.param_id == "NO_SUCH_PARAM"
    assert command(conn, 400, 1, 0).result == M.MAV_RESULT_ACCEPTED  # still fully alive


def test_tlog_records_both_directions_for_mavlogdump(sitl_factory, tmp_path):
    logdir = tmp_path / "logs"
    sitl = sitl_factory("--log", str(logdir))
    conn = gcs_connection(sitl)
    command(conn, 400, 1, 0)
    command(conn, 400, 1, 0, confirmation=1)  # a client retry: acknowledged, not re-executed
    command(conn, 400, 0, 0)
    conn.close()
    assert sitl.stop() == 0
    # one tlog per link (sequence numbers are per link); the client is on the first link,
    # whose file has the plain name
    (tlog,) = [p for p in logdir.glob("*.tlog") if "-link" not in p.name]
    dump = os.path.join(os.path.dirname(sys.executable), "mavlogdump.py")
    out = subprocess.run(
        [
            sys.executable,
            dump,
            "--types",
            "COMMAND_LONG,COMMAND_ACK,HEARTBEAT,STATUSTEXT",
            str(tlog),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    assert out.count("COMMAND_LONG") == 3 and out.count("COMMAND_ACK") == 3
    assert out.count("text : armed,") == 1  # the retry had no second side effect
    assert out.count("text : disarmed,") == 1
    assert "HEARTBEAT" in out and "type : 15" in out.replace("'type': 15", "type : 15")


def test_serial_link_over_a_pty_pair(sitl_factory):
    master, slave = os.openpty()
    try:
        sitl_factory("--serial", f"{os.ttyname(slave)}:115200")
        mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        deadline = time.monotonic() + 10
        seen, acks = set(), []
        sent = False
        while time.monotonic() < deadline and not acks:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                data = b""
            for m in mav.parse_buffer(data) or []:
                seen.add(m.get_type())
                if m.get_type() == "COMMAND_ACK":
                    acks.append(m)
            if "HEARTBEAT" in seen and not sent:
                os.write(
                    master, mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)
                )
                sent = True
        assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS"} <= seen
        assert acks and acks[0].command == 400 and acks[0].result == M.MAV_RESULT_ACCEPTED
    finally:
        os.close(master)
        os.close(slave)


def test_signed_link_accepts_only_signed_frames(sitl_factory, tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text("a long shared passphrase\n")
    key = hashlib.sha256(b"a long shared passphrase").digest()
    sitl = sitl_factory("--signing-key", str(key_file))
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{sitl.gcs_port}", source_system=255, source_component=190
    )
    conn.setup_signing(key, sign_outgoing=True)
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    assert hb is not None and hb.get_signed()  # the vehicle signs what it sends
    assert command(conn, 400, 1, 0).result == M.MAV_RESULT_ACCEPTED
    assert command(conn, 400, 0, 0).result == M.MAV_RESULT_ACCEPTED
    # the same client without a key: frames are dropped, nothing happens
    plain = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=254, source_component=190
    )
    for _ in range(3):
        plain.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        time.sleep(0.2)
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    st = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
    assert st.errors_comm >= 3
