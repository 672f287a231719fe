"""COMMAND_LONG / COMMAND_INT transactions: retries, IN_PROGRESS, typed refusals with reasons.

A refusal raises :class:`~gcs_tui.errors.CommandRefused` carrying the MAV_RESULT number and the
STATUSTEXT the vehicle sent with it (trirotor-sitl and PX4 explain a refusal that way), so the
caller decides on the code and the pilot reads the reason.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from gcs_tui import commands as cmd
from gcs_tui.errors import CommandRefused, NoAnswerError, NoVehicleError, TransactionError
from gcs_tui.mav import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MavResult,
    Severity,
    mavlink2,
)
from gcs_tui.modes import PX4_SELECTABLE, encode_mode

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

HOME_POSITION_ID = mavlink2.MAVLINK_MSG_ID_HOME_POSITION
AVAILABLE_MODES_ID = mavlink2.MAVLINK_MSG_ID_AVAILABLE_MODES
REASON_WAIT_S = 0.25  # after a refusal, how long a STATUSTEXT explaining it may still come
MAV_FRAME_GLOBAL_INT = mavlink2.MAV_FRAME_GLOBAL_INT
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1


class CommandClient:
    """Commands of one :class:`~gcs_tui.transport.Transport`."""

    def __init__(self, link: Transport) -> None:
        self.link = link

    # ---------------------------------------------------------------------------- the core
    def command_long(
        self, command: int, params: tuple[float, ...], timeout_s: float = 1.0, retries: int = 3
    ) -> int:
        """Send COMMAND_LONG until its COMMAND_ACK; returns MAV_RESULT (0 = accepted)."""
        return self._command(command, params, timeout_s, retries)[0]

    def _command(
        self,
        command: int,
        params: tuple[float, ...],
        timeout_s: float = 1.0,
        retries: int = 3,
        frame: int | None = None,
    ) -> tuple[int, str]:
        """(MAV_RESULT, reason). A retry sets ``confirmation`` so the vehicle can tell it from
        a new command; IN_PROGRESS acks extend the wait. ``frame`` sends COMMAND_INT (params
        5/6 as degrees, sent * 1e7) instead of COMMAND_LONG."""
        link = self.link
        sysid, compid = link.target()
        p = list(params) + [0.0] * (7 - len(params))
        w = link.waiter("COMMAND_ACK", "STATUSTEXT")
        reasons: list[str] = []
        absorbed: tuple[str, ...] = ()
        link.store.quiet_ack(command, True)
        try:
            for attempt in range(retries):
                if frame is None:
                    link.send("command_long_send", sysid, compid, command, attempt, *p)
                else:
                    x = 0 if math.isnan(p[4]) else round(p[4] * 1e7)
                    y = 0 if math.isnan(p[5]) else round(p[5] * 1e7)
                    link.send("command_int_send", sysid, compid, frame, command, 0, 0,
                              *p[:4], x, y, p[6])  # fmt: skip
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    msg = w.get(left)
                    if msg is None:
                        break
                    if msg.get_type() == "STATUSTEXT":
                        if msg.severity <= Severity.WARNING:
                            reasons.append(_text(msg))
                        continue
                    if msg.command != command:
                        continue
                    if msg.result == MavResult.IN_PROGRESS:
                        deadline = time.monotonic() + max(timeout_s, 3.0)
                        continue
                    if msg.result != MavResult.ACCEPTED:
                        if not reasons:
                            late = w.get(REASON_WAIT_S, lambda m: m.get_type() == "STATUSTEXT")
                            if late is not None and late.severity <= Severity.WARNING:
                                reasons.append(_text(late))
                        absorbed = tuple(reasons)  # they are in the refusal's one log line
                    else:
                        reasons = []
                    return int(msg.result), "; ".join(dict.fromkeys(reasons))
        finally:
            link.drop(w)
            link.store.quiet_ack(command, False, absorbed)
        raise NoAnswerError(f"{cmd.command_name(command)}: no COMMAND_ACK after {retries} tries")

    def checked(
        self, command: int, params: tuple[float, ...], label: str = "", frame: int | None = None
    ) -> None:
        """Send and raise CommandRefused unless ACCEPTED."""
        result, reason = self._command(command, params, frame=frame)
        if result != MavResult.ACCEPTED:
            raise CommandRefused(command, label or cmd.command_name(command), result, reason)

    # ------------------------------------------------------------------------ flight actions
    def arm(self) -> None:
        self.checked(cmd.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "arm")

    def disarm(self, force: bool = False) -> None:
        self.checked(
            cmd.MAV_CMD_COMPONENT_ARM_DISARM,
            (0.0, cmd.FORCE_DISARM_MAGIC if force else 0.0),
            "force disarm" if force else "disarm",
        )

    def set_mode(self, name: str) -> None:
        """DO_SET_MODE by name: the vehicle's own AVAILABLE_MODES entry when it sent them
        (its custom_mode is exact), else the PX4 / ArduPilot tables."""
        v = self.link.store.view(self.link.clock())
        if v.autopilot is None:
            raise NoVehicleError("no vehicle heartbeat yet")
        key = name.strip().upper()
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
        for m in v.available_modes:
            if m.name.upper() == key:
                if v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
                    p = (float(base), float(m.custom_mode))
                else:  # PX4 layout: main mode in byte 2, sub mode in byte 3
                    main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
                    p = (float(base), float(main), float(sub))
                self.checked(cmd.MAV_CMD_DO_SET_MODE, p, f"mode {m.name}")
                return
        try:
            req = encode_mode(v.autopilot, v.mav_type or 0, name, v.armed)
        except ValueError as exc:
            raise TransactionError(str(exc)) from None
        self.checked(
            cmd.MAV_CMD_DO_SET_MODE,
            (float(req.base_mode), float(req.custom_main), float(req.custom_sub)),
            f"mode {key}",
        )

    def mode_names(self) -> tuple[str, ...]:
        """The modes to offer: the vehicle's user-selectable AVAILABLE_MODES, else PX4's list."""
        v = self.link.store.view(self.link.clock())
        modes = [m.name for m in v.available_modes if not m.properties & 2]
        return tuple(modes) if modes else PX4_SELECTABLE

    def request_available_modes(self) -> None:
        """REQUEST_MESSAGE(AVAILABLE_MODES, 0 = all); the answers fill the store. A vehicle
        without the standard-modes protocol refuses, which is fine (PX4 list then)."""
        self.link.send_command_nowait(cmd.MAV_CMD_REQUEST_MESSAGE, (float(AVAILABLE_MODES_ID), 0.0))

    def takeoff(self, altitude_m: float) -> None:
        """NAV_TAKEOFF to ``altitude_m`` above home.

        PX4 reads param 7 as AMSL altitude, so it is home altitude + ``altitude_m``; ArduPilot
        reads it relative to home.
        """
        if not (math.isfinite(altitude_m) and 0.5 <= altitude_m <= 500.0):
            raise TransactionError("takeoff altitude must be 0.5-500 m above home")
        v = self.link.store.view(self.link.clock())
        nan = math.nan
        if v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            p7 = altitude_m
        else:
            home = self.home_altitude_m()
            if home is None:
                raise TransactionError("the vehicle reports no home altitude; cannot take off")
            p7 = home + altitude_m
        self.checked(cmd.MAV_CMD_NAV_TAKEOFF, (nan, 0.0, 0.0, nan, nan, nan, p7), "takeoff")

    def home_altitude_m(self, wait_s: float = 2.0) -> float | None:
        """Home altitude AMSL [m]: HOME_POSITION (asked for if missing), else the difference of
        GLOBAL_POSITION_INT's AMSL and relative altitudes."""
        store, clock = self.link.store, self.link.clock
        v = store.view(clock())
        if v.home_alt_m is None:
            self.command_long(cmd.MAV_CMD_REQUEST_MESSAGE, (float(HOME_POSITION_ID),))
            deadline = time.monotonic() + wait_s
            while v.home_alt_m is None and time.monotonic() < deadline:
                time.sleep(0.05)
                v = store.view(clock())
        if v.home_alt_m is not None:
            return v.home_alt_m
        if v.alt_amsl_m is not None and v.alt_m is not None:
            return v.alt_amsl_m - v.alt_m
        return None

    def land(self) -> None:
        nan = math.nan
        self.checked(cmd.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan), "land")

    def rtl(self) -> None:
        self.checked(cmd.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), "return to launch")

    def hold(self) -> None:
        v = self.link.store.view(self.link.clock())
        self.set_mode("LOITER" if v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else "AUTO.LOITER")

    def reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float | None = None) -> None:
        """DO_REPOSITION (COMMAND_INT, global frame): fly to the point and hold there. The
        altitude stays as it is unless given (AMSL); the vehicle switches to its hold mode."""
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            raise TransactionError("go here: latitude/longitude out of range")
        nan = math.nan
        alt = nan if alt_amsl_m is None else alt_amsl_m
        self.checked(
            cmd.MAV_CMD_DO_REPOSITION,
            (-1.0, float(MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, nan, lat_deg, lon_deg, alt),
            "go here",
            frame=MAV_FRAME_GLOBAL_INT,
        )

    def pause_continue(self, pause: bool) -> None:
        """DO_PAUSE_CONTINUE: 0 holds the mission where it is, 1 continues it."""
        self.checked(
            cmd.MAV_CMD_DO_PAUSE_CONTINUE, (0.0 if pause else 1.0,),
            "pause mission" if pause else "continue mission",
        )  # fmt: skip

    def change_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED (ground speed) for the mission and repositions."""
        if not (math.isfinite(speed_m_s) and 0.1 <= speed_m_s <= 50.0):
            raise TransactionError("speed must lie in 0.1..50 m/s")
        self.checked(
            cmd.MAV_CMD_DO_CHANGE_SPEED, (1.0, speed_m_s, -1.0), f"speed {speed_m_s:g} m/s"
        )

    def reboot(self) -> None:
        """PREFLIGHT_REBOOT_SHUTDOWN p1 = 1: reboot the autopilot."""
        self.checked(cmd.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (1.0,), "reboot")

    def set_message_interval(self, msg_id: int, rate_hz: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: ``msg_id`` at ``rate_hz`` (0 < rate <= 1000); a rate of
        0 asks for the vehicle's default rate back (interval 0), -1 stops the stream."""
        if rate_hz == 0.0:
            interval = 0.0
        elif rate_hz == -1.0:
            interval = -1.0
        elif math.isfinite(rate_hz) and 0.0 < rate_hz <= 1000.0:
            interval = 1e6 / rate_hz
        else:
            raise TransactionError("message rate must lie in (0, 1000] Hz (0 = default, -1 = off)")
        self.checked(cmd.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msg_id), interval), "message rate")


def _text(msg) -> str:
    t = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
    return t.rstrip("\x00")
