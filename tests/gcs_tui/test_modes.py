"""Mode names from HEARTBEAT and DO_SET_MODE parameters, PX4 and ArduPilot conventions."""

import pytest

from gcs_tui.modes import (
    MAV_AUTOPILOT_PX4,
    PX4_SELECTABLE,
    ModeError,
    decode_mode,
    encode_mode,
    px4_decode,
    px4_encode,
    selectable_modes,
)

ARDUPILOT = 3
QUAD = 2


def test_px4_main_mode_is_byte_2_and_sub_mode_byte_3():
    assert px4_decode(3 << 16) == "POSCTL"
    assert px4_decode(6 << 16) == "OFFBOARD"
    assert px4_decode((4 << 16) | (3 << 24)) == "AUTO.LOITER"
    assert px4_decode((4 << 16) | (4 << 24)) == "AUTO.MISSION"
    assert px4_decode(99 << 16) == "MODE(99.0)"


def test_px4_orbit_is_named_from_its_posctl_sub_mode():
    # the emulator (and PX4) report DO_ORBIT's mode as POSCTL main mode, sub mode 1
    assert px4_decode((3 << 16) | (1 << 24)) == "ORBIT"
    assert "ORBIT" not in PX4_SELECTABLE  # entered with MAV_CMD_DO_ORBIT, never from the menu


@pytest.mark.parametrize("name", PX4_SELECTABLE)
def test_every_px4_mode_round_trips_through_the_heartbeat_encoding(name):
    req = encode_mode(MAV_AUTOPILOT_PX4, 15, name, armed=False)
    custom_mode = (req.custom_main << 16) | (req.custom_sub << 24)
    assert decode_mode(MAV_AUTOPILOT_PX4, 15, req.base_mode, custom_mode) == name


def test_px4_encoding_keeps_the_armed_flag_as_mavsdk_sends_it():
    assert encode_mode(MAV_AUTOPILOT_PX4, 15, "POSCTL", armed=True).base_mode == 1 | 128
    assert encode_mode(MAV_AUTOPILOT_PX4, 15, "POSCTL", armed=False).base_mode == 1
    assert px4_encode("auto.rtl") == (4, 5)


def test_ardupilot_modes_use_pymavlinks_table_by_vehicle_type():
    assert decode_mode(ARDUPILOT, QUAD, 1, 5) == "LOITER"
    assert decode_mode(ARDUPILOT, QUAD, 1, 4) == "GUIDED"
    req = encode_mode(ARDUPILOT, QUAD, "rtl", armed=True)
    assert (req.custom_main, req.custom_sub) == (6, 0)
    assert "LOITER" in selectable_modes(ARDUPILOT, QUAD)


def test_same_number_means_different_modes_for_px4_and_ardupilot():
    # custom_mode 3 << 16 is POSCTL on PX4 but not an ArduCopter mode number
    assert decode_mode(MAV_AUTOPILOT_PX4, QUAD, 1, 3 << 16) == "POSCTL"
    assert decode_mode(ARDUPILOT, QUAD, 1, 3 << 16) == f"MODE({3 << 16})"


def test_modes_are_not_decoded_without_custom_mode_enabled():
    assert decode_mode(MAV_AUTOPILOT_PX4, 15, 0x80, 3 << 16) == "BASE(0x80)"


def test_unknown_mode_names_are_refused_with_the_known_list():
    with pytest.raises(ModeError, match="known: MANUAL"):
        encode_mode(MAV_AUTOPILOT_PX4, 15, "WARP", armed=False)
    with pytest.raises(ModeError, match="AUTO sub mode"):
        px4_encode("AUTO.NOWHERE")
    with pytest.raises(ModeError, match="known:"):
        encode_mode(ARDUPILOT, QUAD, "POSCTL", armed=False)
    assert selectable_modes(ARDUPILOT, 200) == ()
