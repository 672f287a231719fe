"""The MAVLink client: a reader thread feeding the store, and the transactions built on it.

One reader thread receives every message, folds it into the :class:`TelemetryStore`, writes it
to the ``--log`` tlog, and hands protocol replies (COMMAND_ACK, PARAM_VALUE, MISSION_*) to
whichever transaction waits for them. The transactions live in their own classes, one per
protocol, reached as attributes of the client:

- ``client.commands`` (:mod:`gcs_tui.command_client`): COMMAND_LONG/INT, typed refusals;
- ``client.params`` (:mod:`gcs_tui.param_client`): list download, PARAM_SET with its echo;
- ``client.mission`` (:mod:`gcs_tui.mission_client`): mission, geofence and rally plans;
- ``client.offboard`` (:mod:`gcs_tui.offboard`): SET_ATTITUDE_TARGET at 20 Hz;
- ``client.sticks`` (:mod:`gcs_tui.sticks`): MANUAL_CONTROL at 25 Hz.

Transactions block the calling thread, so the app runs them in Textual worker threads and the
event loop never waits on the network. Sends from any thread go through one lock (pymavlink's
sequence counter is not thread-safe). When the vehicle restarts or its link comes back, the
streams stop and forget their targets: an old setpoint is never sent to a new vehicle.
"""

from __future__ import annotations

import contextlib
import queue
import struct
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, BinaryIO

from gcs_tui import commands as cmd
from gcs_tui.command_client import CommandClient
from gcs_tui.connection import ConnectionSpec, open_link
from gcs_tui.errors import NoVehicleError, TransactionError
from gcs_tui.mav import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_INVALID,
    MAV_COMP_ID_AUTOPILOT1,
    MAV_STATE_ACTIVE,
    MAV_TYPE_GCS,
    mavlink2,
)
from gcs_tui.mission_client import MissionClient
from gcs_tui.offboard import OffboardStreamer, euler_deg_to_quaternion
from gcs_tui.param_client import ParamClient, ParamSetResult
from gcs_tui.sticks import StickStreamer
from gcs_tui.store import TelemetryStore

__all__ = [
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "MavClient",
    "NoVehicleError",
    "ParamSetResult",
    "TransactionError",
]
ATTITUDE_TARGET_IGNORE_RATES = 0x07  # ignore body roll/pitch/yaw rates: attitude + thrust
HOME_POSITION_ID = mavlink2.MAVLINK_MSG_ID_HOME_POSITION
AVAILABLE_MODES_ID = mavlink2.MAVLINK_MSG_ID_AVAILABLE_MODES
_TLOG_TS = struct.Struct(">Q")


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


class TlogWriter:
    """Every received frame as QGC and MAVProxy write ``.tlog``: 8-byte big-endian
    microseconds since the epoch, then the raw MAVLink frame."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path).expanduser()
        self._f: BinaryIO = self.path.open("ab")
        self._last_flush = time.monotonic()
        self.frames = 0

    def write(self, msg: Any) -> None:
        buf = msg.get_msgbuf()
        if not buf:
            return
        self._f.write(_TLOG_TS.pack(int(time.time() * 1e6)) + bytes(buf))
        self.frames += 1
        now = time.monotonic()
        if now - self._last_flush >= 1.0:
            self._f.flush()
            self._last_flush = now

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._f.close()


class MavClient:
    """A MAVLink ground-station link to one vehicle (the first autopilot that sends heartbeat)."""

    def __init__(
        self,
        spec: ConnectionSpec,
        store: TelemetryStore,
        clock: Callable[[], float] = time.monotonic,
        conn: Any = None,
        log_path: str | Path | None = None,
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
        self._streams_requested = False
        self._bad_types: set[str] = set()
        self._epochs = (0, 0)
        self.recorder = TlogWriter(log_path) if log_path is not None else None
        self.commands = CommandClient(self)
        self.params = ParamClient(self)
        self.mission = MissionClient(self)
        self.offboard = OffboardStreamer(self)
        self.sticks = StickStreamer(self)

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self.offboard.stop()
        self.sticks.stop()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.conn.close()
        if self.recorder is not None:
            self.recorder.close()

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
        if self.recorder is not None and msg.get_type() != "BAD_DATA":
            self.recorder.write(msg)
        self.store.ingest(msg, self.clock())
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            if not self._streams_requested:
                self._maybe_request_streams(msg)
            self._check_epochs()
        with self._waiters_lock:
            waiters = [w for w in self._waiters if mtype in w.types]
        if waiters and msg.get_srcSystem() == self.store.system_id:
            for w in waiters:
                w.q.put(msg)

    def _check_epochs(self) -> None:
        """A restarted vehicle, or one whose link came back, gets nothing from before."""
        epochs = self.store.epochs
        if epochs == self._epochs:
            return
        rebooted = epochs[0] != self._epochs[0]
        self._epochs = epochs
        why = "the vehicle rebooted" if rebooted else "the link was lost"
        self.offboard.forget_target(why)
        if self.sticks.running:
            self.sticks.stop(why)
        if rebooted:
            self._streams_requested = False  # ask again for home and the mode list

    def _report_bad_message(self, msg: Any, exc: Exception) -> None:
        """Log a message that could not be handled, once per message type."""
        mtype = getattr(msg, "get_type", lambda: "?")()
        if mtype not in self._bad_types:
            self._bad_types.add(mtype)
            self.store.log(
                4, f"ignored a {mtype} the ground station could not read: {exc}", self.clock()
            )

    def _maybe_request_streams(self, msg: Any) -> None:
        if msg.get_srcComponent() != MAV_COMP_ID_AUTOPILOT1 or msg.type == MAV_TYPE_GCS:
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
        # The vehicle's own mode list (standard-modes protocol); refused by vehicles without it.
        self.send_command_nowait(cmd.MAV_CMD_REQUEST_MESSAGE, (float(AVAILABLE_MODES_ID), 0.0),
                                 msg.get_srcSystem(), msg.get_srcComponent())  # fmt: skip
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

    def send_command_nowait(
        self, command: int, params: tuple[float, ...], sysid: int | None = None, compid: int = 1
    ) -> None:
        """One COMMAND_LONG without waiting (its COMMAND_ACK goes to the log)."""
        if sysid is None:
            sysid, compid = self.target()
        p = list(params) + [0.0] * (7 - len(params))
        self.send("command_long_send", sysid, compid, command, 0, *p)

    def waiter(self, *types: str) -> _Waiter:
        w = _Waiter(types)
        with self._waiters_lock:
            self._waiters.append(w)
        return w

    def drop(self, w: _Waiter) -> None:
        with self._waiters_lock:
            with contextlib.suppress(ValueError):
                self._waiters.remove(w)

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
