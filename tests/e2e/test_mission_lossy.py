"""Mission upload and download through a link that drops, duplicates and reorders 30 % of frames.

The client is pymavlink with the retry behaviour the protocol asks of a ground station (resend
the last message after a silence). An upload over the bad link either completes with exactly
the mission sent, or fails cleanly (MISSION_ACK error or silence) with the old mission intact;
a broken-off upload never leaves half a mission on the vehicle.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from autopilot.geo import DEFAULT_HOME, Home
from tests.e2e.lossy_proxy import LossyUdpProxy

pytestmark = pytest.mark.e2e

HOME = Home(*DEFAULT_HOME)
M = mavutil.mavlink
NAN = math.nan


def mission(n: int, alt: float) -> list[tuple]:
    """(frame, command, p1..p4, x, y, z) for a takeoff and n-1 waypoints."""
    items = [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, alt)]
    for i in range(1, n):
        lat, lon, _ = HOME.ned_to_geodetic(10.0 * i, 5.0 * (i % 3), 0.0)
        items.append(
            (
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                M.MAV_CMD_NAV_WAYPOINT,
                float(i % 2),
                2.0,
                0,
                NAN,
                round(lat * 1e7),
                round(lon * 1e7),
                alt + i,
            )
        )
    return items


class Client:
    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self._hb = 0.0

    def beat(self) -> None:
        if time.monotonic() - self._hb > 0.5:
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)
            self._hb = time.monotonic()

    def recv(self, types, timeout: float):
        m = self.conn.recv_match(type=types, blocking=True, timeout=timeout)
        self.beat()
        return m if m is not None and m.get_srcSystem() == 1 else None

    def send_item(self, items, seq: int) -> None:
        f, c, p1, p2, p3, p4, x, y, z = items[seq]
        self.conn.mav.mission_item_int_send(1, 1, seq, f, c, 0, 1, p1, p2, p3, p4, x, y, z, 0)

    def upload(self, items, deadline_s: float = 60.0, retry_s: float = 0.4, serve=None):
        """Upload; returns the MISSION_ACK type, or None if it never came.

        ``serve(seq)`` may return False to stop answering (a client that goes away).
        """
        self.conn.mav.mission_count_send(1, 1, len(items), 0)
        last = ("count",)
        t_last = time.monotonic()
        end = time.monotonic() + deadline_s
        while time.monotonic() < end:
            m = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.05)
            if m is None:
                if time.monotonic() - t_last > retry_s:
                    if last[0] == "count":
                        self.conn.mav.mission_count_send(1, 1, len(items), 0)
                    else:
                        self.send_item(items, last[1])
                    t_last = time.monotonic()
                continue
            if m.get_type() == "MISSION_ACK":
                if m.mission_type == 0 and (m.type != 0 or last[0] == "item"):
                    return m.type
                continue
            if not 0 <= m.seq < len(items):
                continue
            if serve is not None and not serve(m.seq):
                return None
            self.send_item(items, m.seq)
            last, t_last = ("item", m.seq), time.monotonic()
        return None

    def download(self, deadline_s: float = 60.0, retry_s: float = 0.4):
        """The vehicle's mission as a list of tuples like :func:`mission` gives."""
        end = time.monotonic() + deadline_s
        count = None
        while count is None and time.monotonic() < end:
            self.conn.mav.mission_request_list_send(1, 1, 0)
            t0 = time.monotonic()
            while time.monotonic() - t0 < retry_s and count is None:
                m = self.recv("MISSION_COUNT", 0.05)
                if m is not None and m.mission_type == 0:
                    count = m.count
        assert count is not None, "no MISSION_COUNT"
        got: dict[int, tuple] = {}
        while len(got) < count and time.monotonic() < end:
            seq = min(set(range(count)) - set(got))
            self.conn.mav.mission_request_int_send(1, 1, seq, 0)
            t0 = time.monotonic()
            while time.monotonic() - t0 < retry_s:
                m = self.recv("MISSION_ITEM_INT", 0.05)
                if m is not None and m.seq not in got:
                    got[m.seq] = (
                        m.frame,
                        m.command,
                        m.param1,
                        m.param2,
                        m.param3,
                        m.param4,
                        m.x,
                        m.y,
                        m.z,
                    )
                    if m.seq == seq:
                        break
        assert len(got) == count, f"download incomplete: {len(got)}/{count}"
        self.conn.mav.mission_ack_send(1, 1, 0, 0)
        return [got[i] for i in range(count)]


def same(a: list[tuple], b: list[tuple]) -> bool:
    def norm(t):
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else round(v, 3) for v in t)

    return [norm(t) for t in a] == [norm(t) for t in b]


@pytest.mark.parametrize("seed", [1, 2])
def test_upload_through_a_lossy_link_completes_or_keeps_the_old_mission(sitl, seed):
    direct = Client(sitl.listen_port)
    old = mission(3, 8.0)
    assert direct.upload(old) == 0
    new = mission(12, 15.0)
    with LossyUdpProxy(sitl.listen_port, seed=seed) as proxy:
        lossy = Client(proxy.port)
        result = lossy.upload(new)
        stats = proxy.stats
        assert stats["up"].dropped and stats["down"].dropped  # the link really was bad
        assert stats["up"].duplicated and stats["up"].reordered
        # Reading it back over the same bad link gives exactly what the vehicle holds.
        back_lossy = lossy.download()
    back = direct.download()
    assert same(back, back_lossy)
    if result == 0:
        assert same(back, new), "accepted, but the vehicle holds something else"
    else:
        assert same(back, old), f"failed ({result}) and the old mission is gone"
    assert result == 0, f"with retries the upload should get through; ack {result}"


def test_abandoned_upload_times_out_and_keeps_the_old_mission(sitl):
    direct = Client(sitl.listen_port)
    old = mission(4, 9.0)
    assert direct.upload(old) == 0
    quitter = Client(sitl.listen_port)
    # Serve the first three items, then go silent: the vehicle re-requests, then cancels.
    assert quitter.upload(mission(10, 20.0), serve=lambda seq: seq < 3, deadline_s=10) is None
    ack = quitter.recv("MISSION_ACK", 8.0)
    assert ack is not None and ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert same(direct.download(), old)


def test_unsupported_item_is_refused_at_upload_through_the_lossy_link(sitl):
    direct = Client(sitl.listen_port)
    old = mission(3, 7.0)
    assert direct.upload(old) == 0
    bad = mission(5, 10.0)
    bad[2] = (M.MAV_FRAME_MISSION, M.MAV_CMD_DO_SET_SERVO, 1, 1500, 0, 0, 0, 0, 0)
    with LossyUdpProxy(sitl.listen_port, seed=3) as proxy:
        assert Client(proxy.port).upload(bad) == M.MAV_MISSION_UNSUPPORTED
    assert same(direct.download(), old)
