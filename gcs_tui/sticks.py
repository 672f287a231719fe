"""Virtual sticks: MANUAL_CONTROL streamed at 25 Hz from the keyboard.

A terminal reports key presses (and auto-repeats) but never key releases, so the roll, pitch and
yaw sticks are *spring-loaded*: a press deflects the stick and it springs back to centre when no
repeat of that key came for :data:`SPRING_S`. Throttle stays where it is put (PX4 convention:
z 0..1000, 500 = hold altitude in ALTCTL/POSCTL). Streaming stops the moment the ground station
loses focus, the pilot leaves the sticks screen, or the link is lost; then the vehicle's own
manual-control loss timeout (COM_MANCTL_LOSS) takes over.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcs_tui.errors import NoVehicleError

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

STICK_RATE_HZ = 25.0  # inside the 20-50 Hz QGC and MAVSDK use for joysticks
SPRING_S = 0.6  # a held key auto-repeats faster than this (first repeat ~0.5 s in most terminals)


@dataclass(frozen=True)
class Sticks:
    """Normalised sticks: roll, pitch (forward +), yaw in -1..1, throttle 0..1."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.5

    def wire(self) -> tuple[int, int, int, int]:
        """MANUAL_CONTROL x (pitch), y (roll), z (throttle 0..1000), r (yaw)."""
        c = lambda v: round(max(-1.0, min(1.0, v)) * 1000)  # noqa: E731
        return (
            c(self.pitch),
            c(self.roll),
            round(max(0.0, min(1.0, self.throttle)) * 1000),
            c(self.yaw),
        )


class StickStreamer:
    """Streams MANUAL_CONTROL from its own thread while running."""

    def __init__(self, client: Transport, rate_hz: float = STICK_RATE_HZ) -> None:
        self.client = client
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._axes = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}
        self._pressed_at = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}
        self._throttle = 0.5
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.sent = 0
        self.stop_reason = ""

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def deflect(self, axis: str, value: float) -> None:
        """Push ``axis`` ('roll', 'pitch', 'yaw') to ``value`` (-1..1) until it springs back."""
        if axis not in self._axes:
            raise ValueError(f"unknown stick axis {axis!r}")
        with self._lock:
            self._axes[axis] = max(-1.0, min(1.0, float(value)))
            self._pressed_at[axis] = time.monotonic()

    def set_throttle(self, value: float) -> None:
        with self._lock:
            self._throttle = max(0.0, min(1.0, float(value)))

    def centre(self) -> None:
        """Roll, pitch and yaw to centre, throttle to 0.5 (hold altitude)."""
        with self._lock:
            for k in self._axes:
                self._axes[k] = 0.0
            self._throttle = 0.5

    def sticks(self, now: float | None = None) -> Sticks:
        now = time.monotonic() if now is None else now
        with self._lock:
            for k in self._axes:
                if now - self._pressed_at[k] > SPRING_S:
                    self._axes[k] = 0.0
            return Sticks(
                self._axes["roll"], self._axes["pitch"], self._axes["yaw"], self._throttle
            )

    def start(self) -> None:
        if self.running:
            return
        self.client.target()  # NoVehicleError now rather than a silent thread
        self._stop.clear()
        self.stop_reason = ""
        self._thread = threading.Thread(target=self._run, name="sticks-25hz", daemon=True)
        self._thread.start()

    def stop(self, reason: str = "stopped") -> None:
        self._stop.set()
        t = self._thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout=1.0)
        self._thread = None
        if not self.stop_reason:
            self.stop_reason = reason
        self.centre()

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                sysid, _ = self.client.target()
                x, y, z, r = self.sticks().wire()
                self.client.send("manual_control_send", sysid, x, y, z, r, 0)
            except NoVehicleError as exc:
                self.stop_reason = str(exc)
                return
            except OSError as exc:
                self.stop_reason = f"send failed: {exc}"
                return
            self.sent += 1
            next_t += self.period_s
            self._stop.wait(max(0.0, next_t - time.monotonic()))
