import math

import pytest

from autopilot.core import FlightMode
from autopilot.mavlink import modes as md
from autopilot.mavlink.codec import M
from autopilot.mavlink.offboard import OffboardService

from .conftest import client_msg


def _sat(q, thrust=0.5, mask=0x07, rates=(0.0, 0.0, 0.0)):
    return client_msg(M.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust))


def _q(roll_deg):
    h = math.radians(roll_deg) / 2
    return [math.cos(h), math.sin(h), 0.0, 0.0]


def test_valid_attitude_target_reaches_the_vehicle(router, vehicle, peer):
    svc = OffboardService(router, vehicle)
    svc.handle(_sat(_q(10), 0.6), peer)
    o = vehicle.offboard
    assert math.degrees(o.euler_rad[0]) == pytest.approx(10)
    assert (
        o.thrust == pytest.approx(0.6)
        and o.attitude_given
        and o.body_rates_rad_s == (None, None, None)
    )


def test_invalid_targets_change_nothing_and_are_reported_once_a_second(router, vehicle, peer):
    svc = OffboardService(router, vehicle)
    bad = [
        _sat([math.nan, 0, 0, 0]),
        _sat([2.0, 0, 0, 0]),
        _sat(_q(5), thrust=1.5),
        _sat(_q(5), thrust=math.inf),
        _sat(_q(5), mask=0x00, rates=(math.nan, 0, 0)),
        _sat(_q(5), mask=0x80 | 0x07),  # neither attitude nor rates
    ]
    for m in bad:
        svc.handle(m, peer)
    assert vehicle.offboard is None
    assert svc.rejected == len(bad)
    assert len(router.sent("STATUSTEXT")) == 1  # rate limited
    svc.tick(2.0)
    svc.handle(bad[0], peer)
    assert len(router.sent("STATUSTEXT")) == 2


def test_manual_control_is_normalised_and_out_of_range_refused(router, vehicle, peer):
    svc = OffboardService(router, vehicle)
    svc.handle(client_msg(M.MAVLink_manual_control_message(1, 500, -250, 750, 0, 0)), peer)
    m = vehicle.manual
    assert (m.pitch, m.roll, m.throttle, m.yaw) == (0.5, -0.25, 0.75, 0.0)
    svc.handle(client_msg(M.MAVLink_manual_control_message(1, 5000, 0, 500, 0, 0)), peer)
    assert vehicle.manual is m  # unchanged
    svc.handle(client_msg(M.MAVLink_manual_control_message(7, 0, 0, 500, 0, 0)), peer)
    assert vehicle.manual is m  # for another system


def test_set_mode_message_uses_px4_custom_modes(router, vehicle, peer):
    svc = OffboardService(router, vehicle)
    altctl = md.custom_mode(FlightMode.ALTCTL)
    svc.handle(client_msg(M.MAVLink_set_mode_message(1, 1, altctl)), peer)
    assert vehicle.mode is FlightMode.ALTCTL
    svc.handle(client_msg(M.MAVLink_set_mode_message(1, 1, 99 << 16)), peer)
    assert vehicle.mode is FlightMode.ALTCTL
    assert "unknown custom mode" in router.sent("STATUSTEXT")[-1].text
