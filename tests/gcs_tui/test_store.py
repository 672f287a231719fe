"""The telemetry store: what the screens read after the reader thread ingested messages."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_tui.store import RingSeries, TelemetryStore, internals_group, quaternion_to_euler_deg
from tests.gcs_tui.flight_data import PX4_OFFBOARD, Radio, feed, flight, heartbeat, quat


@pytest.fixture(scope="module")
def recorded() -> TelemetryStore:
    store = TelemetryStore()
    feed(store, flight())
    return store


def test_vehicle_state_after_a_recorded_flight(recorded):
    v = recorded.view(20.0)
    assert (v.system_id, v.component_id, v.autopilot, v.mav_type) == (1, 1, 12, 15)
    assert v.armed and v.mode == "POSCTL" and v.connected
    assert v.roll_deg == pytest.approx(5.0, abs=1e-3)  # the step has settled (tau 0.15 s)
    assert v.roll_sp_deg == pytest.approx(5.0, abs=1e-3)
    assert v.yaw_sp_deg == pytest.approx(30.0, abs=1e-3)
    assert v.thrust_sp == pytest.approx(0.52)
    assert v.alt_m == pytest.approx(10.0 + 0.2 * math.sin(0.3 * 20.0), abs=1e-3)
    assert (v.battery_v, v.battery_pct, v.gps_fix, v.gps_sats) == (11.87, 87.0, 3, 12)
    assert v.landed_state == 2 and v.prearm_ok is True
    assert v.lat_deg == pytest.approx(47.397742) and v.lon_deg == pytest.approx(8.545594)
    assert len(v.internals) == 4 * 4 * 3 + 1  # 16 F-Hybrid vectors and one named value
    assert v.internals["G.phi.x"] == pytest.approx(0.667, abs=1e-3)  # G_R back at rest
    assert v.internals["cpu_load"] == pytest.approx(0.31)


def test_plot_series_are_decimated_to_50_hz_and_windowed(recorded):
    t, roll = recorded.window(["roll"], 10.0)["roll"]
    assert t[0] >= 10.0 and t[-1] == pytest.approx(20.0)
    assert np.all(np.diff(t) >= 0.02 - 1e-9)
    assert roll[-1] == pytest.approx(5.0, abs=1e-3)
    t_sp, sp = recorded.window(["roll_sp"], 0.0)["roll_sp"]
    assert sp[t_sp < 5.0].max() == pytest.approx(0.0, abs=1e-6)
    assert sp[t_sp >= 5.0].min() == pytest.approx(5.0, abs=1e-6)


def test_messages_log_keeps_statustext_and_command_acks_in_order(recorded):
    lines = recorded.messages_after(0)
    assert [ln.text for ln in lines][:3] == [
        "Takeoff to 10.0 m",
        "Offboard: roll step 5 deg",
        "Battery below 90 %",
    ]
    ack = [ln for ln in lines if ln.source == "ack"]
    assert ack[0].text == "SET MODE: ACCEPTED" and ack[0].severity == 6
    assert recorded.messages_after(lines[-1].seq) == []


def test_link_is_lost_after_the_timeout_without_heartbeat(recorded):
    assert recorded.view(20.0 + 3.4).connected
    v = recorded.view(20.0 + 3.6)
    assert not v.connected and v.ever_connected and v.heartbeat_age_s == pytest.approx(3.6)


def test_packet_rate_drops_and_bad_frames_are_counted():
    store = TelemetryStore()
    radio = Radio()
    for k in range(200):  # 100 msg/s for 2 s
        for m in radio.roundtrip(
            heartbeat() if k % 100 == 0 else mavlink2.MAVLink_attitude_message(k, 0, 0, 0, 0, 0, 0)
        ):
            store.ingest(m, k / 100.0)
    assert store.view(1.99).packet_rate_hz == 100.0
    assert store.type_counts() == {"HEARTBEAT": 2, "ATTITUDE": 198}
    assert store.view(3.5).packet_rate_hz == 0.0  # silence
    radio.wire(mavlink2.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))  # sent, never arrives
    radio.wire(mavlink2.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))
    for m in radio.roundtrip(mavlink2.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0)):
        store.ingest(m, 2.01)
    frame = bytearray(radio.wire(mavlink2.MAVLink_attitude_message(0, 0.1, 0, 0, 0, 0, 0)))
    frame[-1] ^= 0xFF  # corrupt the CRC
    for m in radio.rx.parse_buffer(bytes(frame)) or []:
        store.ingest(m, 2.02)
    v = store.view(2.02)
    assert v.lost == 2 and v.bad_data == 1
    assert v.roll_deg == 0.0  # the corrupted frame changed nothing


def test_only_the_autopilot_of_the_first_vehicle_defines_the_state():
    store = TelemetryStore()
    gcs = Radio(sysid=255, compid=190)
    for m in gcs.roundtrip(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)):
        store.ingest(m, 0.0)
    camera = Radio(sysid=1, compid=100)
    for m in camera.roundtrip(heartbeat()):
        store.ingest(m, 0.0)
    assert store.view(0.0).system_id is None
    feed(store, [(0.1, heartbeat(PX4_OFFBOARD, armed=False))])
    other = Radio(sysid=2, compid=1)
    for m in other.roundtrip(mavlink2.MAVLink_attitude_message(0, 1.0, 0, 0, 0, 0, 0)):
        store.ingest(m, 0.2)
    v = store.view(0.2)
    assert (v.system_id, v.mode, v.armed, v.roll_deg) == (1, "OFFBOARD", False, None)


def test_long_statustext_chunks_are_joined_and_prearm_reasons_kept():
    store = TelemetryStore()
    feed(store, [(0.0, heartbeat(armed=False))])
    part1 = b"Preflight Fail: " + b"x" * 34
    assert len(part1) == 50
    feed(
        store,
        [
            (0.1, mavlink2.MAVLink_statustext_message(3, part1, 7, 0)),
            (0.2, mavlink2.MAVLink_statustext_message(3, b"battery low", 7, 1)),
            (
                0.3,
                mavlink2.MAVLink_sys_status_message(
                    0x10000000, 0x10000000, 0, 310, 11870, 820, 87, 0, 0, 0, 0, 0, 0
                ),
            ),
        ],
    )
    v = store.view(0.3)
    assert v.prearm_ok is False
    assert v.prearm_reasons == (part1.decode() + "battery low",)
    assert store.messages_after(0)[-1].text.endswith("xbattery low")
    assert store.view(40.0).prearm_reasons == ()  # reasons older than 30 s are dropped


def test_parameters_are_tracked_by_index():
    store = TelemetryStore()
    feed(store, [(0.0, heartbeat())])
    feed(
        store,
        [
            (0.1, mavlink2.MAVLink_param_value_message(b"MPC_THR_HOVER", 0.5, 9, 3, 0)),
            (0.2, mavlink2.MAVLink_param_value_message(b"MIS_TAKEOFF_ALT", 2.5, 9, 3, 2)),
        ],
    )
    v = store.view(0.2)
    assert (v.param_count, v.params_received) == (3, 2)
    assert store.missing_param_indices() == [1]
    assert store.param("MPC_THR_HOVER").value == 0.5


def test_ring_series_wraps_in_time_order():
    s = RingSeries(capacity=5, min_interval_s=0.0)
    for k in range(12):
        s.append(float(k), 10.0 * k)
    t, v = s.window(-1.0)
    assert list(t) == [7.0, 8.0, 9.0, 10.0, 11.0] and list(v) == [70, 80, 90, 100, 110]
    s.append(12.0, math.nan)  # NaN never reaches a plot
    assert s.last() == 110.0 and len(s) == 5


def test_internals_are_grouped_by_prefix_and_vector():
    assert internals_group("GR_roll") == "GR"
    assert internals_group("th_r.x") == "th_r"
    assert internals_group("theta2") == "theta"
    assert internals_group("e") == "e"


@pytest.mark.parametrize("rpy", [(10.0, -5.0, 170.0), (0.0, 0.0, -90.0), (-30.0, 20.0, 45.0)])
def test_quaternion_to_euler_inverts_the_zyx_construction(rpy):
    q = quat(*(math.radians(a) for a in rpy))
    assert quaternion_to_euler_deg(*q) == pytest.approx(rpy, abs=1e-9)
