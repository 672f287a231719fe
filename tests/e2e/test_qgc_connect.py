"""QGroundControl's initial connect sequence, replayed step by step against the real emulator.

QGroundControl cannot be installed here, so this test does what its source does on connect
(``src/Vehicle/InitialConnectStateMachine.cc``, ``StandardModes.cc``,
``ComponentInformation/RequestMetaDataTypeStateMachine.cc``, ``ParameterManager.cc``,
``MissionManager``), as system 255 component 190, on the UDP port a QGC would listen on:

1. REQUEST_MESSAGE(AUTOPILOT_VERSION) to component 1  -> ACK + AUTOPILOT_VERSION
2. REQUEST_MESSAGE(AVAILABLE_MODES, param2 = 0)        -> ACK + every mode, last index = count
3. REQUEST_MESSAGE(COMPONENT_METADATA), then the deprecated COMPONENT_INFORMATION -> an
   immediate ACK each (UNSUPPORTED: we serve no metadata files, QGC moves on at once)
4. PARAM_REQUEST_READ "_HASH_CHECK" (PX4 parameter cache), then PARAM_REQUEST_LIST to
   component 0 -> every PARAM_VALUE, indices 0..count-1 with one constant count
5. MISSION_REQUEST_LIST for mission, fence and rally -> MISSION_COUNT each (fence and rally 0)

Each step must be answered well inside the time QGC waits before it retries (1.2 s for a
command ACK; 3 s of silence before it re-asks missing parameters), so a real QGC connects
without ever hitting a timeout. The waits below are those limits, not speed measurements.
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

pytestmark = pytest.mark.e2e

QGC_ACK_TIMEOUT_S = 1.2  # QGC Vehicle: MAV_CMD ack timeout before a retry
QGC_PARAM_SILENCE_S = 3.0  # QGC ParameterManager: silence before re-requesting missing params
MAV_CMD_REQUEST_MESSAGE = 512
AUTOPILOT_VERSION, AVAILABLE_MODES = 148, 435
COMPONENT_INFORMATION, COMPONENT_METADATA = 395, 397


class Qgc:
    """A pymavlink connection that behaves like QGC on its UDP port (255/190, GCS heartbeat)."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self._last_hb = 0.0
        self.backlog: list = []

    def heartbeat(self) -> None:
        if time.monotonic() - self._last_hb > 0.5:
            self.conn.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4
            )
            self._last_hb = time.monotonic()

    def recv(self, types, timeout: float, cond=lambda m: True):
        """The first vehicle message of ``types`` meeting ``cond``, in arrival order.

        Like QGC, it keeps everything it reads: a message that arrives before the ACK it
        belongs to (REQUEST_MESSAGE answers may) is still found by the next call.
        """
        types = {types} if isinstance(types, str) else set(types)
        end = time.monotonic() + timeout
        while True:
            for i, m in enumerate(self.backlog):
                if m.get_type() in types and cond(m):
                    del self.backlog[i]
                    return m
            if time.monotonic() >= end:
                return None
            self.heartbeat()
            m = self.conn.recv_match(blocking=True, timeout=0.05)
            if m is not None and m.get_srcSystem() == 1 and m.get_type() != "BAD_DATA":
                self.backlog.append(m)
                del self.backlog[:-2000]

    def request_message(self, msg_id: int, param2: float = 0.0) -> None:
        self.conn.mav.command_long_send(
            1, 1, MAV_CMD_REQUEST_MESSAGE, 0, msg_id, param2, 0, 0, 0, 0, 0
        )

    def ack_for(self, command: int, msg_id: int):
        return self.recv(
            "COMMAND_ACK",
            QGC_ACK_TIMEOUT_S,
            lambda m: m.command == command and m.result_param2 in (0, msg_id),
        )


def test_qgc_initial_connect_sequence_completes_without_timeouts(sitl):
    qgc = Qgc(sitl.gcs_port)
    hb = qgc.recv("HEARTBEAT", 10.0, lambda m: m.get_srcComponent() == 1)
    assert hb is not None, "no vehicle heartbeat"
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    assert hb.type == mavutil.mavlink.MAV_TYPE_TRICOPTER
    assert hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

    # 1. AUTOPILOT_VERSION
    qgc.request_message(AUTOPILOT_VERSION)
    ack = qgc.ack_for(MAV_CMD_REQUEST_MESSAGE, AUTOPILOT_VERSION)
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    ver = qgc.recv("AUTOPILOT_VERSION", QGC_ACK_TIMEOUT_S)
    assert ver is not None
    caps = ver.capabilities
    assert caps & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert caps & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2

    # 2. Standard modes: all at once (param2 = 0), complete when mode_index == number_modes.
    qgc.request_message(AVAILABLE_MODES, 0)
    ack = qgc.ack_for(MAV_CMD_REQUEST_MESSAGE, AVAILABLE_MODES)
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    modes = {}
    while True:
        m = qgc.recv("AVAILABLE_MODES", QGC_ACK_TIMEOUT_S)
        assert m is not None, f"AVAILABLE_MODES stopped after {len(modes)}"
        modes[m.mode_index] = m
        if m.mode_index >= m.number_modes:
            break
    assert sorted(modes) == list(range(1, m.number_modes + 1))
    names = {
        (mm.mode_name.decode() if isinstance(mm.mode_name, bytes) else mm.mode_name)
        for mm in modes.values()
    }
    assert {"Mission", "Hold", "Return", "Land", "Takeoff", "Position", "Offboard"} <= names
    hold = next(mm for mm in modes.values() if "Hold" in str(mm.mode_name))
    assert hold.custom_mode == (4 << 16) | (3 << 24)  # PX4 AUTO.LOITER, as in the HEARTBEAT
    current = qgc.recv("CURRENT_MODE", 2.0)
    assert current is not None and current.custom_mode == hb.custom_mode

    # 3. Component metadata (the vehicle publishes its parameter metadata over MAVLink FTP, as
    # PX4 does): accepted at once; the deprecated component information: refused at once.
    for msg_id, result in (
        (COMPONENT_METADATA, mavutil.mavlink.MAV_RESULT_ACCEPTED),
        (COMPONENT_INFORMATION, mavutil.mavlink.MAV_RESULT_UNSUPPORTED),
    ):
        qgc.request_message(msg_id)
        ack = qgc.ack_for(MAV_CMD_REQUEST_MESSAGE, msg_id)
        assert ack is not None, f"no COMMAND_ACK for REQUEST_MESSAGE({msg_id})"
        assert ack.result == result, (msg_id, ack.result)

    # 4. Parameters: PX4 hash check first, then the whole list from component 0.
    qgc.conn.mav.param_request_read_send(1, 1, b"_HASH_CHECK", -1)
    hash_value = qgc.recv("PARAM_VALUE", QGC_ACK_TIMEOUT_S, lambda m: m.param_id == "_HASH_CHECK")
    assert hash_value is not None
    qgc.conn.mav.param_request_list_send(1, 0)
    seen: dict[int, str] = {}
    counts = set()
    while True:
        m = qgc.recv("PARAM_VALUE", QGC_PARAM_SILENCE_S, lambda m: m.param_index != 65535)
        if m is None:
            break
        seen[m.param_index] = m.param_id
        counts.add(m.param_count)
        if len(seen) == m.param_count:
            break
    assert len(counts) == 1, f"param_count changed during the download: {counts}"
    (count,) = counts
    assert sorted(seen) == list(range(count)), "missing parameters: QGC would re-request"
    for name in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "NAV_ACC_RAD", "MPC_XY_VEL_MAX"):
        assert name in seen.values()

    # 5. Mission, fence and rally downloads.
    for mission_type, expect_empty in ((0, False), (1, True), (2, True)):
        qgc.conn.mav.mission_request_list_send(1, 1, mission_type)
        c = qgc.recv(
            "MISSION_COUNT", QGC_ACK_TIMEOUT_S, lambda m, t=mission_type: m.mission_type == t
        )
        assert c is not None, f"no MISSION_COUNT for mission_type {mission_type}"
        if expect_empty:
            assert c.count == 0
        for seq in range(c.count):
            qgc.conn.mav.mission_request_int_send(1, 1, seq, mission_type)
            assert qgc.recv("MISSION_ITEM_INT", QGC_ACK_TIMEOUT_S) is not None
        qgc.conn.mav.mission_ack_send(1, 1, 0, mission_type)
    # Still connected and healthy at the end: the vehicle kept beating.
    assert qgc.recv("HEARTBEAT", 2.0, lambda m: m.get_srcComponent() == 1) is not None
    qgc.conn.close()
