"""Setpoint inputs from the link: SET_ATTITUDE_TARGET (OFFBOARD), MANUAL_CONTROL, SET_MODE.

Every field is checked before it can reach the vehicle: a NaN, infinite or out-of-range value,
a quaternion that is not unit length or a throttle outside 0..1 is ignored and the user is told
with a STATUSTEXT (at most once a second, so a bad stream cannot flood the link). Nothing
invalid changes the vehicle's state.
"""

from __future__ import annotations

import math

from autopilot.mavlink.codec import M
from autopilot.mavlink.modes import mode_from_custom
from autopilot.mavlink.router import Peer, Router
from autopilot.vehicle import ManualInput, OffboardTarget, Vehicle

IGNORE_ROLL_RATE = 1
IGNORE_PITCH_RATE = 2
IGNORE_YAW_RATE = 4
IGNORE_THROTTLE = 64
IGNORE_ATTITUDE = 128
INT16_MAX = 0x7FFF
WARN_INTERVAL_S = 1.0


def quat_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


class OffboardService:
    """Router service for the setpoint streams."""

    def __init__(self, router: Router, vehicle: Vehicle) -> None:
        self.router = router
        self.v = vehicle
        self.rejected = 0
        self._last_warn_s = -math.inf
        self._now_s = 0.0

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
            self._attitude_target(msg, peer)
            return True
        if mid == M.MAVLINK_MSG_ID_MANUAL_CONTROL:
            self._manual(msg, peer)
            return True
        if mid == M.MAVLINK_MSG_ID_SET_MODE:
            self._set_mode(msg, peer)
            return True
        return False

    def tick(self, now_s: float) -> None:
        self._now_s = now_s

    def _refuse(self, peer: Peer, text: str) -> None:
        self.rejected += 1
        if self._now_s - self._last_warn_s >= WARN_INTERVAL_S:
            self._last_warn_s = self._now_s
            self.router.statustext(M.MAV_SEVERITY_WARNING, text, peer)

    def _attitude_target(self, msg: M.MAVLink_message, peer: Peer) -> None:
        mask = int(msg.type_mask)
        attitude_given = not mask & IGNORE_ATTITUDE
        euler = (0.0, 0.0, 0.0)
        if attitude_given:
            q = [float(c) for c in msg.q]
            if not all(math.isfinite(c) for c in q):
                self._refuse(peer, "SET_ATTITUDE_TARGET ignored: quaternion not finite")
                return
            n = math.sqrt(sum(c * c for c in q))
            if not 0.9 <= n <= 1.1:
                self._refuse(peer, f"SET_ATTITUDE_TARGET ignored: |q| = {n:.3g}, not unit")
                return
            euler = quat_to_euler(*(c / n for c in q))
        rates: list[float | None] = []
        for bit, val in (
            (IGNORE_ROLL_RATE, msg.body_roll_rate),
            (IGNORE_PITCH_RATE, msg.body_pitch_rate),
            (IGNORE_YAW_RATE, msg.body_yaw_rate),
        ):
            if mask & bit:
                rates.append(None)
                continue
            r = float(val)
            if not math.isfinite(r) or abs(r) > 20.0:
                self._refuse(peer, f"SET_ATTITUDE_TARGET ignored: body rate {r:g} rad/s invalid")
                return
            rates.append(r)
        if not attitude_given and all(r is None for r in rates):
            self._refuse(peer, "SET_ATTITUDE_TARGET ignored: neither attitude nor rates given")
            return
        thrust: float | None = None
        if not mask & IGNORE_THROTTLE:
            thrust = float(msg.thrust)
            if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
                self._refuse(peer, f"SET_ATTITUDE_TARGET ignored: thrust {thrust:g} not in 0..1")
                return
        self.v.set_offboard_target(
            OffboardTarget(
                euler, thrust, (rates[0], rates[1], rates[2]), attitude_given, self.v.time_s
            )
        )

    def _manual(self, msg: M.MAVLink_message, peer: Peer) -> None:
        if int(msg.target) not in (0, self.router.sysid):
            self.router.stats.mistargeted += 1
            return
        axes = []
        for name, lo in (("x", -1000), ("y", -1000), ("z", -1000), ("r", -1000)):
            raw = int(getattr(msg, name))
            if raw == INT16_MAX:  # axis not in use
                raw = 500 if name == "z" else 0
            if not lo <= raw <= 1000:
                self._refuse(peer, f"MANUAL_CONTROL ignored: {name} = {raw} outside -1000..1000")
                return
            axes.append(raw / 1000.0)
        pitch, roll, throttle, yaw = axes
        throttle = min(max(throttle, 0.0), 1.0)  # PX4 convention: z is 0..1000
        self.v.set_manual_input(ManualInput(roll, pitch, yaw, throttle, self.v.time_s))

    def _set_mode(self, msg: M.MAVLink_message, peer: Peer) -> None:
        if not int(msg.base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._refuse(peer, "SET_MODE ignored: only custom (PX4) modes are supported")
            return
        mode = mode_from_custom(int(msg.custom_mode))
        if mode is None:
            self._refuse(peer, f"SET_MODE ignored: unknown custom mode {int(msg.custom_mode)}")
            return
        res = self.v.set_mode(mode)
        if res.text:
            self.router.statustext(
                M.MAV_SEVERITY_WARNING if not res.ok else M.MAV_SEVERITY_INFO, res.text, peer
            )
