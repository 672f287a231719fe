"""Offboard attitude setpoints: SET_ATTITUDE_TARGET streamed at 20 Hz from a thread."""

from __future__ import annotations

import math
import threading
import time
from typing import TYPE_CHECKING

from gcs_tui.errors import NoVehicleError, TransactionError

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

OFFBOARD_RATE_HZ = 20.0  # as MAVSDK's offboard plugin streams


def euler_deg_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """Scalar-first quaternion (w, x, y, z) from Euler ZYX angles in degrees (FRD/NED)."""
    r, p, y = (math.radians(a) / 2.0 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


class OffboardStreamer:
    """Streams SET_ATTITUDE_TARGET at 20 Hz from its own thread while running.

    It stops by itself the moment the link is lost (no heartbeat within the timeout), so a
    vehicle never keeps receiving stale setpoints from a ground station it cannot hear.
    """

    def __init__(self, client: Transport, rate_hz: float = OFFBOARD_RATE_HZ) -> None:
        self.client = client
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._target = (0.0, 0.0, 0.0, 0.5)  # roll, pitch, yaw [deg], thrust 0..1
        self.has_target = False  # set_target since the vehicle (re)appeared
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.sent = 0
        self.stop_reason = ""

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def set_target(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        vals = (roll, pitch, yaw, thrust)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("attitude setpoint must be finite numbers")
        if not (abs(roll) <= 45 and abs(pitch) <= 45 and 0.0 <= thrust <= 1.0):
            raise ValueError("roll/pitch within +-45 deg, thrust within 0..1")
        with self._lock:
            self._target = (roll, pitch, ((yaw + 180.0) % 360.0) - 180.0, thrust)
            self.has_target = True

    def forget_target(self, reason: str) -> None:
        """Stop and drop the target: it belonged to a vehicle state that is gone (a restart,
        a lost link). The next start needs a new one, taken from the vehicle as it is now."""
        if self.running:
            self.stop(reason)
        with self._lock:
            self._target = (0.0, 0.0, 0.0, 0.5)
            self.has_target = False

    def target(self) -> tuple[float, float, float, float]:
        with self._lock:
            return self._target

    def start(self) -> None:
        if self.running:
            return
        self.client.target()  # NoVehicleError now rather than a silent thread
        if not self.has_target:
            raise TransactionError("no offboard setpoint yet: set one from the vehicle's attitude")
        self._stop.clear()
        self.stop_reason = ""
        self.sent = 0  # setpoints of this stream (the OFFBOARD request waits for ten)
        self._thread = threading.Thread(target=self._run, name="offboard-20hz", daemon=True)
        self._thread.start()

    def stop(self, reason: str = "stopped") -> None:
        self._stop.set()
        t = self._thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout=1.0)
        self._thread = None
        if not self.stop_reason:
            self.stop_reason = reason

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                self.client.send_attitude_target(*self.target())
            except NoVehicleError as exc:
                self.stop_reason = str(exc)
                return
            except OSError as exc:
                self.stop_reason = f"send failed: {exc}"
                return
            self.sent += 1
            next_t += self.period_s
            self._stop.wait(max(0.0, next_t - time.monotonic()))
