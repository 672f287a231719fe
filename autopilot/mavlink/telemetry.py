"""Telemetry streams, message intervals, one-shot requests and the vehicle's identity.

Streams are scheduled in simulated time (so a log of a run has the same samples at every
speed). Each message has a default rate from its TEL_* parameter; MAV_CMD_SET_MESSAGE_INTERVAL
overrides it per message id (-1 = off, 0 = back to the default) and MESSAGE_INTERVAL reports the
rate in force. A requested interval is clamped to the stream's documented range (the maximum of
its TEL_* parameter: 400 Hz for ATTITUDE; HEARTBEAT 1..10 Hz and never off, so no peer can make
the vehicle vanish for the others), and each peer may change streams ``STREAM_CHANGE_RATE_HZ``
times a second (the changes are vehicle-wide). MAV_CMD_REQUEST_MESSAGE (and the legacy
REQUEST_AUTOPILOT_CAPABILITIES, REQUEST_PROTOCOL_VERSION, GET_HOME_POSITION) send one message
to the asking peer. Message ids from the wire are checked against their field's range (24-bit
ids, uint16 in MESSAGE_INTERVAL) before anything is packed.

Reported values are the vehicle's estimate (what a real autopilot knows), not the truth;
battery figures come from the battery model (a sensor in its own right).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.core import FlightMode
from autopilot.mavlink.codec import MSG_ID_PROTOCOL_VERSION, M, ProtocolVersionMessage
from autopilot.mavlink.commands import (
    ACCEPTED,
    DENIED,
    FAILED,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    Command,
    CommandService,
    Result,
)
from autopilot.mavlink.modes import custom_mode
from autopilot.mavlink.router import Peer, RateLimiter, Router
from autopilot.mavlink.vocabulary import MAV_LANDED_STATE
from autopilot.parameters import ParamStore

MAV_TYPE_TRICOPTER = 15
MAV_AUTOPILOT_PX4 = 12
UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF

# (message id, TEL_* parameter that sets its default rate)
STREAMS: tuple[tuple[int, str], ...] = (
    (M.MAVLINK_MSG_ID_HEARTBEAT, ""),  # fixed 1 Hz default
    (M.MAVLINK_MSG_ID_SYS_STATUS, "TEL_SYS_HZ"),
    (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "TEL_SYS_HZ"),
    (M.MAVLINK_MSG_ID_BATTERY_STATUS, "TEL_SYS_HZ"),
    (M.MAVLINK_MSG_ID_ATTITUDE, "TEL_ATT_HZ"),
    (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, "TEL_ATT_HZ"),
    (M.MAVLINK_MSG_ID_ATTITUDE_TARGET, "TEL_ATT_TGT_HZ"),
    (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "TEL_POS_HZ"),
    (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "TEL_POS_HZ"),
    (M.MAVLINK_MSG_ID_VFR_HUD, "TEL_HUD_HZ"),
    (M.MAVLINK_MSG_ID_ALTITUDE, "TEL_HUD_HZ"),
    (M.MAVLINK_MSG_ID_GPS_RAW_INT, "TEL_GPS_HZ"),
    (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, "TEL_SERVO_HZ"),
    (M.MAVLINK_MSG_ID_HOME_POSITION, "TEL_HOME_HZ"),
    (M.MAVLINK_MSG_ID_DEBUG_VECT, "TEL_CTL_HZ"),
)
MAX_RATE_HZ = 1000.0
HEARTBEAT_HZ_RANGE = (1.0, 10.0)  # link-loss detectors (QGC 3.5 s, MAVSDK 3 s) need >= 1 Hz
EXTRA_STREAM_MAX_HZ = 50.0  # streams added with add_stream and no TEL_* parameter
STREAM_CHANGE_RATE_HZ = 10.0  # SET_MESSAGE_INTERVAL per peer and second (bursts of 20)
MAX_MSG_ID = 0xFFFFFF  # MAVLink 2 message ids are 24 bits
MAX_INTERVAL_MSG_ID = 0xFFFF  # MESSAGE_INTERVAL.message_id is a uint16
RECHECK_S = 0.01  # wall-capped streams are looked at again after this much simulated time

# MAV_SYS_STATUS_SENSOR bits we report
S_GYRO = M.MAV_SYS_STATUS_SENSOR_3D_GYRO
S_ACCEL = M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
S_MAG = M.MAV_SYS_STATUS_SENSOR_3D_MAG
S_BARO = M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
S_GPS = M.MAV_SYS_STATUS_SENSOR_GPS
S_RATE = M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
S_ATT = M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
S_YAW = M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
S_Z = M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
S_MOTORS = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
S_AHRS = M.MAV_SYS_STATUS_AHRS
S_BATTERY = M.MAV_SYS_STATUS_SENSOR_BATTERY
S_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK

CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED  # issue 14: offboard by position
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE  # issue 14: geofence through the mission protocol
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY  # issue 14: rally points, used by RTL
)
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255  # 0.1.0, FIRMWARE_VERSION_TYPE_OFFICIAL


@dataclass
class _Stream:
    msg_id: int
    param: str
    override_us: int | None = None  # set by SET_MESSAGE_INTERVAL; -1 = disabled
    next_due_s: float = 0.0
    next_wall_s: float = -math.inf


class TelemetryService:
    """Streams for every peer plus the request/interval commands (router service shape)."""

    def __init__(
        self,
        router: Router,
        vehicle,
        store: ParamStore,
        commands: CommandService,
        prearm: Callable[[], list[str]] | None = None,
        load: Callable[[], float] | None = None,
        wall: Callable[[], float] | None = None,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        """``vehicle`` is an :class:`autopilot.vehicle.Vehicle`; ``load()`` the loop's CPU
        load (0..1) for SYS_STATUS; ``wall()`` the scheduler's wall clock (s), given for
        unpaced runs only, caps stream rates per wall second (TEL_WALL_CAP); ``on_error(text)``
        reports a stream whose builder or send raised (once per stream; default: stderr)."""
        self.on_error = on_error or (lambda text: print(text, file=sys.stderr, flush=True))
        self.stream_errors: dict[int, int] = {}
        """Failed sends per message id: a failing stream is skipped for that slot only."""
        self.router = router
        self.v = vehicle
        self.store = store
        self.prearm = prearm or vehicle.prearm_failures
        self.load = load or (lambda: 0.0)
        self.wall = wall
        self._next_wall_any = -math.inf
        self.streams = {mid: _Stream(mid, p) for mid, p in STREAMS}
        self._next_any = 0.0
        self._extra_defaults: dict[int, float] = {}
        self._extra_max: dict[int, float] = {}
        self.builders: dict[int, Callable[[], list]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: lambda: [self.heartbeat()],
            M.MAVLINK_MSG_ID_SYS_STATUS: lambda: [self.sys_status()],
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: lambda: [self.extended_sys_state()],
            M.MAVLINK_MSG_ID_BATTERY_STATUS: lambda: [self.battery_status()],
            M.MAVLINK_MSG_ID_ATTITUDE: lambda: [self.attitude()],
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: lambda: [self.attitude_quaternion()],
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: lambda: [self.attitude_target()],
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: lambda: [self.local_position()],
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda: [self.global_position()],
            M.MAVLINK_MSG_ID_VFR_HUD: lambda: [self.vfr_hud()],
            M.MAVLINK_MSG_ID_ALTITUDE: lambda: [self.altitude()],
            M.MAVLINK_MSG_ID_GPS_RAW_INT: lambda: [self.gps_raw()],
            M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: lambda: [self.servo_output()],
            M.MAVLINK_MSG_ID_HOME_POSITION: lambda: [self.home_position()],
            M.MAVLINK_MSG_ID_DEBUG_VECT: self.controller_internals,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: [self.autopilot_version()],
            MSG_ID_PROTOCOL_VERSION: lambda: [ProtocolVersionMessage()],
        }
        self.stream_changes = RateLimiter(
            STREAM_CHANGE_RATE_HZ,
            2 * STREAM_CHANGE_RATE_HZ,
            getattr(router, "clock", time.perf_counter),
        )
        if hasattr(router, "on_peer_expired"):
            router.on_peer_expired.append(self.stream_changes.forget)
        c = commands
        c.register(M.MAV_CMD_SET_MESSAGE_INTERVAL, self._cmd_set_interval)
        c.register(M.MAV_CMD_GET_MESSAGE_INTERVAL, self._cmd_get_interval)
        c.register(M.MAV_CMD_REQUEST_MESSAGE, self._cmd_request_message)
        c.register(
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            lambda cmd, peer: self._one_shot(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, peer),
        )
        c.register(
            M.MAV_CMD_REQUEST_PROTOCOL_VERSION,
            lambda cmd, peer: self._one_shot(MSG_ID_PROTOCOL_VERSION, peer),
        )
        c.register(
            M.MAV_CMD_GET_HOME_POSITION,
            lambda cmd, peer: self._one_shot(M.MAVLINK_MSG_ID_HOME_POSITION, peer),
        )
        store.on_change("TEL_", lambda n, v: self._reschedule())
        self._reschedule()

    # -- scheduling ----------------------------------------------------------------------------
    def add_stream(
        self,
        msg_id: int,
        builder: Callable[[], list],
        param: str = "",
        default_hz: float = 0.0,
        max_hz: float = EXTRA_STREAM_MAX_HZ,
    ) -> None:
        """Register another stream (missions: MISSION_CURRENT, CURRENT_MODE ...).

        ``param`` names its TEL_*-style rate parameter (whose maximum is the stream's); without
        one ``default_hz`` applies and SET_MESSAGE_INTERVAL may raise it up to ``max_hz``.
        """
        self.builders[msg_id] = builder
        self.streams[msg_id] = _Stream(msg_id, param)
        self._extra_defaults[msg_id] = float(default_hz)
        self._extra_max[msg_id] = float(max_hz)
        self._reschedule()

    def rate_range_hz(self, msg_id: int) -> tuple[float, float]:
        """The rates SET_MESSAGE_INTERVAL may choose for ``msg_id`` (lowest > 0, highest)."""
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            return HEARTBEAT_HZ_RANGE
        s = self.streams[msg_id]
        if s.param:
            return 0.0, float(self.store.definition(s.param).max)
        return 0.0, self._extra_max.get(msg_id, EXTRA_STREAM_MAX_HZ)

    def rate_hz(self, msg_id: int) -> float:
        """The rate in force for ``msg_id`` (0 = off)."""
        s = self.streams.get(msg_id)
        if s is None:
            return 0.0
        if s.override_us is not None:
            return 0.0 if s.override_us < 0 else 1e6 / s.override_us
        return self.default_rate_hz(msg_id)

    def default_rate_hz(self, msg_id: int) -> float:
        s = self.streams[msg_id]
        if s.param:
            return float(self.store[s.param])
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            return 1.0
        return self._extra_defaults.get(msg_id, 0.0)

    def _reschedule(self) -> None:
        """Rates changed: rebuild the list of active streams and look at them all now."""
        self._active = []
        for st in self.streams.values():
            hz = self.rate_hz(st.msg_id)
            if hz > 0.0:
                self._active.append((st, 1.0 / hz))
        self._next_any = 0.0

    def tick(self, now_s: float) -> None:
        """Send every stream that is due at simulated time ``now_s``.

        With a wall clock (given for ``--speedup max`` only) and TEL_WALL_CAP, a stream also
        waits until 0.9 of its period has passed on the wall clock since it last went out, so
        clients get the nominal rates per wall second instead of hundreds of times more (the
        trajectory is unaffected: telemetry is output only). Paced runs are never capped: in
        real time a catch-up after a stall must not drop samples, and at ``--speedup X`` the
        rates scale with X as in PX4 SITL.
        """
        if now_s + 1e-9 < self._next_any:  # same tolerance as the scheduler's due check
            return
        cap = self.wall is not None and self.store.values["TEL_WALL_CAP"] > 0.5
        w = self.wall() if cap else 0.0
        if cap and w < self._next_wall_any:
            self._next_any = now_s + RECHECK_S
            return
        router = self.router
        batch = hasattr(router, "begin_batch")
        if batch:
            router.begin_batch()  # this tick's streams: one datagram per client (PX4's way)
        try:
            self._send_due(now_s, cap, w)
        finally:
            if batch:
                router.end_batch()

    def _send_due(self, now_s: float, cap: bool, w: float) -> None:
        next_any = math.inf
        next_wall = math.inf
        send = self.router.send
        builders = self.builders
        at = now_s + 1e-9
        recheck = now_s + RECHECK_S
        for s, period in self._active:
            if at >= s.next_due_s and (not cap or w >= s.next_wall_s):
                try:
                    for msg in builders[s.msg_id]():
                        send(msg)
                except Exception as exc:  # telemetry is output only: never stop the loop
                    self._stream_failed(s.msg_id, exc)
                # keep the phase (no drift); skip missed slots instead of bursting
                s.next_due_s += period
                if s.next_due_s <= now_s:
                    s.next_due_s = now_s + period
                if cap:
                    s.next_wall_s = w + 0.9 * period
            due = s.next_due_s
            if cap:
                if s.next_wall_s > w and due < recheck:
                    due = recheck
                if s.next_wall_s < next_wall:
                    next_wall = s.next_wall_s
            if due < next_any:  # comparisons, not min(): this loop runs for every stream
                next_any = due
        self._next_any = next_any
        self._next_wall_any = next_wall if cap else -math.inf

    def _stream_failed(self, msg_id: int, exc: Exception) -> None:
        """A stream raised: count it, say so the first time, and let the loop run on. Nothing
        the vehicle computes may stop the scheduler through its telemetry."""
        n = self.stream_errors.get(msg_id, 0) + 1
        self.stream_errors[msg_id] = n
        if n == 1:
            self.on_error(
                f"telemetry stream {msg_id} failed ({type(exc).__name__}: {exc}); "
                "skipping its failing samples, the loop keeps running"
            )

    # -- commands ------------------------------------------------------------------------------
    def _cmd_set_interval(self, cmd: Command, peer: Peer) -> Result:
        if not cmd.given(1) or not cmd.given(2):
            return Result(DENIED, text="SET_MESSAGE_INTERVAL: message id and interval needed")
        mid = cmd.whole(1, 0, MAX_MSG_ID)
        if mid is None or mid not in self.streams:
            return Result(
                UNSUPPORTED, text=f"SET_MESSAGE_INTERVAL: no stream for message {cmd.p(1):g}"
            )
        if not self.stream_changes.allow(peer):
            return Result(
                TEMPORARILY_REJECTED,
                text=f"SET_MESSAGE_INTERVAL: more than {STREAM_CHANGE_RATE_HZ:g} changes/s",
            )
        s = self.streams[mid]
        us = cmd.p(2)
        lo_hz, hi_hz = self.rate_range_hz(mid)
        text = ""
        if us == 0:
            s.override_us = None
        elif us < 0:
            if lo_hz > 0:
                return Result(DENIED, text=f"SET_MESSAGE_INTERVAL: message {mid} cannot be off")
            s.override_us = -1
        else:
            want = max(1, round(us))
            fastest = math.ceil(1e6 / hi_hz) if hi_hz > 0 else want
            slowest = math.floor(1e6 / lo_hz) if lo_hz > 0 else math.inf
            s.override_us = int(min(max(want, fastest), slowest))
            if s.override_us != want:
                text = (
                    f"message {mid} interval {want} us clamped to {s.override_us} us "
                    f"({1e6 / s.override_us:g} Hz)"
                )
        s.next_due_s = 0.0
        self._reschedule()
        return Result(ACCEPTED, text=text)

    def _cmd_get_interval(self, cmd: Command, peer: Peer) -> Result:
        mid = cmd.whole(1, 0, MAX_INTERVAL_MSG_ID)
        if mid is None:
            return Result(DENIED, text="GET_MESSAGE_INTERVAL: message id must be 0..65535")
        if mid not in self.streams:
            return Result(ACCEPTED, followups=(M.MAVLink_message_interval_message(mid, 0),))
        hz = self.rate_hz(mid)
        interval = -1 if hz <= 0 else round(1e6 / hz)
        return Result(ACCEPTED, followups=(M.MAVLink_message_interval_message(mid, interval),))

    def _cmd_request_message(self, cmd: Command, peer: Peer) -> Result:
        mid = cmd.whole(1, 0, MAX_MSG_ID)
        if mid is None:
            return Result(DENIED, text="REQUEST_MESSAGE: message id must be 0..16777215")
        return self._one_shot(mid, peer)

    def _one_shot(self, mid: int, peer: Peer) -> Result:
        builder = self.builders.get(mid)
        if builder is None:
            return Result(UNSUPPORTED, result_param2=mid)
        try:
            msgs = builder()
        except Exception:
            return Result(FAILED, result_param2=mid)
        return Result(ACCEPTED, result_param2=mid, followups=tuple(msgs))

    # -- messages ------------------------------------------------------------------------------
    def _boot_ms(self) -> int:
        return int(self.v.time_s * 1000.0) & 0xFFFFFFFF

    def _boot_us(self) -> int:
        return int(self.v.time_s * 1e6)

    def heartbeat(self) -> M.MAVLink_heartbeat_message:
        v = self.v
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if v.mode.is_auto or v.mode == FlightMode.OFFBOARD:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
            if v.mode.is_auto:
                base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        else:
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if v.failsafe:
            status = M.MAV_STATE_CRITICAL
        elif v.armed:
            status = M.MAV_STATE_ACTIVE
        else:
            status = M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(
            MAV_TYPE_TRICOPTER, MAV_AUTOPILOT_PX4, base, custom_mode(v.mode), status, 3
        )

    def sensor_bits(self) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, health), honest: health follows the simulation."""
        v = self.v
        present = (
            S_GYRO
            | S_ACCEL
            | S_MAG
            | S_BARO
            | S_GPS
            | S_RATE
            | S_ATT
            | S_YAW
            | S_Z
            | S_MOTORS
            | S_AHRS
            | S_BATTERY
            | S_PREARM
        )
        enabled = present
        health = S_GYRO | S_ACCEL | S_MAG | S_BARO | S_RATE | S_ATT | S_YAW | S_Z
        if v.sensors.gps_fix >= 3:
            health |= S_GPS
        if v.estimator.aligned:
            health |= S_AHRS
        if v.motors_healthy:  # from the ESC telemetry, as a real autopilot knows it
            health |= S_MOTORS
        if v.battery_remaining() > self.store["BAT_CRIT_THR"]:
            health |= S_BATTERY
        if v.fc is None:
            health &= ~(S_RATE | S_ATT | S_YAW | S_Z)
        if not self.prearm():
            health |= S_PREARM
        return present, enabled, health

    def sys_status(self) -> M.MAVLink_sys_status_message:
        bat = self.v.battery
        present, enabled, health = self.sensor_bits()
        rx = self.router.rx_counters()
        total = rx.frames + rx.dropped
        drop = int(10000 * rx.dropped / total) if total else 0
        return M.MAVLink_sys_status_message(
            present,
            enabled,
            health,
            min(1000, int(self.load() * 1000)),
            int(bat.voltage_v * 1000),
            int(bat.current_a * 100),
            max(0, min(100, round(bat.remaining * 100))),
            min(10000, drop),
            min(65535, rx.dropped),
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def extended_sys_state(self) -> M.MAVLink_extended_sys_state_message:
        return M.MAVLink_extended_sys_state_message(
            M.MAV_VTOL_STATE_UNDEFINED, MAV_LANDED_STATE[self.v.landed_state]
        )

    def battery_status(self) -> M.MAVLink_battery_status_message:
        bat = self.v.battery
        rem = bat.remaining
        if rem <= self.store["BAT_CRIT_THR"]:
            charge = M.MAV_BATTERY_CHARGE_STATE_CRITICAL
        elif rem <= self.store["BAT_LOW_THR"]:
            charge = M.MAV_BATTERY_CHARGE_STATE_LOW
        else:
            charge = M.MAV_BATTERY_CHARGE_STATE_OK
        mv = min(65534, int(bat.voltage_v * 1000))
        return M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            INT16_MAX,
            [mv] + [UINT16_MAX] * 9,
            int(bat.current_a * 100),
            -1,
            -1,
            max(0, min(100, round(rem * 100))),
            0,
            charge,
            [0, 0, 0, 0],
            0,
            0,
        )

    def attitude(self) -> M.MAVLink_attitude_message:
        e = self.v.est
        phi, theta, psi = e.euler_rad
        p, q, r = e.omega_body_rad_s
        return M.MAVLink_attitude_message(self._boot_ms(), phi, theta, psi, p, q, r)

    def attitude_quaternion(self) -> M.MAVLink_attitude_quaternion_message:
        e = self.v.est
        w, x, y, z = e.quaternion_wxyz
        p, q, r = e.omega_body_rad_s
        return M.MAVLink_attitude_quaternion_message(
            self._boot_ms(), w, x, y, z, p, q, r, [0.0, 0.0, 0.0, 0.0]
        )

    def attitude_target(self) -> M.MAVLink_attitude_target_message:
        v = self.v
        sp = v.setpoint
        phi, theta = float(sp.euler_rad[0]), float(sp.euler_rad[1])
        psi = v.fc.psi_sp_rad if v.fc else sp.euler_rad[2]  # 20 Hz: not all of internals()
        q = _euler_to_quat(phi, theta, float(psi))
        rate = sp.yaw_rate_rad_s if sp.yaw_rate_rad_s is not None else 0.0
        thrust = v.thrust_cmd_n / v.hover_thrust_n * self.store["MPC_THR_HOVER"]
        return M.MAVLink_attitude_target_message(
            self._boot_ms(), 0x03, list(q), 0.0, 0.0, float(rate), max(0.0, min(1.0, thrust))
        )

    def local_position(self) -> M.MAVLink_local_position_ned_message:
        e = self.v.est
        (x, y, z), (vx, vy, vz) = e.position_ned_m, e.velocity_ned_m_s
        return M.MAVLink_local_position_ned_message(self._boot_ms(), x, y, z, vx, vy, vz)

    def global_position(self) -> M.MAVLink_global_position_int_message:
        v = self.v
        e = v.est
        n, east, d = e.position_ned_m
        lat, lon, alt = v.home.ned_to_geodetic(n, east, d)
        vn, ve, vd = e.velocity_ned_m_s
        hdg = math.degrees(e.euler_rad[2]) % 360.0
        return M.MAVLink_global_position_int_message(
            self._boot_ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(-d * 1000),
            _i16(vn * 100),
            _i16(ve * 100),
            _i16(vd * 100),
            round(hdg * 100) % 36000,
        )

    def gps_raw(self) -> M.MAVLink_gps_raw_int_message:
        v = self.v
        s = v.sensors
        n, e, d = (float(x) for x in s.gps_position_ned_m)
        lat, lon, alt = v.home.ned_to_geodetic(n, e, d)
        vn, ve = float(s.gps_velocity_ned_m_s[0]), float(s.gps_velocity_ned_m_s[1])
        fix = int(s.gps_fix)
        speed = math.hypot(vn, ve)
        cog = (math.degrees(math.atan2(ve, vn)) % 360.0) if speed > 0.2 else 0.0
        if fix < 2:
            lat = lon = 0.0
            alt = 0.0
        return M.MAVLink_gps_raw_int_message(
            self._boot_us(),
            fix,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            80 if fix >= 3 else UINT16_MAX,
            120 if fix >= 3 else UINT16_MAX,
            min(65534, round(speed * 100)),
            round(cog * 100) % 36000 if speed > 0.2 else UINT16_MAX,
            int(s.gps_satellites),
            round(alt * 1000),
            500,
            800,
            100,
            0,
            0,
        )

    def vfr_hud(self) -> M.MAVLink_vfr_hud_message:
        v = self.v
        e = v.est
        vn, ve, vd = e.velocity_ned_m_s
        gs = math.hypot(vn, ve)
        alt = v.home.alt_amsl_m - e.position_ned_m[2]
        throttle = round(100 * v.thrust_cmd_n / v.max_thrust_n) if v.armed else 0
        hdg = round(math.degrees(e.euler_rad[2])) % 360
        return M.MAVLink_vfr_hud_message(gs, gs, hdg, max(0, min(100, throttle)), alt, -vd)

    def altitude(self) -> M.MAVLink_altitude_message:
        v = self.v
        h = -v.est.position_ned_m[2]
        baro = float(v.sensors.baro_alt_m)
        amsl = v.home.alt_amsl_m + h
        return M.MAVLink_altitude_message(
            self._boot_us(), v.home.alt_amsl_m + baro, amsl, h, h, float("nan"), h
        )

    def servo_output(self) -> M.MAVLink_servo_output_raw_message:
        v = self.v
        wmax = v.p.max_rotor_speed_rad_s
        lim = v.p.servo_limit_rad
        motors = [
            (1000 + round(1000 * min(1.0, max(0.0, float(w) / wmax)))) if v.armed else 900
            for w in v.w_ref
        ]
        tail = 1500 + round(500 * max(-1.0, min(1.0, v.alpha_cmd / lim)))
        return M.MAVLink_servo_output_raw_message(
            self._boot_us() & 0xFFFFFFFF,
            0,
            motors[0],
            motors[1],
            motors[2],
            tail,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def home_position(self) -> M.MAVLink_home_position_message:
        h = self.v.home
        return M.MAVLink_home_position_message(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_amsl_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self._boot_us(),
        )

    def autopilot_version(self) -> M.MAVLink_autopilot_version_message:
        sysid = self.router.sysid
        return M.MAVLink_autopilot_version_message(
            CAPABILITIES,
            FLIGHT_SW_VERSION,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x5452490000000000 | sysid,
            [0] * 18,
        )

    def controller_internals(self) -> list:
        """DEBUG_VECT per channel c in (phi, the, psi, h), documented in docs/MAVLINK.md:

        ``G.c`` = fuzzy gains (G_R, G_S, G_T) or, for ARST, ``A.c`` = (a1, a2, a3);
        ``S.c`` = (s0, s1, s2); ``RT.c`` = (r0, r1, t0); ``E.c`` = (MIT error e = y - ym,
        tracking error uc - y, reference-model output ym) or for ARST (prediction error,
        tracking error, cond(M)).
        """
        v = self.v
        if v.fc is None:
            return []
        d = v.fc.internals()
        us = self._boot_us()
        sp = v.setpoint
        e = v.est
        y = (e.euler_rad[0], e.euler_rad[1], e.euler_rad[2], -e.position_ned_m[2])
        uc = (
            sp.euler_rad[0],
            sp.euler_rad[1],
            d.get("psi_sp_rad", sp.euler_rad[2]),
            d.get("alt_sp_m", y[3]),
        )
        out = []
        arst = "phi.a1" in d
        for i, (ch, short) in enumerate(
            (("phi", "phi"), ("theta", "the"), ("psi", "psi"), ("h", "h"))
        ):
            g = d.get
            if arst:
                first = (f"A.{short}", g(f"{ch}.a1", 0.0), g(f"{ch}.a2", 0.0), g(f"{ch}.a3", 0.0))
                err = (g(f"{ch}.eps", 0.0), uc[i] - y[i], g(f"{ch}.cond", 0.0))
            else:
                first = (
                    f"G.{short}",
                    g(f"{ch}.G_R", 0.0),
                    g(f"{ch}.G_S", 0.0),
                    g(f"{ch}.G_T", 0.0),
                )
                err = (g(f"{ch}.e_mit", 0.0), uc[i] - y[i], g(f"{ch}.ym", 0.0))
            trk = uc[i] - y[i]
            if i == 2:
                trk = (trk + math.pi) % (2 * math.pi) - math.pi
                err = (err[0], trk, err[2])
            for name, a, b, c in (
                first,
                (f"S.{short}", g(f"{ch}.s0", 0.0), g(f"{ch}.s1", 0.0), g(f"{ch}.s2", 0.0)),
                (f"RT.{short}", g(f"{ch}.r0", 0.0), g(f"{ch}.r1", 0.0), g(f"{ch}.t0", 0.0)),
                (f"E.{short}", *err),
            ):
                out.append(M.MAVLink_debug_vect_message(name.encode(), us, _f(a), _f(b), _f(c)))
        return out


def _f(x: float) -> float:
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


def _euler_to_quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
