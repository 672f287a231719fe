"""The MAVLink client: a reader thread feeding the store, and blocking transactions.

One reader thread receives every message, folds it into the :class:`TelemetryStore` and hands
protocol replies (COMMAND_ACK, PARAM_VALUE, MISSION_*) to whichever transaction waits for them.
Transactions (commands with retries, parameter set, mission upload/download) block the calling
thread, so the app runs them in Textual worker threads and the event loop never waits on the
network. Sends from any thread go through one lock (pymavlink's sequence counter is not
thread-safe).
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from gcs_tui import commands as cmd
from gcs_tui.connection import ConnectionSpec, open_link
from gcs_tui.errors import NoVehicleError, TransactionError
from gcs_tui.missions import MissionItem
from gcs_tui.modes import encode_mode
from gcs_tui.offboard import OffboardStreamer, euler_deg_to_quaternion
from gcs_tui.params import same_value

__all__ = ["MavClient", "NoVehicleError", "ParamSetResult", "TransactionError"]
from gcs_tui.store import MAV_RESULT, TelemetryStore

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_STATE_ACTIVE = 4
MAV_MISSION_TYPE_MISSION = 0
MAV_MISSION_ACCEPTED = 0
MAV_PARAM_TYPE_REAL32 = 9
ATTITUDE_TARGET_IGNORE_RATES = 0x07  # ignore body roll/pitch/yaw rates: attitude + thrust
HOME_POSITION_ID = 242

MISSION_RESULTS = {
    0: "ACCEPTED",
    1: "ERROR",
    2: "UNSUPPORTED_FRAME",
    3: "UNSUPPORTED",
    4: "NO_SPACE",
    5: "INVALID",
    6: "INVALID_PARAM1",
    7: "INVALID_PARAM2",
    8: "INVALID_PARAM3",
    9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X",
    11: "INVALID_PARAM6_Y",
    12: "INVALID_PARAM7",
    13: "INVALID_SEQUENCE",
    14: "DENIED",
    15: "OPERATION_CANCELLED",
}


@dataclass(frozen=True)
class ParamSetResult:
    """Outcome of PARAM_SET: the value the vehicle echoed and whether it took ours."""

    name: str
    requested: float
    echoed: float
    accepted: bool


class _Waiter:
    """A queue of replies of some message types from the vehicle, for one transaction."""

    def __init__(self, types: Iterable[str]) -> None:
        self.types = frozenset(types)
        self.q: queue.Queue[Any] = queue.Queue()

    def get(self, timeout_s: float, pred: Callable[[Any], bool] | None = None) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                msg = self.q.get(timeout=left)
            except queue.Empty:
                return None
            if pred is None or pred(msg):
                return msg


class MavClient:
    """A MAVLink ground-station link to one vehicle (the first autopilot that sends heartbeat)."""

    def __init__(
        self,
        spec: ConnectionSpec,
        store: TelemetryStore,
        clock: Callable[[], float] = time.monotonic,
        conn: Any = None,
    ) -> None:
        self.spec = spec
        self.store = store
        self.clock = clock
        self.conn = conn if conn is not None else open_link(spec)
        self._send_lock = threading.Lock()
        self._waiters: list[_Waiter] = []
        self._waiters_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink-reader", daemon=True)
        self._txn_lock = threading.Lock()  # one transaction of each kind at a time is enough
        self._streams_requested = False
        self._bad_types: set[str] = set()
        self.offboard = OffboardStreamer(self)  # gcs_tui.offboard

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self.offboard.stop()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.conn.close()

    def _run(self) -> None:
        next_hb = 0.0
        error_logged = False
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                self._send_heartbeat()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception as exc:  # a serial device unplugged, a socket error
                if not error_logged:
                    self.store.log(3, f"link error: {exc}", self.clock())
                    error_logged = True
                self._stop.wait(0.5)
                continue
            error_logged = False
            drained = 0
            while msg is not None:
                try:
                    self._dispatch(msg)
                except Exception as exc:  # one odd message must not stop the link
                    self._report_bad_message(msg, exc)
                drained += 1
                if drained >= 500:
                    break  # back to the top now and then, so our heartbeat keeps its 1 Hz
                try:
                    msg = self.conn.recv_msg()  # drain what is already buffered, no select
                except Exception:
                    msg = None

    def _dispatch(self, msg: Any) -> None:
        self.store.ingest(msg, self.clock())
        mtype = msg.get_type()
        if mtype == "HEARTBEAT" and not self._streams_requested:
            self._maybe_request_streams(msg)
        with self._waiters_lock:
            waiters = [w for w in self._waiters if mtype in w.types]
        if waiters and msg.get_srcSystem() == self.store.system_id:
            for w in waiters:
                w.q.put(msg)

    def _report_bad_message(self, msg: Any, exc: Exception) -> None:
        """Log a message that could not be handled, once per message type."""
        mtype = getattr(msg, "get_type", lambda: "?")()
        if mtype not in self._bad_types:
            self._bad_types.add(mtype)
            self.store.log(
                4, f"ignored a {mtype} the ground station could not read: {exc}", self.clock()
            )

    def _maybe_request_streams(self, msg: Any) -> None:
        if msg.get_srcComponent() != 1 or msg.type == MAV_TYPE_GCS:
            return
        self._streams_requested = True
        self._send_heartbeat()  # udpin: the first moment we know where the vehicle is
        # Home is sent on request by PX4-style vehicles (MAVSDK asks the same way); takeoff
        # altitudes are relative to it. The COMMAND_ACK lands in the log like any other.
        self.send(
            "command_long_send",
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            cmd.MAV_CMD_REQUEST_MESSAGE,
            0,
            float(HOME_POSITION_ID),
            0,
            0,
            0,
            0,
            0,
            0,
        )
        if msg.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            # ArduPilot streams nothing to a new GCS until asked (SRx_ parameters).
            self.send("request_data_stream_send", msg.get_srcSystem(), 1, 0, 10, 1)

    # ----------------------------------------------------------------------------- sending
    def send(self, method: str, *args: Any) -> None:
        """Call ``conn.mav.<method>(*args)`` under the send lock."""
        with self._send_lock:
            getattr(self.conn.mav, method)(*args)

    def _send_heartbeat(self) -> None:
        with contextlib.suppress(OSError):
            self.send("heartbeat_send", MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)

    def target(self) -> tuple[int, int]:
        """(system, component) of the vehicle, or NoVehicleError."""
        v = self.store.view(self.clock())
        if v.system_id is None:
            raise NoVehicleError(f"no vehicle heartbeat on {self.spec} yet")
        if not v.connected:
            raise NoVehicleError("link lost: no heartbeat from the vehicle")
        return v.system_id, v.component_id or 1

    def _waiter(self, *types: str) -> _Waiter:
        w = _Waiter(types)
        with self._waiters_lock:
            self._waiters.append(w)
        return w

    def _drop(self, w: _Waiter) -> None:
        with self._waiters_lock:
            with contextlib.suppress(ValueError):
                self._waiters.remove(w)

    # ---------------------------------------------------------------------------- commands
    def command_long(
        self, command: int, params: tuple[float, ...], timeout_s: float = 1.0, retries: int = 3
    ) -> int:
        """Send COMMAND_LONG until its COMMAND_ACK; returns MAV_RESULT (0 = accepted).

        A retry sets ``confirmation`` so the vehicle can tell it from a new command.
        IN_PROGRESS acks extend the wait. Raises TransactionError when nothing answers.
        """
        sysid, compid = self.target()
        p = list(params) + [0.0] * (7 - len(params))
        w = self._waiter("COMMAND_ACK")
        try:
            for attempt in range(retries):
                self.send("command_long_send", sysid, compid, command, attempt, *p)
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    ack = w.get(left, lambda m: m.command == command)
                    if ack is None:
                        break
                    if ack.result == 5:  # IN_PROGRESS: keep waiting for the final answer
                        deadline = time.monotonic() + max(timeout_s, 3.0)
                        continue
                    return int(ack.result)
        finally:
            self._drop(w)
        raise TransactionError(f"{cmd.command_name(command)}: no COMMAND_ACK after {retries} tries")

    def _checked(self, command: int, params: tuple[float, ...]) -> None:
        result = self.command_long(command, params)
        if result != 0:
            raise TransactionError(
                f"{cmd.command_name(command)} refused: {MAV_RESULT.get(result, result)}"
            )

    def arm(self) -> None:
        self._checked(cmd.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0))

    def disarm(self, force: bool = False) -> None:
        self._checked(
            cmd.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, cmd.FORCE_DISARM_MAGIC if force else 0.0)
        )

    def set_mode(self, name: str) -> None:
        v = self.store.view(self.clock())
        if v.autopilot is None:
            raise NoVehicleError("no vehicle heartbeat yet")
        req = encode_mode(v.autopilot, v.mav_type or 0, name, v.armed)
        self._checked(
            cmd.MAV_CMD_DO_SET_MODE,
            (float(req.base_mode), float(req.custom_main), float(req.custom_sub)),
        )

    def takeoff(self, altitude_m: float) -> None:
        """NAV_TAKEOFF to ``altitude_m`` above home.

        PX4 reads param 7 as AMSL altitude, so it is home altitude + ``altitude_m``; ArduPilot
        reads it relative to home.
        """
        if not (math.isfinite(altitude_m) and 0.5 <= altitude_m <= 500.0):
            raise TransactionError("takeoff altitude must be 0.5-500 m above home")
        v = self.store.view(self.clock())
        nan = math.nan
        if v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            p7 = altitude_m  # ArduPilot: relative to home, in GUIDED
        else:
            home = self.home_altitude_m()
            if home is None:
                raise TransactionError("the vehicle reports no home altitude; cannot take off")
            p7 = home + altitude_m
        self._checked(cmd.MAV_CMD_NAV_TAKEOFF, (nan, 0.0, 0.0, nan, nan, nan, p7))

    def home_altitude_m(self, wait_s: float = 2.0) -> float | None:
        """Home altitude AMSL [m]: HOME_POSITION (asked for if missing), else the difference of
        GLOBAL_POSITION_INT's AMSL and relative altitudes."""
        v = self.store.view(self.clock())
        if v.home_alt_m is None:
            self.command_long(cmd.MAV_CMD_REQUEST_MESSAGE, (float(HOME_POSITION_ID),))
            deadline = time.monotonic() + wait_s
            while v.home_alt_m is None and time.monotonic() < deadline:
                time.sleep(0.05)
                v = self.store.view(self.clock())
        if v.home_alt_m is not None:
            return v.home_alt_m
        if v.alt_amsl_m is not None and v.alt_m is not None:
            return v.alt_amsl_m - v.alt_m
        return None

    def land(self) -> None:
        nan = math.nan
        self._checked(cmd.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan))

    def rtl(self) -> None:
        self._checked(cmd.MAV_CMD_NAV_RETURN_TO_LAUNCH, ())

    def hold(self) -> None:
        v = self.store.view(self.clock())
        self.set_mode("LOITER" if v.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else "AUTO.LOITER")

    def set_message_interval(self, msg_id: int, rate_hz: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: stream ``msg_id`` at ``rate_hz`` (0 < rate <= 1000)."""
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1000.0):
            raise TransactionError("message rate must lie in (0, 1000] Hz")
        self._checked(cmd.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / rate_hz))

    # -------------------------------------------------------------------------- parameters
    def request_params(self) -> None:
        """Ask for the whole list; PARAM_VALUEs fill the store as they arrive."""
        sysid, compid = self.target()
        self.store.clear_params()
        self.send("param_request_list_send", sysid, compid)

    def fetch_params(self, timeout_s: float = 20.0) -> int:
        """Download every parameter, re-asking missing indices after 1 s of silence."""
        sysid, compid = self.target()
        w = self._waiter("PARAM_VALUE")
        try:
            self.request_params()
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                got = w.get(1.0)
                if got is not None:
                    v = self.store.view(self.clock())
                    if v.param_count is not None and v.params_received >= v.param_count:
                        return v.param_count
                    continue
                missing = self.store.missing_param_indices()
                if self.store.view(self.clock()).param_count is None:
                    self.send("param_request_list_send", sysid, compid)
                    continue
                if not missing:
                    return self.store.view(self.clock()).param_count or 0
                for i in missing[:20]:
                    self.send("param_request_read_send", sysid, compid, b"", i)
        finally:
            self._drop(w)
        v = self.store.view(self.clock())
        raise TransactionError(
            f"parameters incomplete: {v.params_received} of {v.param_count or '?'} received"
        )

    def set_param(
        self, name: str, value: float, timeout_s: float = 1.0, retries: int = 3
    ) -> ParamSetResult:
        """PARAM_SET, then wait for the echoed PARAM_VALUE (the only acknowledgement)."""
        sysid, compid = self.target()
        entry = self.store.param(name)
        ptype = entry.type if entry is not None else MAV_PARAM_TYPE_REAL32
        w = self._waiter("PARAM_VALUE")
        try:
            for _ in range(retries):
                self.send("param_set_send", sysid, compid, name.encode(), float(value), ptype)
                echo = w.get(timeout_s, lambda m: _param_name(m) == name)
                if echo is not None:
                    got = float(echo.param_value)
                    return ParamSetResult(name, value, got, same_value(got, value))
        finally:
            self._drop(w)
        raise TransactionError(
            f"{name}: the vehicle did not echo PARAM_VALUE after {retries} tries"
        )

    # ----------------------------------------------------------------------------- mission
    def download_mission(self, timeout_s: float = 1.5, retries: int = 3) -> list[MissionItem]:
        """MISSION_REQUEST_LIST -> COUNT -> REQUEST_INT/ITEM_INT each -> ACK."""
        with self._txn_lock:
            sysid, compid = self.target()
            w = self._waiter("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK")
            try:
                count_msg = None
                for _ in range(retries):
                    self.send("mission_request_list_send", sysid, compid, MAV_MISSION_TYPE_MISSION)
                    count_msg = w.get(timeout_s, lambda m: m.get_type() == "MISSION_COUNT")
                    if count_msg is not None:
                        break
                if count_msg is None:
                    raise TransactionError("mission download: no MISSION_COUNT from the vehicle")
                items: list[MissionItem] = []
                for seq in range(count_msg.count):
                    item = None
                    for _ in range(retries):
                        self.send(
                            "mission_request_int_send", sysid, compid, seq, MAV_MISSION_TYPE_MISSION
                        )
                        item = w.get(
                            timeout_s,
                            lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s,
                        )
                        if item is not None:
                            break
                    if item is None:
                        raise TransactionError(f"mission download: item {seq} never arrived")
                    items.append(_item_from_msg(item))
                self.send(
                    "mission_ack_send",
                    sysid,
                    compid,
                    MAV_MISSION_ACCEPTED,
                    MAV_MISSION_TYPE_MISSION,
                )
                self.store.set_mission_progress_reset()
                return items
            finally:
                self._drop(w)

    def upload_mission(
        self, items: list[MissionItem], timeout_s: float = 2.0, retries: int = 3
    ) -> None:
        """MISSION_COUNT, answer each MISSION_REQUEST(_INT) with MISSION_ITEM_INT, wait the ACK."""
        if not items:
            raise TransactionError("nothing to upload: the mission is empty (use clear)")
        with self._txn_lock:
            sysid, compid = self.target()
            w = self._waiter("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
            try:
                sent_any = False
                tries = 0
                self.send("mission_count_send", sysid, compid, len(items), MAV_MISSION_TYPE_MISSION)
                while True:
                    msg = w.get(timeout_s)
                    if msg is None:
                        tries += 1
                        if tries >= retries:
                            raise TransactionError(
                                "mission upload: the vehicle stopped asking for items"
                                if sent_any
                                else "mission upload: no MISSION_REQUEST after MISSION_COUNT"
                            )
                        if not sent_any:
                            self.send(
                                "mission_count_send",
                                sysid,
                                compid,
                                len(items),
                                MAV_MISSION_TYPE_MISSION,
                            )
                        continue
                    if msg.get_type() == "MISSION_ACK":
                        if getattr(msg, "mission_type", 0) != MAV_MISSION_TYPE_MISSION:
                            continue
                        if msg.type != MAV_MISSION_ACCEPTED:
                            name = MISSION_RESULTS.get(msg.type, str(msg.type))
                            raise TransactionError(f"mission upload refused: {name}")
                        self.store.set_mission_progress_reset()
                        return
                    seq = msg.seq
                    if not 0 <= seq < len(items):
                        raise TransactionError(
                            f"mission upload: vehicle asked for item {seq} of {len(items)}"
                        )
                    tries = 0
                    sent_any = True
                    it = items[seq]
                    self.send(
                        "mission_item_int_send",
                        sysid,
                        compid,
                        seq,
                        it.frame,
                        it.command,
                        1 if seq == 0 else 0,
                        it.autocontinue,
                        it.param1,
                        it.param2,
                        it.param3,
                        it.param4,
                        it.x,
                        it.y,
                        it.z,
                        MAV_MISSION_TYPE_MISSION,
                    )
            finally:
                self._drop(w)

    def clear_mission(self, timeout_s: float = 1.5, retries: int = 3) -> None:
        with self._txn_lock:
            sysid, compid = self.target()
            w = self._waiter("MISSION_ACK")
            try:
                for _ in range(retries):
                    self.send("mission_clear_all_send", sysid, compid, MAV_MISSION_TYPE_MISSION)
                    ack = w.get(timeout_s)
                    if ack is not None:
                        if ack.type != MAV_MISSION_ACCEPTED:
                            raise TransactionError(
                                f"mission clear refused: {MISSION_RESULTS.get(ack.type, ack.type)}"
                            )
                        self.store.set_mission_progress_reset()
                        return
            finally:
                self._drop(w)
            raise TransactionError("mission clear: no MISSION_ACK from the vehicle")

    def set_mission_current(self, seq: int, timeout_s: float = 1.5, retries: int = 3) -> None:
        """MISSION_SET_CURRENT, confirmed by the vehicle's MISSION_CURRENT showing ``seq``."""
        if seq < 0:
            raise TransactionError("mission item numbers start at 0")
        sysid, compid = self.target()
        w = self._waiter("MISSION_CURRENT")
        try:
            for _ in range(retries):
                self.send("mission_set_current_send", sysid, compid, seq)
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    cur = w.get(left)
                    if cur is None:
                        break
                    if cur.seq == seq:
                        return
        finally:
            self._drop(w)
        raise TransactionError(f"the vehicle did not make item {seq} current")

    # ---------------------------------------------------------------------------- offboard
    def send_attitude_target(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """One SET_ATTITUDE_TARGET: attitude (degrees, Euler ZYX) and thrust 0..1."""
        sysid, compid = self.target()
        q = euler_deg_to_quaternion(roll, pitch, yaw)
        ms = int(self.clock() * 1000) & 0xFFFFFFFF
        self.send(
            "set_attitude_target_send",
            ms,
            sysid,
            compid,
            ATTITUDE_TARGET_IGNORE_RATES,
            q,
            0.0,
            0.0,
            0.0,
            float(thrust),
        )


def _param_name(msg: Any) -> str:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    return name.rstrip("\x00")


def _item_from_msg(m: Any) -> MissionItem:
    return MissionItem(
        m.seq,
        m.frame,
        m.command,
        m.param1,
        m.param2,
        m.param3,
        m.param4,
        m.x,
        m.y,
        m.z,
        m.current,
        m.autocontinue,
    )
