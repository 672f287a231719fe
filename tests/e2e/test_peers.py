"""Who gets telemetry from the real trirotor-sitl: senders of valid frames, until they go quiet.

Issue 11 defect 10: one garbage datagram from each of 40 source ports made 40 permanent
telemetry destinations (still served after 45 s of silence; SYS_STATUS load 84 -> 145 permille).
"""

from __future__ import annotations

import os
import socket
import time

import pytest
from pymavlink import mavutil

from .conftest import barrier, wait_sim_time

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_garbage_senders_get_nothing(sitl_factory):
    sitl = sitl_factory()
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=255, source_component=190
    )
    barrier(conn)
    socks = []
    try:
        for _ in range(40):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.sendto(os.urandom(64), ("127.0.0.1", sitl.listen_port))
            socks.append(s)
        barrier(conn)
        wait_sim_time(conn, 2.0)  # a peer gets ~300 frames of telemetry in that time
        for s in socks:
            s.settimeout(0.0)
            with pytest.raises(BlockingIOError):
                s.recv(65535)
    finally:
        for s in socks:
            s.close()
        conn.close()


def test_a_peer_that_goes_quiet_stops_getting_telemetry(sitl_factory):
    sitl = sitl_factory("--peer-timeout", "2")
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=255, source_component=190
    )
    barrier(conn)  # a valid frame: it is a peer and gets telemetry
    assert conn.recv_match(type="ATTITUDE", blocking=True, timeout=5) is not None
    # now silent: within the timeout (+ up to 1 s until the vehicle looks) the stream stops
    deadline = time.monotonic() + 30
    stopped = False
    while time.monotonic() < deadline and not stopped:
        stopped = conn.recv_match(blocking=True, timeout=1.5) is None
    assert stopped, "still served after going quiet"
    barrier(conn)  # speaking again makes it a peer again
    assert conn.recv_match(type="ATTITUDE", blocking=True, timeout=5) is not None
    conn.close()
