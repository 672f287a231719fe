"""SET_POSITION_TARGET_LOCAL_NED (84) and SET_POSITION_TARGET_GLOBAL_INT (86): offboard by
position, velocity, acceleration, yaw and yaw rate, as PX4 reads them.

Every combination of the type_mask's position / velocity / acceleration / yaw / yaw-rate
"ignore" bits is accepted (per axis; x and y go together), with these frames:

- LOCAL_NED (1): position from home (the local origin), velocity and acceleration NED;
- LOCAL_OFFSET_NED (7): position relative to the vehicle's position now, vectors NED;
- BODY_NED (8), BODY_OFFSET_NED (9), BODY_FRD (12): vectors rotated by the vehicle's heading
  (PX4 rotates by yaw only), positions relative to the vehicle's position now;
- GLOBAL_INT / GLOBAL (5 / 0: altitude AMSL) and GLOBAL_RELATIVE_ALT_INT / _ALT (6 / 3:
  altitude above home) for _GLOBAL_INT.

Yaw is a heading from north in every frame. Refused with a STATUSTEXT (at most once a second):
FORCE_SET, other frames (terrain frames: no terrain data here), NaN or infinite values that
are not ignored, x without y, a setpoint with nothing commanded, positions beyond 100 km,
speeds beyond 50 m/s, accelerations beyond 50 m/s^2, yaw rates beyond 20 rad/s.
"""

from __future__ import annotations

import math

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router
from autopilot.offboard_position import PositionTarget

X, Y, Z = 1, 2, 4
VX, VY, VZ = 8, 16, 32
AX, AY, AZ = 64, 128, 256
FORCE_SET = 512
YAW_IGNORE = 1024
YAW_RATE_IGNORE = 2048

LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED, BODY_FRD = 1, 7, 8, 9, 12
LOCAL_FRAMES = {
    LOCAL_NED: "LOCAL_NED",
    LOCAL_OFFSET_NED: "LOCAL_OFFSET_NED",
    BODY_NED: "BODY_NED",
    BODY_OFFSET_NED: "BODY_OFFSET_NED",
    BODY_FRD: "BODY_FRD",
}
GLOBAL_AMSL = {0, 5}
GLOBAL_RELATIVE = {3, 6}
MAX_POS_M = 1e5
MAX_VEL_M_S = 50.0
MAX_ACC_M_S2 = 50.0
MAX_YAW_RATE = 20.0
WARN_INTERVAL_S = 1.0


class PositionTargetService:
    """Router service: validated position targets go to ``vehicle.set_offboard_target``."""

    def __init__(self, router: Router, vehicle) -> None:
        self.router = router
        self.v = vehicle
        self.rejected = 0
        self.accepted = 0
        self._last_warn_s = -math.inf
        self._now_s = 0.0

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            name = "SET_POSITION_TARGET_LOCAL_NED"
            frame = int(msg.coordinate_frame)
            if frame not in LOCAL_FRAMES:
                self._refuse(peer, f"{name} ignored: frame {frame} not supported")
                return True
            pos = (msg.x, msg.y, msg.z)
        elif mid == M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
            name = "SET_POSITION_TARGET_GLOBAL_INT"
            frame = int(msg.coordinate_frame)
            if frame not in GLOBAL_AMSL | GLOBAL_RELATIVE:
                why = "no terrain data" if frame in (10, 11) else "not supported"
                self._refuse(peer, f"{name} ignored: frame {frame} {why}")
                return True
            pos = (msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt)
        else:
            return False
        try:
            t = self._resolve(name, frame, msg, pos)
        except ValueError as exc:
            self._refuse(peer, str(exc))
            return True
        self.accepted += 1
        self.v.set_offboard_target(t)
        return True

    def tick(self, now_s: float) -> None:
        self._now_s = now_s

    def _refuse(self, peer: Peer, text: str) -> None:
        self.rejected += 1
        if self._now_s - self._last_warn_s >= WARN_INTERVAL_S:
            self._last_warn_s = self._now_s
            self.router.statustext(M.MAV_SEVERITY_WARNING, text[:150], peer)

    def _resolve(self, name: str, frame: int, msg, pos) -> PositionTarget:
        mask = int(msg.type_mask)
        if mask & FORCE_SET:
            raise ValueError(f"{name} ignored: force setpoints (FORCE_SET) not supported")

        def given(bit: int, value: float, what: str, bound: float) -> float | None:
            if mask & bit:
                return None
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"{name} ignored: {what} is {v} (set its ignore bit)")
            if abs(v) > bound:
                raise ValueError(f"{name} ignored: {what} = {v:g} beyond {bound:g}")
            return v

        is_global = name.endswith("GLOBAL_INT")
        px = given(X, pos[0], "latitude" if is_global else "x", 90 if is_global else MAX_POS_M)
        py = given(Y, pos[1], "longitude" if is_global else "y", 180 if is_global else MAX_POS_M)
        pz = given(Z, pos[2], "altitude" if is_global else "z", MAX_POS_M)
        vx = given(VX, msg.vx, "vx", MAX_VEL_M_S)
        vy = given(VY, msg.vy, "vy", MAX_VEL_M_S)
        vz = given(VZ, msg.vz, "vz", MAX_VEL_M_S)
        ax = given(AX, msg.afx, "afx", MAX_ACC_M_S2)
        ay = given(AY, msg.afy, "afy", MAX_ACC_M_S2)
        az = given(AZ, msg.afz, "afz", MAX_ACC_M_S2)
        yaw = given(YAW_IGNORE, msg.yaw, "yaw", 4 * math.pi)
        yaw_rate = given(YAW_RATE_IGNORE, msg.yaw_rate, "yaw_rate", MAX_YAW_RATE)
        for a, b, what in ((px, py, "x and y"), (vx, vy, "vx and vy"), (ax, ay, "afx and afy")):
            if (a is None) != (b is None):
                raise ValueError(f"{name} ignored: give {what} together")
        if all(v is None for v in (px, pz, vx, vz, ax, az, yaw, yaw_rate)):
            raise ValueError(f"{name} ignored: type_mask {mask:#x} commands nothing")

        e = self.v.est
        here_n, here_e, here_d = (float(c) for c in e.position_ned_m)
        psi = float(e.euler_rad[2])
        body = frame in (BODY_NED, BODY_OFFSET_NED, BODY_FRD)
        offset = body or frame == LOCAL_OFFSET_NED

        def rot(a: float, b: float) -> tuple[float, float]:
            if not body:
                return a, b
            c, s = math.cos(psi), math.sin(psi)
            return c * a - s * b, s * a + c * b

        pos_ne = alt = None
        if is_global:
            home = self.v.home
            if px is not None:
                n, east, _ = home.geodetic_to_ned(px, py, home.alt_amsl_m)
                pos_ne = (n, east)
            if pz is not None:
                alt = pz - home.alt_amsl_m if frame in GLOBAL_AMSL else pz
        else:
            if px is not None:
                n, east = rot(px, py)
                pos_ne = (here_n + n, here_e + east) if offset else (n, east)
            if pz is not None:
                alt = -(here_d + pz) if offset else -pz
        vel = rot(vx, vy) if vx is not None else None
        acc = rot(ax, ay) if ax is not None else None
        what = [
            k
            for k, v in (
                ("position", pos_ne if pos_ne is not None else alt),
                ("velocity", vel if vel is not None else vz),
                ("acceleration", acc if acc is not None else az),
                ("yaw", yaw),
                ("yaw rate", yaw_rate),
            )
            if v is not None
        ]
        frame_name = LOCAL_FRAMES.get(frame, f"global frame {frame}")
        return PositionTarget(
            time_s=self.v.time_s,
            pos_ne_m=pos_ne,
            alt_m=alt,
            vel_ne_m_s=vel,
            climb_m_s=None if vz is None else -vz,
            acc_ne_m_s2=acc,
            acc_up_m_s2=None if az is None else -az,
            yaw_rad=None if yaw is None else math.remainder(yaw, 2.0 * math.pi),
            yaw_rate_rad_s=yaw_rate,
            source=f"{'+'.join(what)} in {frame_name}",
        )
