"""Deterministic MAVLink traffic for the TUI tests: a tri-rotor stepping roll by 5 degrees.

The messages are packed to MAVLink 2 bytes by a vehicle-side encoder (system 1, component 1)
and parsed back by a separate parser, exactly as the link would receive them, so the store
sees real headers, sequence numbers and CRCs.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

PX4_POSCTL = 3 << 16
PX4_OFFBOARD = 6 << 16


class Radio:
    """Packs messages as a vehicle would and parses them as a ground station would."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.tx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True

    def wire(self, msg) -> bytes:
        buf = msg.pack(self.tx)
        self.tx.seq = (self.tx.seq + 1) % 256  # as MAVLink.send does after packing
        return buf

    def roundtrip(self, msg) -> list:
        return self.rx.parse_buffer(self.wire(msg)) or []


def heartbeat(custom_mode: int = PX4_POSCTL, armed: bool = True):
    base = 1 | (128 if armed else 0)
    return mavlink2.MAVLink_heartbeat_message(15, 12, base, custom_mode, 4, 3)


def quat(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def fhybrid_vectors(t: float, err_deg: dict[str, float]) -> list[tuple[float, object]]:
    """trirotor-sitl's DEBUG_VECT convention per channel: G (G_R, G_S, G_T), E (e_mit,
    e_track, y_m), S (s0, s1, s2), RT (r0, r1, t0); the gains rise with the error as the
    fuzzy supervisor's surface does around (0, 0)."""
    us = int(t * 1e6)
    out = []
    for ch, e in err_deg.items():
        a = min(abs(e), 5.0) / 5.0
        vecs = {
            "G": (0.667 + 0.2 * a, 0.5 + 0.3 * a, 0.5 - 0.2 * a),
            "E": (0.01 * e, math.radians(e), 0.0),
            "S": (4.355 + 0.1 * a, -7.46 - 0.1 * a, 3.133),
            "RT": (-1.319, 0.448, 0.071 + 0.01 * a),
        }
        for kind, (x, y, z) in vecs.items():
            out.append(
                (t, mavlink2.MAVLink_debug_vect_message(f"{kind}.{ch}".encode(), us, x, y, z))
            )
    return out


def flight(duration_s: float = 20.0, att_hz: float = 50.0) -> list[tuple[float, object]]:
    """(time [s], message) pairs of a hover at 10 m with a 5 deg roll step at t = 5 s.

    The roll follows a first-order response (tau 0.15 s) to the setpoint, so plots show both
    curves; the F-Hybrid internals move with the tracking error.
    """
    out: list[tuple[float, object]] = []
    n = int(duration_s * att_hz)
    ms = lambda t: int(t * 1000)  # noqa: E731
    for k in range(n + 1):
        t = k / att_hz
        sp = math.radians(5.0) if t >= 5.0 else 0.0
        roll = sp * (1.0 - math.exp(-(t - 5.0) / 0.15)) if t >= 5.0 else 0.0
        pitch = math.radians(1.0) * math.sin(0.5 * t)
        yaw = math.radians(30.0)
        out.append((t, mavlink2.MAVLink_attitude_message(ms(t), roll, pitch, yaw, 0.0, 0.0, 0.0)))
        out.append(
            (
                t,
                mavlink2.MAVLink_attitude_target_message(
                    ms(t), 0x07, quat(sp, 0.0, yaw), 0.0, 0.0, 0.0, 0.52
                ),
            )
        )
        if k % 5 == 0:
            alt = 10.0 + 0.2 * math.sin(0.3 * t)
            out.append(
                (
                    t,
                    mavlink2.MAVLink_global_position_int_message(
                        ms(t),
                        473977420,
                        85455940,
                        int((488.0 + alt) * 1000),
                        int(alt * 1000),
                        10,
                        -5,
                        int(-6.0 * math.cos(0.3 * t)),
                        3000,
                    ),
                )
            )
            out.append((t, mavlink2.MAVLink_vfr_hud_message(0.0, 0.11, 30, 52, 488 + alt, 0.06)))
            e = math.degrees(sp - roll)  # roll tracking error [deg]
            out += fhybrid_vectors(t, {"phi": e, "the": -math.degrees(pitch), "psi": 0.0, "h": 0.0})
            out.append((t, mavlink2.MAVLink_named_value_float_message(ms(t), b"cpu_load", 0.31)))
        if k % int(att_hz) == 0:
            out.append((t, heartbeat()))
            out.append(
                (
                    t,
                    mavlink2.MAVLink_sys_status_message(
                        0x10000000, 0x10000000, 0x10000000, 310, 11870, 820, 87, 0, 0, 0, 0, 0, 0
                    ),
                )
            )
            out.append(
                (
                    t,
                    mavlink2.MAVLink_gps_raw_int_message(
                        ms(t) * 1000, 3, 473977420, 85455940, 498000, 80, 120, 11, 3000, 12
                    ),
                )
            )
            out.append((t, mavlink2.MAVLink_extended_sys_state_message(0, 2)))
    out.append((1.0, mavlink2.MAVLink_statustext_message(6, b"Takeoff to 10.0 m")))
    out.append((5.0, mavlink2.MAVLink_statustext_message(5, b"Offboard: roll step 5 deg")))
    out.append((7.0, mavlink2.MAVLink_statustext_message(4, b"Battery below 90 %")))
    out.append(
        (9.0, mavlink2.MAVLink_statustext_message(3, b"F-Hybrid: adaptation clipped at 50 %"))
    )
    out.append((12.0, mavlink2.MAVLink_command_ack_message(176, 0)))
    out = [p for p in out if p[0] <= duration_s]
    out.sort(key=lambda p: p[0])
    return out


def feed(store, messages: list[tuple[float, object]], radio: Radio | None = None) -> None:
    """Pack, parse and ingest every message at its time (as the reader thread would)."""
    radio = radio or Radio()
    for t, msg in messages:
        for parsed in radio.roundtrip(msg):
            store.ingest(parsed, t)
