"""Failsafes against the real emulator, driven with pymavlink: each one triggers, says so in a
STATUSTEXT, switches to its action, and the flight ends landed and disarmed.

- GCS link loss (NAV_DLL_ACT = RTL, COM_DL_LOSS_T): the ground station stops its heartbeat.
- Low battery (BAT_LOW_THR): a small pack (``--sim-params``) drains in flight -> RTL, land.
- Lost motor: SIM_MOT3_EFF = 0 in flight -> reported, lands as best it can.
- Offboard setpoint loss (COM_OBL_ACT = hold): the setpoint stream stops -> AUTO.LOITER.

GCS link loss and the mission protocol run on the wall clock; everything else on simulated
time, so the runs use a modest ``--speedup`` that keeps the 20 Hz offboard stream and the
1 Hz heartbeat of this client inside the vehicle's timeouts.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from autopilot.geo import DEFAULT_HOME, Home

pytestmark = pytest.mark.e2e

HOME = Home(*DEFAULT_HOME)
M = mavutil.mavlink
NAN = math.nan
AUTO, LOITER, RTL, LAND = 4, 3, 5, 6
OFFBOARD = 6


class Gcs:
    """A ground station on the vehicle's --out port that can stop its heartbeat."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.beating = True
        self._hb = 0.0
        self.texts: list[str] = []
        self.backlog: list = []
        self.mode = (0, 0)
        self.armed = False
        self.landed_state = 0
        self.position = (0.0, 0.0, 0.0)  # north, east, altitude above home
        self.on_tick = None

    def pump(self, timeout: float = 0.05) -> None:
        if self.beating and time.monotonic() - self._hb > 0.5:
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4)
            self._hb = time.monotonic()
        if self.on_tick is not None:
            self.on_tick()
        m = self.conn.recv_match(blocking=True, timeout=timeout)
        if m is None or m.get_srcSystem() != 1 or m.get_type() == "BAD_DATA":
            return
        t = m.get_type()
        if t == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.mode = ((m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF)
            self.armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        elif t == "EXTENDED_SYS_STATE":
            self.landed_state = m.landed_state
        elif t == "GLOBAL_POSITION_INT":
            n, e, _ = HOME.geodetic_to_ned(m.lat * 1e-7, m.lon * 1e-7, HOME.alt_amsl_m)
            self.position = (n, e, m.relative_alt / 1000.0)
        elif t == "STATUSTEXT":
            self.texts.append(m.text)
        self.backlog.append(m)
        del self.backlog[:-500]

    def until(self, cond, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.pump()
            if cond():
                return
        raise AssertionError(
            f"timed out: {what}; mode {self.mode} armed {self.armed} landed "
            f"{self.landed_state} pos {self.position}; texts {self.texts[-8:]}"
        )

    def wait(self, seconds: float) -> None:
        """Keep the link serviced for ``seconds`` (wall clock)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump()

    def command(self, cmd: int, *p: float) -> int:
        params = list(p) + [0.0] * (7 - len(p))
        for attempt in range(3):
            self.conn.mav.command_long_send(1, 1, cmd, attempt, *params)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                self.pump()
                acks = [m for m in self.backlog if m.get_type() == "COMMAND_ACK"]
                for a in acks:
                    self.backlog.remove(a)
                    if a.command == cmd:
                        return a.result
        raise AssertionError(f"no COMMAND_ACK for {cmd}")

    def param_set(self, name: str, value: float) -> None:
        for _ in range(5):
            self.conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                self.pump()
                for m in self.backlog:
                    if m.get_type() == "PARAM_VALUE" and m.param_id == name:
                        assert m.param_value == pytest.approx(value), f"{name} refused"
                        return
        raise AssertionError(f"no PARAM_VALUE echo for {name}")

    def said(self, prefix: str) -> bool:
        return any(t.startswith(prefix) for t in self.texts)

    def take_off(self, alt: float) -> None:
        self.until(lambda: self.mode != (0, 0), 15, "first heartbeat")
        self.param_set("MIS_TAKEOFF_ALT", alt)
        self.until(lambda: self.landed_state == M.MAV_LANDED_STATE_ON_GROUND, 10, "on ground")
        deadline = time.monotonic() + 20
        while self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
            assert time.monotonic() < deadline, f"arming refused: {self.texts[-3:]}"
            self.wait(0.5)  # prearm checks settle (estimator alignment)
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == 0
        self.until(
            lambda: self.mode == (AUTO, LOITER) and self.position[2] > alt - 0.6,
            60,
            "takeoff complete",
        )

    def goto(self, north: float, east: float, alt: float) -> None:
        lat, lon, _ = HOME.ned_to_geodetic(north, east, 0.0)
        self.conn.mav.command_int_send(
            1,
            1,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            NAN,
            round(lat * 1e7),
            round(lon * 1e7),
            alt,
        )

        def there():
            n, e, h = self.position
            return math.hypot(n - north, e - east) < 1.0 and abs(h - alt) < 0.5

        self.until(there, 60, f"goto {north},{east}")

    def landed_and_disarmed(self, timeout: float) -> None:
        self.until(
            lambda: self.landed_state == M.MAV_LANDED_STATE_ON_GROUND and not self.armed,
            timeout,
            "landed and disarmed",
        )


def test_gcs_link_loss_returns_home_lands_and_disarms(sitl_factory):
    sitl = sitl_factory(speedup="4")
    g = Gcs(sitl.gcs_port)
    g.until(lambda: g.mode != (0, 0), 15, "heartbeat")
    for name, value in (("NAV_DLL_ACT", 2), ("COM_DL_LOSS_T", 5), ("RTL_RETURN_ALT", 8)):
        g.param_set(name, value)
    g.take_off(5.0)
    g.goto(20.0, 10.0, 6.0)
    g.beating = False  # the ground station goes away
    t_lost = time.monotonic()
    g.until(lambda: g.said("Failsafe: GCS link lost"), 10, "link-loss STATUSTEXT")
    assert time.monotonic() - t_lost >= 5.0 - 0.6  # not before COM_DL_LOSS_T (wall clock)
    g.until(lambda: g.mode == (AUTO, RTL), 2, "AUTO.RTL")
    g.landed_and_disarmed(90)
    n, e, _ = g.position
    assert math.hypot(n, e) < 1.5, f"landed at {n:.1f},{e:.1f}, not home"


def test_low_battery_returns_home_then_lands(sitl_factory, tmp_path):
    pack = tmp_path / "small_pack.toml"
    pack.write_text("[battery]\ncapacity_ah = 0.15\n")
    sitl = sitl_factory("--sim-params", str(pack), speedup="5")
    g = Gcs(sitl.gcs_port)
    g.until(lambda: g.mode != (0, 0), 15, "heartbeat")
    for name, value in (("BAT_LOW_THR", 0.5), ("BAT_CRIT_THR", 0.03), ("RTL_RETURN_ALT", 6)):
        g.param_set(name, value)
    g.take_off(5.0)
    g.goto(15.0, 0.0, 5.0)
    g.until(lambda: g.said("Failsafe: battery low"), 90, "battery-low STATUSTEXT")
    g.until(lambda: g.mode == (AUTO, RTL), 2, "AUTO.RTL")
    g.landed_and_disarmed(90)
    n, e, _ = g.position
    assert math.hypot(n, e) < 1.5


def test_lost_motor_is_reported_and_the_vehicle_ends_landed_disarmed(sitl_factory):
    sitl = sitl_factory(speedup="2")
    g = Gcs(sitl.gcs_port)
    g.take_off(8.0)
    g.param_set("SIM_MOT3_EFF", 0.0)
    g.until(lambda: g.said("Failsafe: motor 3 failure"), 10, "motor-failure STATUSTEXT")
    g.until(lambda: g.mode == (AUTO, LAND), 3, "AUTO.LAND (best effort)")
    g.landed_and_disarmed(60)
    assert g.position[2] < 0.3


def test_offboard_loss_holds_position_then_lands_on_command(sitl_factory):
    sitl = sitl_factory(speedup="1")
    g = Gcs(sitl.gcs_port)
    g.until(lambda: g.mode != (0, 0), 15, "heartbeat")
    g.param_set("COM_OBL_ACT", 1)  # hold
    g.take_off(5.0)
    streaming = {"on": True, "last": 0.0}

    def stream():
        if streaming["on"] and time.monotonic() - streaming["last"] > 0.05:
            g.conn.mav.set_attitude_target_send(
                0, 1, 1, 0x07, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5
            )
            streaming["last"] = time.monotonic()

    g.on_tick = stream
    g.wait(0.5)  # the stream is flowing before OFFBOARD is asked for
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED
    assert g.command(M.MAV_CMD_DO_SET_MODE, base, OFFBOARD, 0) == M.MAV_RESULT_ACCEPTED
    g.until(lambda: g.mode[0] == OFFBOARD, 3, "OFFBOARD")
    g.wait(2.0)  # fly offboard
    streaming["on"] = False
    g.until(lambda: g.mode == (AUTO, LOITER), 5, "AUTO.LOITER after setpoint loss")
    assert any("offboard" in t.lower() for t in g.texts)
    n0, e0, h0 = g.position
    g.wait(3.0)
    n1, e1, h1 = g.position
    assert math.hypot(n1 - n0, e1 - e0) < 1.0 and abs(h1 - h0) < 0.5, "not holding"
    assert g.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN) == M.MAV_RESULT_ACCEPTED
    g.landed_and_disarmed(60)
