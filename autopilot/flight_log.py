"""Flight logs: every flight (arm -> disarm) writes one ULog file, as PX4's logger does with
SDLOG_MODE 0 ("from arming until disarm").

Files are ``DIR/YYYY-MM-DD/HH_MM_SS.ulg`` (PX4's layout; the name is the wall-clock time the
vehicle armed, UTC), DIR being ``--log DIR`` or, without it, ``log/`` next to the ``--params``
file, or ``$XDG_STATE_HOME/trirotor-sitl/log`` (``~/.local/state/...``). Record timestamps are
the vehicle's simulated time since boot in microseconds, so a flight flown at ``--speedup 10``
logs the same samples as one flown in real time.

Topics (PX4 names where PX4 has one; units SI, frames NED / body FRD):
``vehicle_attitude`` (q, scalar first), ``vehicle_angular_velocity`` (xyz rad/s),
``vehicle_attitude_setpoint`` (roll/pitch/yaw_body rad, yaw_sp_move_rate rad/s, q_d,
thrust_body normalised to the three rotors' maximum), ``vehicle_local_position_setpoint``
(z = -altitude target, NaN when thrust is direct), ``vehicle_local_position`` (estimate),
``vehicle_global_position``, ``vehicle_local_position_groundtruth`` (the simulator's truth),
``sensor_combined`` (gyro, specific force), ``battery_status``, ``actuator_outputs``
(output[0..2] rotor speed commands rad/s, output[3] tail servo command rad),
``vehicle_status`` (arming_state, nav_state as PX4 numbers them), ``fhybrid_status`` (every
value of ``FlightControl.internals()``: fuzzy gains, RST coefficients, MIT errors; the dots of
its names become '_'), and every parameter (PARAMETER messages; changes in flight are logged
as they happen). STATUSTEXTs are LOGGING messages.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autopilot.core import FlightMode
from autopilot.parameters import ParamStore
from autopilot.ulog import Topic, UlogWriter

LOG_PERIOD_S = 0.02  # fast topics at 50 Hz (the controller runs at 100 Hz or 400 Hz)
SLOW_EVERY = 10  # battery and status every 10th sample (5 Hz)
INTERNALS_EVERY = 5  # fhybrid_status at 10 Hz: FlightControl.internals() builds ~60 values

# PX4 vehicle_status.nav_state numbers
NAV_STATE = {
    FlightMode.MANUAL: 0,
    FlightMode.ALTCTL: 1,
    FlightMode.POSCTL: 2,
    FlightMode.AUTO_MISSION: 3,
    FlightMode.AUTO_LOITER: 4,
    FlightMode.AUTO_RTL: 5,
    FlightMode.ACRO: 10,
    FlightMode.OFFBOARD: 14,
    FlightMode.STABILIZED: 15,
    FlightMode.AUTO_TAKEOFF: 17,
    FlightMode.AUTO_LAND: 18,
    FlightMode.AUTO_READY: 4,
    FlightMode.ORBIT: 21,
}

_NAN = math.nan
_ZEROS12 = (0.0,) * 12


def default_log_dir(params_path: Path | None) -> Path:
    if params_path is not None:
        return Path(params_path).resolve().parent / "log"
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "trirotor-sitl" / "log"


class FlightLogger:
    """Opens a ULog at arming, samples the vehicle every :data:`LOG_PERIOD_S` of simulated
    time, closes it at disarm. ``vehicle`` is the runtime's vehicle (duck-typed: ``armed``,
    ``time_s``, ``est``, ``setpoint``, ``sensors``, ``battery``, ``fc``, ``mode``, ``home``,
    ``w_ref``, ``alpha_cmd``, ``thrust_cmd_n``, ``max_thrust_n``); ``ground_truth()`` the
    plant's true state for the groundtruth topic (the SITL bridge's, as PX4 SITL logs it; the
    flight controller itself never reads it); ``wall_epoch_s()`` the wall time (s since the
    epoch) used for file names; ``log(text)`` the console log."""

    def __init__(
        self,
        vehicle,
        store: ParamStore,
        directory: Path,
        ground_truth: Callable[[], Any],
        wall_epoch_s: Callable[[], float] = time.time,
        log: Callable[[str], None] = lambda text: None,
    ) -> None:
        self.v = vehicle
        self.ground_truth = ground_truth
        self.store = store
        self.directory = Path(directory)
        self.wall = wall_epoch_s
        self.console = log
        self.writer: UlogWriter | None = None
        self.finished: list[Path] = []
        self._n = 0
        self._t: dict[str, Topic] = {}
        self._internal_keys: list[str] = []
        self.sample_cost_s: list[float] = []  # wall cost of each sample (benchmarks read it)
        store.on_change("", self._param_changed)

    @property
    def current(self) -> Path | None:
        return self.writer.path if self.writer is not None else None

    # -- scheduler task ------------------------------------------------------------------------
    def tick(self, t_s: float) -> None:
        v = self.v
        if v.armed and self.writer is None and self.store.values["SDLOG_MODE"] >= 0:
            self._open()
        elif not v.armed and self.writer is not None:
            self.sample()
            self.close()
            return
        if self.writer is not None:
            self.sample()

    def statustext(self, severity: int, text: str) -> None:
        """Record a message to the user (the runtime's notify)."""
        if self.writer is not None:
            self.writer.log(severity, self._us(), text)

    # -- files ---------------------------------------------------------------------------------
    def _open(self) -> None:
        stamp = time.gmtime(self.wall())
        day = self.directory / time.strftime("%Y-%m-%d", stamp)
        try:
            day.mkdir(parents=True, exist_ok=True)
            base = time.strftime("%H_%M_%S", stamp)
            path = day / f"{base}.ulg"
            n = 1
            while path.exists():
                n += 1
                path = day / f"{base}_{n}.ulg"
            w = UlogWriter(path, self._us())
        except OSError as exc:
            self.console(f"warning: no flight log: {exc}")
            self.store.values["SDLOG_MODE"] = -1.0  # say it once, not at every arming
            return
        self.writer = w
        v = self.v
        w.add_info("sys_name", "trirotor-sitl")
        w.add_info("ver_hw", "SITL_TRIROTOR")
        w.add_info("sys_mcu", "python")
        w.add_info("sys_os_name", "trirotor-sitl")
        w.add_info("ver_sw", "0.1.0")
        w.add_info("time_ref_utc", 0)
        w.add_info("controller", str(getattr(v, "controller_name", "")))
        for name in self.store.names():
            w.add_parameter(name, self.store.values[name])
        t = self._t
        t["att"] = w.add_topic("vehicle_attitude", [("float[4]", "q")])
        t["rate"] = w.add_topic("vehicle_angular_velocity", [("float[3]", "xyz")])
        t["att_sp"] = w.add_topic(
            "vehicle_attitude_setpoint",
            [
                ("float", "roll_body"),
                ("float", "pitch_body"),
                ("float", "yaw_body"),
                ("float", "yaw_sp_move_rate"),
                ("float[4]", "q_d"),
                ("float[3]", "thrust_body"),
            ],
        )
        t["pos_sp"] = w.add_topic(
            "vehicle_local_position_setpoint",
            [("float", "x"), ("float", "y"), ("float", "z"), ("float", "thrust_n")],
        )
        lp = [
            ("float", "x"),
            ("float", "y"),
            ("float", "z"),
            ("float", "vx"),
            ("float", "vy"),
            ("float", "vz"),
            ("float", "heading"),
            ("bool", "xy_valid"),
            ("bool", "z_valid"),
        ]
        t["lpos"] = w.add_topic("vehicle_local_position", lp)
        t["gt"] = w.add_topic("vehicle_local_position_groundtruth", lp)
        t["gpos"] = w.add_topic(
            "vehicle_global_position", [("double", "lat"), ("double", "lon"), ("float", "alt")]
        )
        t["sens"] = w.add_topic(
            "sensor_combined",
            [
                ("float[3]", "gyro_rad"),
                ("float[3]", "accelerometer_m_s2"),
                ("float", "baro_alt_meter"),
            ],
        )
        t["bat"] = w.add_topic(
            "battery_status",
            [("float", "voltage_v"), ("float", "current_a"), ("float", "remaining")],
        )
        t["act"] = w.add_topic(
            "actuator_outputs", [("uint32_t", "noutputs"), ("float[16]", "output")]
        )
        t["status"] = w.add_topic(
            "vehicle_status",
            [("uint8_t", "arming_state"), ("uint8_t", "nav_state"), ("bool", "failsafe")],
        )
        keys = sorted(v.fc.internals()) if v.fc is not None else []
        self._internal_keys = keys
        if keys:
            t["fh"] = w.add_topic("fhybrid_status", [("float", k.replace(".", "_")) for k in keys])
        self._n = 0
        self.console(f"flight log {w.path}")

    def close(self) -> None:
        w = self.writer
        if w is None:
            return
        self.writer = None
        try:
            size = w.close()
        except OSError as exc:
            self.console(f"warning: flight log {w.path} incomplete: {exc}")
            return
        self.finished.append(w.path)
        self.console(f"flight log closed: {w.path} ({size} bytes)")

    # -- one sample ----------------------------------------------------------------------------
    def _us(self) -> int:
        return round(self.v.time_s * 1e6)

    def sample(self) -> None:
        t0 = time.perf_counter()
        v, w, t = self.v, self.writer, self._t
        us = self._us()
        e = v.est
        w.write(t["att"], us, *e.quaternion_wxyz)
        w.write(t["rate"], us, *e.omega_body_rad_s)
        sp = v.setpoint
        phi, theta, psi = sp.euler_rad
        qd = _quat(phi, theta, psi)
        thr = (v.thrust_cmd_n / v.max_thrust_n) if v.max_thrust_n > 0 else 0.0
        yr = _NAN if sp.yaw_rate_rad_s is None else sp.yaw_rate_rad_s
        w.write(t["att_sp"], us, phi, theta, psi, yr, *qd, 0.0, 0.0, -thr)
        z_sp = _NAN if sp.altitude_m is None else -sp.altitude_m
        thr_sp = _NAN if sp.thrust_n is None else sp.thrust_n
        w.write(t["pos_sp"], us, _NAN, _NAN, z_sp, thr_sp)
        p, vel = e.position_ned_m, e.velocity_ned_m_s
        w.write(t["lpos"], us, *p, *vel, e.euler_rad[2], bool(e.position_valid), True)
        truth = self.ground_truth()
        tp, tv = truth.position_ned_m, truth.velocity_ned_m_s
        w.write(t["gt"], us, *tp, *tv, truth.euler_rad[2], True, True)
        lat, lon, alt = v.home.ned_to_geodetic(*p)
        w.write(t["gpos"], us, lat, lon, alt)
        s = v.sensors
        w.write(t["sens"], us, *s.gyro_rad_s, *s.accel_m_s2, s.baro_alt_m)
        w.write(t["act"], us, 4, *v.w_ref, v.alpha_cmd, *_ZEROS12)
        if "fh" in t and self._n % INTERNALS_EVERY == 0 and v.fc is not None:
            d = v.fc.internals()
            g = d.get
            w.write(t["fh"], us, *[g(k, _NAN) for k in self._internal_keys])
        if self._n % SLOW_EVERY == 0:
            w.write(
                t["bat"],
                us,
                v.battery.voltage_v,
                v.battery.current_a,
                v.battery.remaining,
            )
            w.write(
                t["status"],
                us,
                2 if v.armed else 1,
                NAV_STATE.get(v.mode, 0),
                bool(v.failsafe),
            )
        self._n += 1
        self.sample_cost_s.append(time.perf_counter() - t0)
        if len(self.sample_cost_s) > 100_000:
            del self.sample_cost_s[:50_000]

    def _param_changed(self, name: str, value: float) -> None:
        if self.writer is not None:
            self.writer.add_parameter(name, value)


def _quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
