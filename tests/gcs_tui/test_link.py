"""The MAVLink client against a scripted vehicle over real UDP sockets."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_tui.connection import parse_connection
from gcs_tui.errors import CommandRefused, NoAnswerError
from gcs_tui.link import MavClient, NoVehicleError, TransactionError
from gcs_tui.mav import MavResult
from gcs_tui.missions import load_mission_file
from gcs_tui.offboard import euler_deg_to_quaternion
from gcs_tui.store import TelemetryStore, quaternion_to_euler_deg
from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.fake_vehicle import FakeVehicle

DATA = Path(__file__).parent / "data"


def wait_for(pred, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


@pytest.fixture
def pair():
    port = free_port()
    store = TelemetryStore(link_timeout_s=0.6)
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    with FakeVehicle(port) as vehicle:
        assert wait_for(lambda: store.view(time.monotonic()).connected)
        yield client, vehicle
    client.close()


def test_arm_is_acknowledged_and_the_gcs_heartbeats(pair):
    client, vehicle = pair
    client.commands.arm()
    assert vehicle.armed
    cmd = vehicle.of_type("COMMAND_LONG")[-1]
    assert (cmd.command, cmd.param1, cmd.target_system, cmd.target_component) == (400, 1.0, 1, 1)
    hb = vehicle.of_type("HEARTBEAT")
    assert hb and hb[0].type == 6 and hb[0].get_srcSystem() == 255


def test_a_lost_ack_is_retried_with_confirmation_counted_up(pair):
    client, vehicle = pair
    # the client's own first requests (home position, mode list) must not take the dropped ack
    assert wait_for(
        lambda: len([m for m in vehicle.of_type("COMMAND_LONG") if m.command == 512]) >= 2
    )
    time.sleep(0.2)
    vehicle.drop_acks = 1
    assert client.commands.command_long(400, (1.0,), timeout_s=0.2) == 0
    sent = [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 400]
    assert [m.confirmation for m in sent] == [0, 1]


def test_refusals_and_silence_become_clear_errors(pair):
    client, vehicle = pair
    vehicle.ack_result = 2
    with pytest.raises(CommandRefused, match="arm refused: DENIED") as refused:
        client.commands.arm()
    assert refused.value.result == MavResult.DENIED and refused.value.may_force
    # Another command than the arm, and only its acks dropped: failed once in a -n 3 run at
    # load 3.5, where an ack for the arm's retransmission (or the client's own start-up
    # requests eating the drops) answered the silent command.
    vehicle.drop_command, vehicle.drop_acks = 176, 10
    with pytest.raises(NoAnswerError, match="no COMMAND_ACK after 3 tries"):
        client.commands.command_long(176, (1.0,), timeout_s=0.05)
    assert len([m for m in vehicle.of_type("COMMAND_LONG") if m.command == 176]) == 3


def test_mode_change_sends_px4_main_and_sub_mode(pair):
    client, vehicle = pair
    client.commands.set_mode("AUTO.LOITER")
    m = vehicle.of_type("COMMAND_LONG")[-1]
    assert (m.command, m.param1, m.param2, m.param3) == (176, 1.0, 4.0, 3.0)


def test_takeoff_sends_amsl_altitude_from_home(pair):
    client, vehicle = pair
    assert wait_for(lambda: client.store.view(time.monotonic()).home_alt_m is not None)
    client.commands.takeoff(5.0)
    m = vehicle.of_type("COMMAND_LONG")[-1]
    assert m.command == 22 and m.param7 == pytest.approx(493.0)
    with pytest.raises(TransactionError, match=r"0\.5-500 m"):
        client.commands.takeoff(math.nan)


def test_takeoff_without_home_position_uses_the_global_position_altitudes():
    port = free_port()
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    vehicle = FakeVehicle(port)
    vehicle.send_home = False
    with vehicle:
        try:
            assert wait_for(lambda: store.view(time.monotonic()).alt_m == 2.0)
            client.commands.takeoff(5.0)
        finally:
            client.close()
    takeoff = [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 22][-1]
    assert takeoff.param7 == pytest.approx(493.0)  # home 490 - 2 = 488 m AMSL, + 5 m
    # HOME_POSITION was requested before the takeoff went out. (Not "the last request": the
    # client's AVAILABLE_MODES request or its retry may come later on a loaded machine.)
    cmds = vehicle.of_type("COMMAND_LONG")
    first_takeoff = next(i for i, m in enumerate(cmds) if m.command == 22)
    assert any(m.command == 512 and m.param1 == 242.0 for m in cmds[:first_takeoff])


def test_parameter_set_shows_the_echo_and_detects_refusal(pair):
    client, _ = pair
    assert client.params.fetch(timeout_s=3.0) == 3
    ok = client.params.set("MPC_THR_HOVER", 0.42)
    assert ok.accepted and ok.echoed == pytest.approx(0.42)
    refused = client.params.set("MPC_THR_HOVER", 0.95)
    assert not refused.accepted and refused.echoed == pytest.approx(0.42)
    assert client.store.param("MPC_THR_HOVER").value == pytest.approx(0.42)


def test_mission_upload_download_and_clear(pair):
    client, vehicle = pair
    items = load_mission_file(DATA / "square.plan")
    client.mission.upload(items)
    assert [m.command for m in vehicle.mission] == [22, 16, 16, 20]
    assert vehicle.mission[1].x == 473978320 and vehicle.mission[0].current == 1
    back = client.mission.download()
    assert [(i.command, i.x, i.y, i.z) for i in back] == [(i.command, i.x, i.y, i.z) for i in items]
    client.mission.set_current(2)
    assert vehicle.current == 2
    with pytest.raises(TransactionError, match="did not make item 9 current"):
        client.mission.set_current(9, timeout_s=0.1)
    client.mission.clear()
    assert vehicle.mission == [] and client.mission.download() == []
    with pytest.raises(TransactionError, match="empty"):
        client.mission.upload([])


def test_offboard_stream_carries_the_attitude_and_stops_when_the_link_drops(pair):
    client, vehicle = pair
    client.offboard.set_target(5.0, -2.0, 90.0, 0.6)
    client.offboard.start()
    assert wait_for(lambda: len(vehicle.of_type("SET_ATTITUDE_TARGET")) >= 3)
    m = vehicle.of_type("SET_ATTITUDE_TARGET")[-1]
    assert m.type_mask == 0x07 and m.thrust == pytest.approx(0.6)
    assert quaternion_to_euler_deg(*m.q) == pytest.approx((5.0, -2.0, 90.0), abs=1e-4)
    vehicle.heartbeats = False
    assert wait_for(lambda: not client.offboard.running, timeout_s=3.0)
    assert "link lost" in client.offboard.stop_reason
    n = len(vehicle.of_type("SET_ATTITUDE_TARGET"))
    time.sleep(0.2)
    assert len(vehicle.of_type("SET_ATTITUDE_TARGET")) == n  # nothing more after the stop
    with pytest.raises(NoVehicleError):
        client.commands.arm()


def test_offboard_targets_are_checked():
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{free_port()}"), store)
    try:
        with pytest.raises(ValueError, match="finite"):
            client.offboard.set_target(math.nan, 0, 0, 0.5)
        with pytest.raises(ValueError, match="45"):
            client.offboard.set_target(60, 0, 0, 0.5)
        with pytest.raises(NoVehicleError, match="no vehicle heartbeat"):
            client.offboard.start()
    finally:
        client.close()


def test_quaternion_helper_matches_the_decoder():
    q = euler_deg_to_quaternion(10.0, 20.0, -30.0)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    assert quaternion_to_euler_deg(*q) == pytest.approx((10.0, 20.0, -30.0))


def test_a_message_the_store_cannot_read_is_logged_and_the_link_keeps_running(pair, monkeypatch):
    from gcs_tui import store as store_module
    from tests.gcs_tui.flight_data import Radio

    client, _ = pair

    def broken(store, msg, now_s):
        raise ValueError("field out of range")

    monkeypatch.setitem(store_module._HANDLERS, "ATTITUDE", broken)
    radio = Radio()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    msg = mavlink2.MAVLink_attitude_message(0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    sock.sendto(radio.wire(msg), ("127.0.0.1", client.conn.port.getsockname()[1]))
    sock.close()
    logged = lambda: [ln.text for ln in client.store.messages_after(0) if "ATTITUDE" in ln.text]  # noqa: E731
    assert wait_for(lambda: logged() != [])
    assert "could not read: field out of range" in logged()[0]
    before = client.store.type_counts().get("HEARTBEAT", 0)
    assert wait_for(
        lambda: client.store.type_counts().get("HEARTBEAT", 0) > before
    )  # still reading


def test_nan_attitude_is_ignored():
    from tests.gcs_tui.flight_data import feed, heartbeat

    store = TelemetryStore()
    feed(
        store, [(0.0, heartbeat()), (0.1, mavlink2.MAVLink_attitude_message(0, 0.1, 0, 0, 0, 0, 0))]
    )
    feed(store, [(0.2, mavlink2.MAVLink_attitude_message(0, math.nan, 0, 0, 0, 0, 0))])
    assert store.view(0.2).roll_deg == pytest.approx(math.degrees(0.1))


def test_serial_link_over_a_pty_pair():
    """A pseudo-terminal stands in for a USB telemetry radio: same pyserial path."""
    import os
    import pty
    import select

    from tests.gcs_tui.flight_data import Radio, heartbeat

    master, slave = pty.openpty()
    store = TelemetryStore()
    client = MavClient(parse_connection(f"{os.ttyname(slave)}:115200"), store)
    client.start()
    try:
        radio = Radio()
        os.write(master, radio.wire(heartbeat()))
        assert wait_for(lambda: store.view(time.monotonic()).connected)
        assert store.view(time.monotonic()).mode == "POSCTL"
        parser = mavlink2.MAVLink(None)
        got: list = []
        deadline = time.monotonic() + 5.0
        while not any(m.get_type() == "HEARTBEAT" for m in got) and time.monotonic() < deadline:
            if select.select([master], [], [], 0.2)[0]:
                got += parser.parse_buffer(os.read(master, 1024)) or []
        hb = next(m for m in got if m.get_type() == "HEARTBEAT")
        assert hb.type == 6 and hb.get_srcSystem() == 255  # our GCS heartbeat went out
    finally:
        client.close()
        os.close(master)
        os.close(slave)


def test_the_link_records_what_it_receives_as_a_tlog_that_replays(tmp_path):
    from gcs_tui.replay import read_tlog

    port = free_port()
    path = tmp_path / "flight.tlog"
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store, log_path=path)
    client.start()
    try:
        with FakeVehicle(port):
            assert wait_for(lambda: store.type_counts().get("HEARTBEAT", 0) >= 3)
    finally:
        client.close()
    msgs = read_tlog(path)
    assert [m.get_type() for _, m in msgs].count("HEARTBEAT") >= 3
    times = [t for t, _ in msgs]
    assert times == sorted(times) and abs(times[-1] - time.time()) < 60
