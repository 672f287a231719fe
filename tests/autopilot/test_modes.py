from autopilot.core import FlightMode
from autopilot.mavlink import modes as md


def test_px4_custom_mode_layout_puts_main_in_byte_2_and_sub_in_byte_3():
    assert md.encode_custom_mode(4, 3) == (4 << 16) | (3 << 24)
    assert md.custom_mode(FlightMode.AUTO_LOITER) == 0x03040000
    assert md.custom_mode(FlightMode.OFFBOARD) == 6 << 16
    for m in md.ALL_MODES:
        assert md.decode_custom_mode(md.custom_mode(m)) == md.px4_code(m)
        assert md.mode_from_custom(md.custom_mode(m)) is m


def test_mode_lookup_by_name_and_numbers():
    assert FlightMode.from_label("auto.rtl") is FlightMode.AUTO_RTL
    assert md.mode_from_px4(2, 7) is FlightMode.ALTCTL  # sub ignored outside AUTO
    assert md.mode_from_px4(4, 0) is None  # AUTO needs a sub mode
    assert md.mode_from_px4(99, 0) is None


def test_mavsdk_and_pymavlink_decode_our_heartbeat_the_same_way():
    from pymavlink import mavutil

    for m in md.ALL_MODES:
        name = mavutil.interpret_px4_mode(0, md.custom_mode(m))
        # pymavlink names AUTO modes without the AUTO. prefix; it has no name for PX4's
        # POSCTL ORBIT sub mode and shows it as POSCTL
        want = "POSCTL" if m == FlightMode.ORBIT else m.label.replace("AUTO.", "")
        assert name == want, (m.label, name)
