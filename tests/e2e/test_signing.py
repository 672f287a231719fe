"""MAVLink 2 signing against the real trirotor-sitl, with pymavlink's own signing as the client.

Each case of issue 11's defect 9, plus key setup with SETUP_SIGNING over a serial link.
Negative cases ("refused") are proven by events: a later frame from the same client is answered
(so the earlier one was processed), the vehicle's counters moved, and simulated time passed.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from .conftest import barrier, drain, wait_sim_time

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

PASSPHRASE = "a long shared passphrase"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
EPOCH_2015_S = 1420070400


def _signed(port: int, sysid: int = 255, link_id: int = 0, key: bytes = KEY):
    """A signed pymavlink client that sends first (udpout to the vehicle's --listen port)."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190
    )
    conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return conn


def _start(sitl_factory, tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text(PASSPHRASE + "\n")
    return sitl_factory("--signing-key", str(key_file))


def _param(conn, name: bytes, timeout: float = 5.0) -> float:
    barrier(conn)  # earlier replies are in; what follows answers this request
    drain(conn)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        conn.mav.param_request_read_send(1, 1, name, -1)
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None and m.param_id == name.decode():
            return m.param_value
    raise TimeoutError(f"no PARAM_VALUE for {name!r}")


def _set(conn, name: bytes, value: float, timeout: float = 5.0) -> float:
    barrier(conn)
    drain(conn)
    conn.mav.param_set_send(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32)
    deadline = time.monotonic() + timeout
    seen = None
    while time.monotonic() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None and m.param_id == name.decode():
            seen = m.param_value
            if seen == value:  # an echo of an earlier set (it waits for the disk) may come first
                return seen
    if seen is None:
        raise TimeoutError(f"no echo for {name!r}")
    return seen


def _errors_comm(conn, at_least: int, timeout: float = 10.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = conn.recv_match(type="SYS_STATUS", blocking=True, timeout=1.0)
        if st is not None and st.errors_comm >= at_least:
            return st.errors_comm
    raise TimeoutError(f"errors_comm never reached {at_least}")


def test_a_signed_client_works_and_its_captured_frame_replayed_elsewhere_is_refused(
    sitl_factory, tmp_path
):
    sitl = _start(sitl_factory, tmp_path)
    conn = _signed(sitl.listen_port)
    conn.mav.heartbeat_send(6, 8, 0, 0, 4)
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    assert hb is not None and hb.get_signed()  # the vehicle signs what it sends
    # capture a signed PARAM_SET as it goes on the wire
    captured = conn.mav.param_set_encode(1, 1, b"SIM_WIND_E", 3.0, 9).pack(conn.mav)
    conn.mav.seq = (conn.mav.seq + 1) & 0xFF
    conn.write(captured)
    assert _param(conn, b"SIM_WIND_E") == 3.0
    assert _set(conn, b"SIM_WIND_E", 0.0) == 0.0
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # another source port
    try:
        attacker.sendto(captured, ("127.0.0.1", sitl.listen_port))
        barrier(conn)  # the client's next frame is answered ...
        _errors_comm(conn, 1)  # ... and the replay was counted as refused
        assert _param(conn, b"SIM_WIND_E") == 0.0  # defect 9a: it used to be 3 again
        attacker.settimeout(0.0)
        with pytest.raises(BlockingIOError):
            attacker.recv(65535)  # and the replaying address got nothing back
    finally:
        attacker.close()


def test_a_new_stream_is_fresh_against_the_vehicles_time_now(sitl_factory, tmp_path):
    sitl = _start(sitl_factory, tmp_path)
    conn = _signed(sitl.listen_port)
    barrier(conn)
    wait_sim_time(conn, 4.0)  # the vehicle has run a few seconds
    # stamped 62 s before now: > 1 min behind the vehicle's time (defect 9b: it was judged
    # against the time the vehicle started, so anything within a minute of start passed)
    old = _signed(sitl.listen_port, sysid=200)
    old.mav.signing.timestamp = int((time.time() - 62 - EPOCH_2015_S) * 1e5)
    old.mav.ping_send(1, 77, 0, 0)
    fresh = _signed(sitl.listen_port, sysid=201)
    fresh.mav.signing.timestamp = int((time.time() - 30 - EPOCH_2015_S) * 1e5)
    barrier(fresh)  # 30 s behind: accepted and answered
    _errors_comm(conn, 1)  # the stale one was processed and refused
    old.port.settimeout(0.0)
    assert old.recv_msg() is None  # no reply to it, and it is no peer
    for c in (old, fresh):
        c.close()


def test_a_forged_frame_does_not_lock_the_real_client_out(sitl_factory, tmp_path):
    sitl = _start(sitl_factory, tmp_path)
    conn = _signed(sitl.listen_port, link_id=3)
    barrier(conn)
    # same source address, same ids, same link id, wrong key, timestamp 2^47 (defect 9c)
    forger = M.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key = os.urandom(32)
    forger.signing.sign_outgoing = True
    forger.signing.link_id = 3
    forger.signing.timestamp = 2**47
    conn.write(forger.ping_encode(1, 1, 0, 0).pack(forger))
    _errors_comm(conn, 1)
    barrier(conn)  # still answered
    assert _set(conn, b"SIM_WIND_N", 1.5) == 1.5


def test_unsigned_senders_are_no_peers_and_get_nothing(sitl_factory, tmp_path):
    sitl = _start(sitl_factory, tmp_path)
    conn = _signed(sitl.listen_port)
    barrier(conn)
    plain = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=254, source_component=190
    )
    for _ in range(5):
        plain.mav.heartbeat_send(6, 8, 0, 0, 4)
    plain.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # arm: must not happen
    _errors_comm(conn, 6)  # all six were processed and refused
    wait_sim_time(conn, 1.0)  # a peer would have had ~150 frames of telemetry by now
    plain.port.settimeout(0.0)
    with pytest.raises(BlockingIOError):
        plain.port.recv(65535)  # defect 9d: it used to get the whole telemetry
    drain(conn)
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    plain.close()


def test_setup_signing_over_serial_sets_the_key_udp_clients_then_need(sitl_factory, tmp_path):
    master, slave = os.openpty()
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex() + "\n")  # the vehicle starts with the old key
    try:
        sitl = sitl_factory(
            "--serial", f"{os.ttyname(slave)}:115200", "--signing-key", str(key_file)
        )
        new_key = hashlib.sha256(b"set over the serial link").digest()
        mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        os.write(master, mav.setup_signing_encode(1, 1, list(new_key), 0).pack(mav))
        verify = M.MAVLink(None)
        verify.signing.secret_key = new_key
        verify.robust_parsing = True
        deadline = time.monotonic() + 10
        ok = None
        while time.monotonic() < deadline and ok is None:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                data = b""
            for m in verify.parse_buffer(data) or []:
                if m.get_type() == "STATUSTEXT" and "signing key set" in m.text:
                    ok = m
        assert ok is not None and ok.get_signed()  # answered, signed with the new key
        assert bytes.fromhex(key_file.read_text().strip()) == new_key  # stored
        assert key_file.stat().st_mode & 0o777 == 0o600
        conn = _signed(sitl.listen_port, key=new_key)
        barrier(conn)  # UDP clients with the new key are served
        old = _signed(sitl.listen_port, sysid=250, key=KEY)
        old.mav.ping_send(1, 1, 0, 0)
        _errors_comm(conn, 1)
        # and over UDP nobody can change it, even with the key
        conn.mav.setup_signing_send(1, 1, [7] * 32, 0)
        deadline = time.monotonic() + 5
        refused = None
        while time.monotonic() < deadline and refused is None:
            m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if m is not None and "SETUP_SIGNING refused" in m.text:
                refused = m
        assert refused is not None
        barrier(conn)
    finally:
        os.close(master)
        os.close(slave)
