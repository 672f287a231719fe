"""The failsafe monitor: each condition fires once, with the configured action and a message."""

from __future__ import annotations

import math

import pytest

from autopilot.core import FlightMode
from autopilot.failsafe import MOTOR_CONFIRM_S, FailsafeInputs, FailsafeMonitor

PARAMS = {
    "NAV_DLL_ACT": 2.0,
    "COM_DL_LOSS_T": 10.0,
    "COM_LOW_BAT_ACT": 1.0,
    "BAT_LOW_THR": 0.15,
    "BAT_CRIT_THR": 0.07,
}
HOVER = (600.0, 600.0, 600.0)


def inputs(
    now=100.0,
    armed=True,
    in_air=True,
    link_now=100.0,
    gcs=99.0,
    battery=0.8,
    speed=HOVER,
    cmd=HOVER,
):
    return FailsafeInputs(now, armed, in_air, link_now, gcs, battery, speed, cmd)


def monitor(**over):
    p = dict(PARAMS, **over)
    return FailsafeMonitor(p.__getitem__)


@pytest.mark.parametrize(
    ("action", "mode"),
    [(1, FlightMode.AUTO_LOITER), (2, FlightMode.AUTO_RTL), (3, FlightMode.AUTO_LAND)],
)
def test_gcs_link_loss_fires_once_with_the_configured_action(action, mode):
    m = monitor(NAV_DLL_ACT=float(action))
    assert m.check(inputs(link_now=109.0, gcs=100.0)) == []  # 9 s < 10 s
    (ev,) = m.check(inputs(link_now=110.5, gcs=100.0))
    assert ev.kind == "gcs_link" and ev.mode == mode and "GCS link lost" in ev.text
    assert m.check(inputs(link_now=115.0, gcs=100.0)) == []  # once
    (back,) = m.check(inputs(link_now=116.0, gcs=115.9))
    assert back.kind == "gcs_link_regained" and back.mode is None


def test_gcs_link_loss_needs_a_gcs_heard_the_action_enabled_and_flight():
    assert monitor().check(inputs(link_now=500.0, gcs=-math.inf)) == []  # never heard
    assert monitor(NAV_DLL_ACT=0.0).check(inputs(link_now=500.0, gcs=1.0)) == []  # disabled
    assert monitor().check(inputs(link_now=500.0, gcs=1.0, in_air=False)) == []  # on ground
    assert monitor().check(inputs(link_now=500.0, gcs=1.0, armed=False)) == []


def test_battery_low_returns_then_critical_lands():
    m = monitor()
    assert m.check(inputs(battery=0.2)) == []
    (low,) = m.check(inputs(battery=0.14))
    assert (low.kind, low.mode) == ("battery_low", FlightMode.AUTO_RTL) and "14%" in low.text
    assert m.check(inputs(battery=0.10)) == []
    (crit,) = m.check(inputs(battery=0.06))
    assert (crit.kind, crit.mode) == ("battery_critical", FlightMode.AUTO_LAND)
    assert m.check(inputs(battery=0.05)) == []


def test_battery_warn_only_and_nan_battery():
    m = monitor(COM_LOW_BAT_ACT=0.0)
    (low,) = m.check(inputs(battery=0.1))
    assert low.mode is None and "battery low" in low.text
    assert monitor().check(inputs(battery=math.nan)) == []


def test_lost_motor_is_confirmed_then_lands_and_reported():
    m = monitor()
    dead = (600.0, 120.0, 600.0)  # motor 2 turning at a fifth of its command
    assert m.check(inputs(now=10.0, speed=dead)) == []
    assert m.check(inputs(now=10.0 + MOTOR_CONFIRM_S / 2, speed=dead)) == []
    (ev,) = m.check(inputs(now=10.0 + MOTOR_CONFIRM_S + 0.01, speed=dead))
    assert ev.kind == "motor2" and ev.mode == FlightMode.AUTO_LAND and "motor 2 failure" in ev.text
    assert m.check(inputs(now=11.0, speed=dead)) == []
    # A motor slowing down because it was commanded to (spool-down) is not a failure.
    m2 = monitor()
    for k in range(10):
        assert m2.check(inputs(now=k * 0.1, speed=(100.0,) * 3, cmd=(100.0,) * 3)) == []


def test_disarm_resets_so_the_next_flight_is_protected_again():
    m = monitor()
    assert m.check(inputs(battery=0.1))
    assert m.check(inputs(armed=False, battery=0.1)) == []
    assert m.check(inputs(battery=0.1))[0].kind == "battery_low"
