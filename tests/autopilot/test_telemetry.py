import math

import pytest

from autopilot.core import FlightMode
from autopilot.mavlink import modes as md
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, UNSUPPORTED, CommandService
from autopilot.mavlink.telemetry import CAPABILITIES, TelemetryService

from .conftest import client_msg, run

NAN = math.nan


@pytest.fixture
def tele(router, vehicle):
    cmds = CommandService(router)
    t = TelemetryService(router, vehicle, vehicle.store, cmds)
    t.commands = cmds
    return t


def _long(cmd, *p):
    p = list(p) + [NAN] * (7 - len(p))
    return client_msg(M.MAVLink_command_long_message(1, 1, cmd, 0, *p))


def _count(router, tele, mtype, seconds, dt=0.001):
    """Messages of ``mtype`` sent over the next ``seconds`` of simulated time."""
    router.clear()
    k0 = getattr(tele, "_test_k", 0)
    n = round(seconds / dt)
    for k in range(k0, k0 + n):
        tele.tick(k * dt)
    tele._test_k = k0 + n
    return len(router.sent(mtype))


def test_heartbeat_identity_and_px4_mode_encoding(tele, vehicle):
    hb = tele.heartbeat()
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_TRICOPTER, M.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == md.custom_mode(FlightMode.STABILIZED)
    assert hb.system_status == M.MAV_STATE_STANDBY
    run(vehicle, 0.1)
    vehicle.arm()
    hb = tele.heartbeat()
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == M.MAV_STATE_ACTIVE


def test_default_rates_follow_the_tel_parameters(router, tele, vehicle):
    assert _count(router, tele, "ATTITUDE", 2.0) == pytest.approx(2 * 50, abs=1)
    assert _count(router, tele, "HEARTBEAT", 3.0) == pytest.approx(3, abs=1)
    vehicle.store.set("TEL_ATT_HZ", 250)
    assert _count(router, tele, "ATTITUDE", 2.0) == pytest.approx(500, abs=1)


def test_set_message_interval_overrides_reports_and_resets(router, tele, peer):
    svc = tele.commands
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 5000), peer)
    assert router.sent("COMMAND_ACK")[-1].result == ACCEPTED
    assert _count(router, tele, "ATTITUDE", 1.0) == pytest.approx(200, abs=1)
    svc.handle(_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE), peer)
    assert router.sent("MESSAGE_INTERVAL")[-1].interval_us == 5000
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1), peer)
    assert _count(router, tele, "ATTITUDE", 1.0) == 0
    svc.handle(_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE), peer)
    assert router.sent("MESSAGE_INTERVAL")[-1].interval_us == -1
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0), peer)
    assert _count(router, tele, "ATTITUDE", 1.0) == pytest.approx(50, abs=1)
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 1000), peer)
    assert router.sent("COMMAND_ACK")[-1].result == UNSUPPORTED


def test_request_message_one_shots_go_to_the_asking_peer(router, tele, peer):
    svc = tele.commands
    svc.handle(_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION), peer)
    (av,) = router.sent("AUTOPILOT_VERSION")
    assert av.capabilities == CAPABILITIES
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    # fence and rally are built (issue 14): claimed, so QGC and MAVSDK offer them
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    assert all(p is peer for _, p in router.out)
    svc.handle(_long(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1), peer)
    svc.handle(_long(M.MAV_CMD_GET_HOME_POSITION), peer)
    svc.handle(_long(M.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1), peer)
    assert len(router.sent("AUTOPILOT_VERSION")) == 2
    assert len(router.sent("HOME_POSITION")) == 1
    assert any(m.get_msgId() == 300 for m, _ in router.out)
    svc.handle(_long(M.MAV_CMD_REQUEST_MESSAGE, 9999), peer)
    assert router.sent("COMMAND_ACK")[-1].result == UNSUPPORTED


def test_positions_are_consistent_with_home(tele, vehicle):
    run(vehicle, 0.2)
    g = tele.global_position()
    h = vehicle.home
    assert g.lat == round(h.lat_deg * 1e7) and g.lon == round(h.lon_deg * 1e7)
    assert g.alt == round(h.alt_amsl_m * 1000) and g.relative_alt == 0
    gps = tele.gps_raw()
    assert gps.fix_type == 3 and abs(gps.lat - g.lat) < 2 and gps.satellites_visible > 5
    home = tele.home_position()
    assert (home.latitude, home.longitude) == (g.lat, g.lon)


def test_sys_status_health_is_honest(tele, vehicle):
    run(vehicle, 0.1)
    present, _enabled, health = tele.sensor_bits()
    ok = (
        M.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | M.MAV_SYS_STATUS_SENSOR_GPS
        | M.MAV_SYS_STATUS_PREARM_CHECK
        | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    )
    assert health & ok == ok and present & ok == ok
    vehicle.store.set("SIM_MOT3_EFF", 0.0)
    vehicle.store.set("SIM_GPS_FAIL", 1)
    run(vehicle, 0.1)
    _, _, health = tele.sensor_bits()
    # Motor health comes from what the ESCs report, as on a real autopilot: disarmed nothing
    # is commanded, so a dead motor cannot show yet (in flight: test_vehicle_robustness).
    assert health & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    vehicle.loc.rotor_lost[2] = True  # what the ESC telemetry says of a rotor lost in flight
    _, _, health = tele.sensor_bits()
    assert not health & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert not health & M.MAV_SYS_STATUS_SENSOR_GPS
    assert tele.gps_raw().fix_type == 0
    vehicle.fc = None
    _, _, health = tele.sensor_bits()
    assert not health & M.MAV_SYS_STATUS_PREARM_CHECK


def test_controller_internals_are_debug_vects_per_channel(tele, vehicle):
    run(vehicle, 0.1)
    vehicle.arm()
    run(vehicle, 0.5)
    msgs = tele.controller_internals()
    names = [m.name for m in msgs]
    for ch in ("phi", "the", "psi", "h"):
        for group in ("G", "S", "RT", "E"):
            assert f"{group}.{ch}" in names
    g_phi = next(m for m in msgs if m.name == "G.phi")
    assert 0.1 < g_phi.x < 0.9 and 0.1 < g_phi.y < 0.9  # G_R, G_S inside their ranges
    assert all(math.isfinite(v) for m in msgs for v in (m.x, m.y, m.z))


def test_servo_outputs_show_three_motors_and_the_tail(tele, vehicle):
    run(vehicle, 0.1)
    s = tele.servo_output()
    assert (s.servo1_raw, s.servo2_raw, s.servo3_raw) == (900, 900, 900)  # disarmed
    vehicle.arm()
    run(vehicle, 0.2)
    s = tele.servo_output()
    assert all(1000 <= v <= 2000 for v in (s.servo1_raw, s.servo2_raw, s.servo3_raw))
    assert 1000 <= s.servo4_raw <= 2000


def test_unpaced_runs_cap_streams_per_wall_second(router, vehicle):
    wall = [0.0]
    t = TelemetryService(
        router, vehicle, vehicle.store, CommandService(router), wall=lambda: wall[0]
    )
    for k in range(1000):  # 1 s of simulated time in no wall time at all
        t.tick(k * 0.001)
    assert len(router.sent("ATTITUDE")) == 1
    router.clear()
    for k in range(1000, 2000):  # the next simulated second while 1 s of wall time passes
        wall[0] += 0.001
        t.tick(k * 0.001)
    assert len(router.sent("ATTITUDE")) == pytest.approx(50, abs=2)
    vehicle.store.set("TEL_WALL_CAP", 0)
    router.clear()
    for k in range(2000, 3000):
        t.tick(k * 0.001)
    assert len(router.sent("ATTITUDE")) == pytest.approx(50, abs=1)  # simulated-time rates


def test_internals_beyond_float32_are_streamed_as_inf_and_the_loop_runs_on(router, vehicle):
    # a diverged ARST's cond(M) and S coefficients (1e52 and more) used to make struct raise
    # out of scheduler.run; now the DEBUG_VECT goes out with +-inf in those fields
    cmds = CommandService(router)
    errors: list[str] = []
    tele = TelemetryService(router, vehicle, vehicle.store, cmds, on_error=errors.append)
    real = vehicle.fc.internals
    vehicle.fc.internals = lambda: {**real(), "phi.s0": 1e52, "phi.s1": -1e300, "phi.s2": 2.0}
    _count(router, tele, "DEBUG_VECT", 1.0)
    s_phi = [m for m in router.sent("DEBUG_VECT") if m.name == "S.phi"]
    assert s_phi and all((m.x, m.y, m.z) == (math.inf, -math.inf, 2.0) for m in s_phi)
    assert router.sent("HEARTBEAT") and errors == []


def test_a_failing_stream_is_reported_once_and_the_others_keep_their_rates(router, vehicle):
    cmds = CommandService(router)
    errors: list[str] = []
    tele = TelemetryService(router, vehicle, vehicle.store, cmds, on_error=errors.append)
    n_ok = _count(router, tele, "ATTITUDE", 2.0)

    def broken() -> list:
        raise ZeroDivisionError("builder bug")

    tele.add_stream(M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, broken, default_hz=50.0)
    tele.builders[M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION] = broken
    tele._reschedule()
    n_after = _count(router, tele, "ATTITUDE", 2.0)
    assert n_after == n_ok  # ATTITUDE unaffected by its failing neighbour
    assert router.sent("ATTITUDE_QUATERNION") == []
    assert len(errors) == 1 and "ZeroDivisionError" in errors[0]
    assert tele.stream_errors[M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION] >= 50


def test_message_ids_beyond_their_wire_fields_are_denied_with_an_ack(router, tele, peer):
    # REQUEST_MESSAGE 1e12 used to raise struct.error packing the ACK's int32 result_param2
    # (no ACK at all); GET_MESSAGE_INTERVAL 70000 was ACKed ACCEPTED, then MESSAGE_INTERVAL's
    # uint16 message_id could not be packed.
    svc = tele.commands
    for bad in (1e12, 3e9, 2147483648, -5, 2.5):
        svc.handle(_long(M.MAV_CMD_REQUEST_MESSAGE, bad), peer)
    for bad in (70000, 1e10, -5, 3.7):
        svc.handle(_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, bad), peer)
    acks = router.sent("COMMAND_ACK")
    assert len(acks) == 9 and {a.result for a in acks} == {M.MAV_RESULT_DENIED}
    assert router.sent("MESSAGE_INTERVAL") == []
    svc.handle(_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, 65535), peer)  # in range, not streamed
    assert router.sent("MESSAGE_INTERVAL")[-1].interval_us == 0


def test_no_peer_can_switch_the_heartbeat_off_or_push_a_stream_past_its_range(router, tele, peer):
    svc = tele.commands
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, -1), peer)
    assert router.sent("COMMAND_ACK")[-1].result == M.MAV_RESULT_DENIED
    assert _count(router, tele, "HEARTBEAT", 3.0) == pytest.approx(3, abs=1)
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 60e6), peer)
    assert _count(router, tele, "HEARTBEAT", 3.0) == pytest.approx(3, abs=1)  # 1 Hz at least
    # 1 us ATTITUDE: clamped to TEL_ATT_HZ's 400 Hz maximum, and the peer is told so
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1), peer)
    assert router.sent("COMMAND_ACK")[-1].result == ACCEPTED
    assert "clamped to 2500 us" in "".join(t.text for t in router.sent("STATUSTEXT"))
    assert _count(router, tele, "ATTITUDE", 1.0, dt=0.0005) == pytest.approx(400, abs=1)
    svc.handle(_long(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE), peer)
    assert router.sent("MESSAGE_INTERVAL")[-1].interval_us == 2500


def test_stream_changes_are_rate_limited_per_peer(router, tele):
    from .conftest import make_peer

    svc = tele.commands
    tele.stream_changes.clock = lambda: 50.0  # all in one instant, however loaded the machine
    a, b = make_peer(255, 190, ("h", 1)), make_peer(245, 190, ("h", 2))
    for i in range(100):
        svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 10000 + i), a)
    results = [x.result for x in router.sent("COMMAND_ACK")]
    assert results.count(ACCEPTED) == 20  # a burst of 20, then 10 a second
    assert results.count(M.MAV_RESULT_TEMPORARILY_REJECTED) == 80
    svc.handle(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 20000), b)
    assert router.sent("COMMAND_ACK")[-1].result == ACCEPTED
