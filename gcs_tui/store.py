"""The thread-safe telemetry store between the link's reader thread and the UI.

The reader thread calls :meth:`TelemetryStore.ingest` for every MAVLink message (250 Hz and
more); the app takes a :meth:`TelemetryStore.view` and plot windows at its own 10-30 Hz redraw
rate. Ingest only updates numbers and appends to ring buffers, so it never waits on the UI.
Times are seconds on the caller's clock (monotonic in the app, fixed numbers in tests).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gcs_tui.commands import command_name
from gcs_tui.mav import (
    MAV_COMP_ID_AUTOPILOT1,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_SYS_STATUS_PREARM_CHECK,
    MAV_TYPE_GCS,
    MavResult,
    Severity,
    result_name,
    severity_name,
)
from gcs_tui.modes import decode_mode

LANDED_STATES = {0: "unknown", 1: "on ground", 2: "in air", 3: "taking off", 4: "landing"}
GPS_FIX = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK fixed"}
SEVERITY_NAMES = tuple(severity_name(i) for i in range(8))
REQUEST_MESSAGE = 512  # MAV_CMD_REQUEST_MESSAGE
REBOOT_BACKSTEP_MS = 2000  # time_boot_ms this far behind the last value: the vehicle restarted
TRAIL_MIN_STEP_M = 0.5  # the map's trail keeps a point when the vehicle moved this far
PLOT_RATE_HZ = 50.0  # plot series keep at most this many samples per second
PREARM_WORDS = ("prearm", "pre-arm", "preflight", "arming denied", "arm denied", "not ready")


class RingSeries:
    """A fixed-capacity time series (seconds, value) kept in two numpy ring buffers."""

    def __init__(self, capacity: int, min_interval_s: float = 1.0 / PLOT_RATE_HZ) -> None:
        self._t = np.zeros(capacity)
        self._v = np.zeros(capacity)
        self._n = 0  # samples written in total
        self._min_dt = min_interval_s
        self._last_t = -math.inf

    def append(self, t_s: float, value: float) -> None:
        """Add a sample unless it comes sooner than the decimation interval after the last."""
        if t_s - self._last_t < self._min_dt or not math.isfinite(value):
            return
        i = self._n % len(self._t)
        self._t[i] = t_s
        self._v[i] = value
        self._n += 1
        self._last_t = t_s

    def __len__(self) -> int:
        return min(self._n, len(self._t))

    def window(self, t0_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the samples with time >= t0_s, oldest first."""
        cap = len(self._t)
        if self._n <= cap:
            t, v = self._t[: self._n], self._v[: self._n]
        else:
            i = self._n % cap
            t = np.concatenate((self._t[i:], self._t[:i]))
            v = np.concatenate((self._v[i:], self._v[:i]))
        k = int(np.searchsorted(t, t0_s, side="left"))
        return t[k:].copy(), v[k:].copy()

    def last(self) -> float | None:
        if self._n == 0:
            return None
        return float(self._v[(self._n - 1) % len(self._t)])


@dataclass(frozen=True)
class LogLine:
    """One line of the messages log. ``severity`` is MAV_SEVERITY (0 emergency .. 7 debug)."""

    seq: int
    t_s: float
    severity: Severity
    text: str
    source: str  # "vehicle" (STATUSTEXT), "ack" (COMMAND_ACK) or "gcs" (this program)


@dataclass(frozen=True)
class ParamEntry:
    """A parameter as the vehicle last reported it (PARAM_VALUE)."""

    name: str
    value: float
    type: int
    index: int


@dataclass(frozen=True)
class AvailableMode:
    """One AVAILABLE_MODES entry: what the vehicle says it can fly."""

    index: int
    name: str
    standard_mode: int
    custom_mode: int
    properties: int


@dataclass(frozen=True)
class VehicleView:
    """A consistent copy of everything the screens show, taken under the store's lock.

    Angles are degrees (the user edge), altitude metres up-positive above home, speeds m/s.
    ``None`` means the vehicle has not sent that value yet.
    """

    now_s: float = 0.0
    connected: bool = False  # a heartbeat arrived within the link timeout
    ever_connected: bool = False
    heartbeat_age_s: float | None = None
    packet_rate_hz: float = 0.0
    packets: int = 0
    lost: int = 0
    bad_data: int = 0
    system_id: int | None = None
    component_id: int | None = None
    autopilot: int | None = None
    mav_type: int | None = None
    base_mode: int = 0
    custom_mode: int = 0
    armed: bool = False
    mode: str = "-"
    system_status: int | None = None
    landed_state: int | None = None
    battery_v: float | None = None
    battery_a: float | None = None
    battery_pct: float | None = None
    gps_fix: int | None = None
    gps_sats: int | None = None
    prearm_ok: bool | None = None
    prearm_reasons: tuple[str, ...] = ()
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    rollspeed_dps: float | None = None
    pitchspeed_dps: float | None = None
    yawspeed_dps: float | None = None
    roll_sp_deg: float | None = None
    pitch_sp_deg: float | None = None
    yaw_sp_deg: float | None = None
    thrust_sp: float | None = None
    alt_m: float | None = None  # above home
    alt_amsl_m: float | None = None
    climb_m_s: float | None = None
    groundspeed_m_s: float | None = None
    heading_deg: float | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    north_m: float | None = None
    east_m: float | None = None
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    home_alt_m: float | None = None
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_reached: tuple[int, ...] = ()
    param_count: int | None = None
    params_received: int = 0
    internals: dict[str, float] = field(default_factory=dict)
    boot_epoch: int = 0  # bumps when the vehicle restarted (time_boot_ms went back)
    link_epoch: int = 0  # bumps when the vehicle's heartbeat came back after LINK LOST
    armed_since_s: float | None = None  # when the vehicle armed (this program's clock)
    flight_time_s: float = 0.0  # armed time of the current (or last) flight
    available_modes: tuple[AvailableMode, ...] = ()  # from AVAILABLE_MODES, when complete
    mission_speed_m_s: float | None = None

    @property
    def stale(self) -> bool:
        """The link was up and is lost: every number shown is old."""
        return self.ever_connected and not self.connected


def quaternion_to_euler_deg(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Euler ZYX (roll, pitch, yaw) in degrees from a scalar-first unit quaternion (FRD/NED)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def internals_group(name: str) -> str:
    """The plot group of a NAMED_VALUE_FLOAT / DEBUG_VECT series name.

    Names share a group when they share the text before the first separator ('_', '.', '/',
    ':'), e.g. ``GR_roll`` and ``GR_pitch`` -> ``GR``; a name without a separator is its own
    group with its trailing digits dropped (``theta1``, ``theta2`` -> ``theta``).
    """
    if len(name) > 2 and name[-2] == "." and name[-1] in "xyz":
        return name[:-2]  # the three axes of one DEBUG_VECT
    for sep in ("_", ".", "/", ":"):
        head, found, _ = name.partition(sep)
        if found and head:
            return head
    stripped = name.rstrip("0123456789")
    return stripped or name


def _f(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


class TelemetryStore:
    """Latest vehicle state, plot series, messages and parameters, shared across threads."""

    def __init__(self, history_s: float = 120.0, link_timeout_s: float = 3.5) -> None:
        self.history_s = history_s
        self.link_timeout_s = link_timeout_s
        self._lock = threading.RLock()
        self._cap = int(history_s * PLOT_RATE_HZ) + 16
        self._view = VehicleView()
        self._series: dict[str, RingSeries] = {}
        self._internals: dict[str, RingSeries] = {}
        self._internals_latest: dict[str, float] = {}
        self._internals_first: dict[str, float] = {}  # the first value heard of each
        self._log: deque[LogLine] = deque(maxlen=1000)
        self._log_seq = 0
        self._params: dict[str, ParamEntry] = {}
        self._param_indices: set[int] = set()
        self._reached: set[int] = set()
        self._prearm: deque[tuple[float, str]] = deque(maxlen=6)
        self._chunks: dict[int, list[str]] = {}
        self._last_hb_s: float | None = None
        self._packets = 0
        self._rx_times: deque[float] = deque()  # receive times of the last ~2 s
        self._seq: dict[tuple[int, int], int] = {}
        self._lost = 0
        self._bad = 0
        self._type_counts: dict[str, int] = {}
        self._have_vfr = False
        self._have_global = False
        self._boot_ms: int | None = None  # the vehicle's latest time_boot_ms
        self._lost_link = False  # LINK LOST was noticed (view() with an old heartbeat)
        self._modes: dict[int, AvailableMode] = {}
        self._modes_total = 0
        self._trail: deque[tuple[float, float]] = deque(maxlen=4000)  # (lat, lon)
        self._quiet_acks: dict[int, int] = {}  # command -> waiting transactions
        self._held: list[LogLine] = []  # vehicle warnings held while a command waits
        self._meta: dict[str, Any] = {}  # parameter name -> ParamMeta (vehicle's metadata)
        self.version = 0  # bumps on every change, so the UI redraws only when needed

    # ----------------------------------------------------------------------------- writing
    def ingest(self, msg: Any, now_s: float) -> None:
        """Fold one pymavlink message received at ``now_s`` into the store."""
        mtype = msg.get_type()
        with self._lock:
            self.version += 1
            if mtype == "BAD_DATA":
                self._bad += 1
                return
            self._packets += 1
            self._type_counts[mtype] = self._type_counts.get(mtype, 0) + 1
            self._rx_times.append(now_s)
            while self._rx_times and self._rx_times[0] < now_s - 2.0:
                self._rx_times.popleft()
            self._count_loss(msg)
            sysid = msg.get_srcSystem()
            v = self._view
            if mtype == "HEARTBEAT":
                self._heartbeat(msg, now_s)
                return
            if v.system_id is not None and sysid != v.system_id:
                return  # another vehicle or a ground station on the same link
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and msg.get_srcComponent() == MAV_COMP_ID_AUTOPILOT1:
                self._boot_time(int(boot_ms), now_s)
            handler = _HANDLERS.get(mtype)
            if handler is not None:
                handler(self, msg, now_s)

    def log(self, severity: int, text: str, now_s: float, source: str = "gcs") -> None:
        """Add a line to the messages log (used for this program's own events too)."""
        with self._lock:
            self._log_seq += 1
            self._log.append(LogLine(self._log_seq, now_s, Severity(severity), text, source))
            self.version += 1

    def quiet_ack(self, command: int, on: bool, absorbed: tuple[str, ...] = ()) -> None:
        """A transaction waits for (and reports) COMMAND_ACKs of ``command``: the log shows its
        one line instead of an 'ack' line and the vehicle's explaining STATUSTEXT beside it.

        While any transaction waits, the vehicle's warnings are held back; when the last one
        ends they are logged, except the texts it ``absorbed`` into its own line."""
        with self._lock:
            n = self._quiet_acks.get(command, 0) + (1 if on else -1)
            if n > 0:
                self._quiet_acks[command] = n
            else:
                self._quiet_acks.pop(command, None)
            if not self._quiet_acks and self._held:
                for line in self._held:
                    if line.text not in absorbed:
                        self._log_seq += 1
                        self._log.append(replace(line, seq=self._log_seq))
                self._held.clear()
                self.version += 1

    def _boot_time(self, boot_ms: int, now_s: float) -> None:
        last = self._boot_ms
        if last is None or boot_ms > last:
            self._boot_ms = boot_ms  # streams stamp slightly different times: keep the latest
        elif boot_ms < last - REBOOT_BACKSTEP_MS:
            self._boot_ms = boot_ms
            self._rebooted(now_s, f"{last / 1000:.0f} s -> {boot_ms / 1000:.0f} s since boot")

    def _rebooted(self, now_s: float, why: str) -> None:
        """Forget everything that belonged to the vehicle before it restarted."""
        v = self._view
        self._params.clear()
        self._param_indices.clear()
        self._meta = {}
        self._reached.clear()
        self._modes.clear()
        self._modes_total = 0
        self._trail.clear()
        self._internals_first.clear()
        self._seq.clear()
        self._update(
            boot_epoch=v.boot_epoch + 1,
            param_count=None,
            params_received=0,
            mission_seq=None,
            mission_total=None,
            home_lat_deg=None,
            home_lon_deg=None,
            home_alt_m=None,
            landed_state=None,
            available_modes=(),
            armed_since_s=None,
            flight_time_s=0.0,
        )
        self._log_seq += 1
        self._log.append(
            LogLine(
                self._log_seq,
                now_s,
                Severity.WARNING,
                f"VEHICLE REBOOTED ({why}): parameters, mission and offboard state refreshed",
                "gcs",
            )
        )

    def set_mission_progress_reset(self) -> None:
        """Forget reached items (after an upload, clear or new download)."""
        with self._lock:
            self._reached.clear()
            self.version += 1

    def _count_loss(self, msg: Any) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = self._seq.get(key)
        if last is not None:
            gap = (seq - last - 1) % 256
            if gap < 128:  # a larger jump is a restart or reordering, not loss
                self._lost += gap
        self._seq[key] = seq

    def _heartbeat(self, msg: Any, now_s: float) -> None:
        if msg.get_srcComponent() != MAV_COMP_ID_AUTOPILOT1 or msg.type == MAV_TYPE_GCS:
            return  # QGC's rule: only the autopilot component defines the vehicle
        v = self._view
        if v.system_id is not None and msg.get_srcSystem() != v.system_id:
            return
        armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        if armed:
            self._prearm.clear()
        lost = self._last_hb_s is not None and now_s - self._last_hb_s >= self.link_timeout_s
        if lost or self._lost_link:
            self._lost_link = False
            v = replace(v, link_epoch=v.link_epoch + 1)
        since = v.armed_since_s
        if armed and not v.armed:
            since = now_s
        elif not armed and v.armed and since is not None:
            v = replace(v, flight_time_s=now_s - since)
            since = None
        self._last_hb_s = now_s
        self._view = replace(
            v,
            armed_since_s=since,
            system_id=msg.get_srcSystem(),
            component_id=msg.get_srcComponent(),
            autopilot=msg.autopilot,
            mav_type=msg.type,
            base_mode=msg.base_mode,
            custom_mode=msg.custom_mode,
            armed=armed,
            mode=decode_mode(msg.autopilot, msg.type, msg.base_mode, msg.custom_mode),
            system_status=msg.system_status,
            ever_connected=True,
        )

    def _update(self, **kw: Any) -> None:
        self._view = replace(self._view, **kw)

    def _series_add(self, name: str, t_s: float, value: float | None) -> None:
        if value is None:
            return
        s = self._series.get(name)
        if s is None:
            s = self._series[name] = RingSeries(self._cap)
        s.append(t_s, value)

    def _statustext(self, msg: Any, now_s: float) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        text = text.rstrip("\x00")
        chunk_id = getattr(msg, "id", 0) or 0
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(text) >= 50 and len(parts) < 8:  # a full chunk: more follow
                return
            text = "".join(self._chunks.pop(chunk_id))
        low = text.lower()
        if any(w in low for w in PREARM_WORDS):
            self._prearm.append((now_s, text))
        self._log_seq += 1
        sev = Severity(max(0, min(7, int(msg.severity))))
        line = LogLine(self._log_seq, now_s, sev, text, "vehicle")
        if self._quiet_acks and sev <= Severity.WARNING:
            self._held.append(line)  # may be the reason of a refusal: see quiet_ack
            return
        self._log.append(line)

    def _command_ack(self, msg: Any, now_s: float) -> None:
        if msg.command in self._quiet_acks:
            return  # the transaction that sent it reports the outcome
        if msg.command == REQUEST_MESSAGE and msg.result == MavResult.ACCEPTED:
            return  # the message it asked for is the answer; nothing to tell the pilot
        result = result_name(msg.result)
        if msg.result in (MavResult.ACCEPTED, MavResult.IN_PROGRESS):
            sev = Severity.INFO
        elif msg.result == MavResult.TEMPORARILY_REJECTED:
            sev = Severity.WARNING
        else:
            sev = Severity.ERROR
        self._log_seq += 1
        line = f"{command_name(msg.command)}: {result}"
        self._log.append(LogLine(self._log_seq, now_s, sev, line, "ack"))

    def _param_value(self, msg: Any, now_s: float) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        self._params[name] = ParamEntry(
            name, float(msg.param_value), msg.param_type, msg.param_index
        )
        if 0 <= msg.param_index < 65535:
            self._param_indices.add(msg.param_index)
        self._update(param_count=msg.param_count, params_received=len(self._param_indices))

    def _named_value(self, msg: Any, now_s: float) -> None:
        name = msg.name if isinstance(msg.name, str) else msg.name.decode()
        self._internal(name.rstrip("\x00"), now_s, _f(msg.value))

    def _debug_vect(self, msg: Any, now_s: float) -> None:
        name = msg.name if isinstance(msg.name, str) else msg.name.decode()
        name = name.rstrip("\x00")
        for axis in ("x", "y", "z"):
            self._internal(f"{name}.{axis}", now_s, _f(getattr(msg, axis)))

    def _internal(self, name: str, now_s: float, value: float | None) -> None:
        if value is None or not name:
            return
        s = self._internals.get(name)
        if s is None:
            s = self._internals[name] = RingSeries(self._cap)
        s.append(now_s, value)
        self._internals_latest[name] = value
        self._internals_first.setdefault(name, value)

    # ----------------------------------------------------------------------------- reading
    @property
    def epochs(self) -> tuple[int, int]:
        """(boot_epoch, link_epoch): they bump on a vehicle restart and on a link's return."""
        v = self._view
        return v.boot_epoch, v.link_epoch

    @property
    def system_id(self) -> int | None:
        """The vehicle's system id once its autopilot heartbeat arrived."""
        return self._view.system_id

    def view(self, now_s: float) -> VehicleView:
        """A consistent copy of the state for drawing at ``now_s``."""
        with self._lock:
            age = None if self._last_hb_s is None else max(0.0, now_s - self._last_hb_s)
            connected = age is not None and age < self.link_timeout_s
            if age is not None and not connected:
                self._lost_link = True
            reasons = tuple(t for ts, t in self._prearm if now_s - ts < 30.0)
            v = self._view
            flight = v.flight_time_s
            if v.armed and v.armed_since_s is not None:
                flight = max(0.0, now_s - v.armed_since_s)
            return replace(
                v,
                flight_time_s=flight,
                now_s=now_s,
                heartbeat_age_s=age,
                connected=connected,
                packet_rate_hz=self._rate(now_s),
                packets=self._packets,
                lost=self._lost,
                bad_data=self._bad,
                prearm_reasons=reasons,
                mission_reached=tuple(sorted(self._reached)),
                internals=dict(self._internals_latest),
            )

    def _rate(self, now_s: float) -> float:
        """Messages per second received in the last second before ``now_s``."""
        n = 0
        for t in reversed(self._rx_times):
            if t <= now_s - 1.0:
                break
            if t <= now_s:
                n += 1
        return float(n)

    def window(self, names: list[str], t0_s: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Plot samples since ``t0_s`` for each known series name (vehicle or internals)."""
        with self._lock:
            out = {}
            for n in names:
                s = self._series.get(n) or self._internals.get(n)
                if s is not None:
                    out[n] = s.window(t0_s)
            return out

    def type_counts(self) -> dict[str, int]:
        """Messages received so far, by message type (valid frames only)."""
        with self._lock:
            return dict(self._type_counts)

    def internals_first(self) -> dict[str, float]:
        """The first value received of every internals series (the adaptation's start)."""
        with self._lock:
            return dict(self._internals_first)

    def internal_names(self) -> list[str]:
        with self._lock:
            return sorted(self._internals)

    def messages_after(self, seq: int) -> list[LogLine]:
        """Log lines newer than ``seq`` (pass the last seq you drew; 0 for all)."""
        with self._lock:
            return [line for line in self._log if line.seq > seq]

    def params(self) -> dict[str, ParamEntry]:
        with self._lock:
            return dict(self._params)

    def param(self, name: str) -> ParamEntry | None:
        with self._lock:
            return self._params.get(name)

    def missing_param_indices(self) -> list[int]:
        with self._lock:
            count = self._view.param_count
            if not count:
                return []
            return [i for i in range(count) if i not in self._param_indices]

    def set_param_meta(self, meta: dict[str, Any]) -> None:
        """Parameter metadata (gcs_tui.param_meta.ParamMeta by name) the vehicle published."""
        with self._lock:
            self._meta = dict(meta)
            self.version += 1

    def param_meta(self) -> dict[str, Any]:
        with self._lock:
            return self._meta

    def trail(self) -> list[tuple[float, float]]:
        """The vehicle's track so far, (lat, lon) degrees, oldest first."""
        with self._lock:
            return list(self._trail)

    def clear_params(self) -> None:
        with self._lock:
            self._params.clear()
            self._param_indices.clear()
            self._update(param_count=None, params_received=0)
            self.version += 1


def _deg(rad: Any) -> float | None:
    v = _f(rad)
    return None if v is None else math.degrees(v)


def _attitude(store: TelemetryStore, msg: Any, now_s: float) -> None:
    r, p, y = _deg(msg.roll), _deg(msg.pitch), _deg(msg.yaw)
    if r is None or p is None or y is None:
        return  # a NaN attitude is a broken sample, not a new state
    store._update(
        roll_deg=r,
        pitch_deg=p,
        yaw_deg=y,
        rollspeed_dps=_deg(msg.rollspeed),
        pitchspeed_dps=_deg(msg.pitchspeed),
        yawspeed_dps=_deg(msg.yawspeed),
    )
    store._series_add("roll", now_s, r)
    store._series_add("pitch", now_s, p)
    store._series_add("yaw", now_s, y)


def _attitude_target(store: TelemetryStore, msg: Any, now_s: float) -> None:
    q = [float(c) for c in msg.q]
    if not all(math.isfinite(c) for c in q) or abs(sum(c * c for c in q) - 1.0) > 0.1:
        return  # type_mask may mark the attitude as ignored (zeros or NaN)
    r, p, y = quaternion_to_euler_deg(*q)
    store._update(roll_sp_deg=r, pitch_sp_deg=p, yaw_sp_deg=y, thrust_sp=_f(msg.thrust))
    store._series_add("roll_sp", now_s, r)
    store._series_add("pitch_sp", now_s, p)
    store._series_add("yaw_sp", now_s, y)


def _global_position(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._have_global = True
    alt = msg.relative_alt / 1000.0
    lat, lon = msg.lat / 1e7, msg.lon / 1e7
    if msg.lat or msg.lon:
        trail = store._trail
        if not trail or _dist_m(trail[-1], (lat, lon)) >= TRAIL_MIN_STEP_M:
            trail.append((lat, lon))
    store._update(
        lat_deg=lat,
        lon_deg=lon,
        alt_amsl_m=msg.alt / 1000.0,
        alt_m=alt,
        climb_m_s=-msg.vz / 100.0,
        heading_deg=None if msg.hdg == 65535 else msg.hdg / 100.0,
    )
    store._series_add("alt", now_s, alt)


def _vfr_hud(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._have_vfr = True
    store._update(groundspeed_m_s=_f(msg.groundspeed), climb_m_s=_f(msg.climb))


def _local_position(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._update(north_m=_f(msg.x), east_m=_f(msg.y))
    vx, vy = _f(msg.vx), _f(msg.vy)
    if not store._have_vfr and vx is not None and vy is not None:
        store._update(groundspeed_m_s=math.hypot(vx, vy))
    z, vz = _f(msg.z), _f(msg.vz)
    if not store._have_global and z is not None:  # without GPS: the local altitude
        store._update(alt_m=-z, climb_m_s=None if vz is None else -vz)
        store._series_add("alt", now_s, -z)


def _sys_status(store: TelemetryStore, msg: Any, now_s: float) -> None:
    present = bool(msg.onboard_control_sensors_present & MAV_SYS_STATUS_PREARM_CHECK)
    healthy = bool(msg.onboard_control_sensors_health & MAV_SYS_STATUS_PREARM_CHECK)
    store._update(
        battery_v=None if msg.voltage_battery in (0, 65535) else msg.voltage_battery / 1000.0,
        battery_a=None if msg.current_battery < 0 else msg.current_battery / 100.0,
        battery_pct=None if msg.battery_remaining < 0 else float(msg.battery_remaining),
        prearm_ok=healthy if present else None,
    )


def _battery_status(store: TelemetryStore, msg: Any, now_s: float) -> None:
    v = store._view
    if v.battery_v is None and msg.voltages and msg.voltages[0] not in (0, 65535):
        store._update(battery_v=msg.voltages[0] / 1000.0)
    if v.battery_pct is None and msg.battery_remaining >= 0:
        store._update(battery_pct=float(msg.battery_remaining))


def _gps_raw(store: TelemetryStore, msg: Any, now_s: float) -> None:
    sats = None if msg.satellites_visible == 255 else msg.satellites_visible
    store._update(gps_fix=msg.fix_type, gps_sats=sats)


def _ext_sys_state(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._update(landed_state=msg.landed_state)


def _home(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._update(
        home_lat_deg=msg.latitude / 1e7,
        home_lon_deg=msg.longitude / 1e7,
        home_alt_m=msg.altitude / 1000.0,
    )


def _mission_current(store: TelemetryStore, msg: Any, now_s: float) -> None:
    total = getattr(msg, "total", 0)
    store._update(mission_seq=msg.seq, mission_total=None if total in (0, 65535) else total)


def _mission_reached(store: TelemetryStore, msg: Any, now_s: float) -> None:
    store._reached.add(int(msg.seq))


def _available_modes(store: TelemetryStore, msg: Any, now_s: float) -> None:
    name = (
        msg.mode_name
        if isinstance(msg.mode_name, str)
        else msg.mode_name.decode("ascii", "replace")
    )
    mode = AvailableMode(int(msg.mode_index), name.rstrip("\x00"), int(msg.standard_mode),
                         int(msg.custom_mode), int(msg.properties))  # fmt: skip
    if not 1 <= mode.index <= msg.number_modes:
        return
    if store._modes_total != msg.number_modes:
        store._modes.clear()
        store._modes_total = int(msg.number_modes)
    store._modes[mode.index] = mode
    if len(store._modes) == store._modes_total:
        store._update(available_modes=tuple(store._modes[i] for i in sorted(store._modes)))


def _dist_m(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Metres between two (lat, lon) points (equirectangular: exact enough below 10 km)."""
    k = 111_319.49
    dn = (b[0] - a[0]) * k
    de = (b[1] - a[1]) * k * math.cos(math.radians(a[0]))
    return math.hypot(dn, de)


_HANDLERS = {
    "ATTITUDE": _attitude,
    "ATTITUDE_TARGET": _attitude_target,
    "GLOBAL_POSITION_INT": _global_position,
    "VFR_HUD": _vfr_hud,
    "LOCAL_POSITION_NED": _local_position,
    "SYS_STATUS": _sys_status,
    "BATTERY_STATUS": _battery_status,
    "GPS_RAW_INT": _gps_raw,
    "EXTENDED_SYS_STATE": _ext_sys_state,
    "HOME_POSITION": _home,
    "MISSION_CURRENT": _mission_current,
    "MISSION_ITEM_REACHED": _mission_reached,
    "AVAILABLE_MODES": _available_modes,
    "STATUSTEXT": TelemetryStore._statustext,
    "COMMAND_ACK": TelemetryStore._command_ack,
    "PARAM_VALUE": TelemetryStore._param_value,
    "NAMED_VALUE_FLOAT": TelemetryStore._named_value,
    "NAMED_VALUE_INT": TelemetryStore._named_value,
    "DEBUG_VECT": TelemetryStore._debug_vect,
}
