"""Failure injection the PX4 way: MAV_CMD_INJECT_FAILURE (p1 FAILURE_UNIT, p2 FAILURE_TYPE,
p3 instance, 0 = all), allowed only with SYS_FAILURE_EN = 1.

Faults are applied where the real ones happen, never by the flight controller reading the
truth: sensor faults between the simulator's sensor model and everything that reads it (the
estimator, the IMU and GPS telemetry), actuator faults in the plant (a motor's efficiency, the
tail servo). What the vehicle then does (estimator divergence, the motor failsafe, GPS loss)
is its own reaction to what it measures.

Supported (everything else is answered MAV_RESULT_UNSUPPORTED with the reason):

| unit | types |
|---|---|
| gyro, accel, mag, baro, GPS | ok, off, stuck, garbage, wrong, slow, intermittent |
| motor (instance 1-3, 0 = all) | ok, off (efficiency 0: the rotor produces no thrust) |
| servo (the tail tilt servo) | ok, stuck (holds the angle it had) |

Sensor types: ``off`` reads zero (GPS: no fix); ``stuck`` repeats the last good sample;
``garbage`` is seeded noise of the sensor's full scale; ``wrong`` is a constant error
(gyro +0.2 rad/s on x, accel +2 m/s^2 on x, mag rotated 90 deg about z, baro +20 m, GPS
+50 m north); ``slow`` updates at a tenth of the control rate; ``intermittent`` drops out
(as ``off``) half the time, in 0.5 s blocks. ``ok`` clears the unit's failure. The battery
has no sensor of its own here (its readings are the battery model's), so battery failures are
unsupported, as are delayed and every other unit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from autopilot.parameters import ParamStore

# MAVLink FAILURE_UNIT / FAILURE_TYPE (numeric here: no pymavlink outside autopilot/mavlink)
GYRO, ACCEL, MAG, BARO, GPS = 0, 1, 2, 3, 4
BATTERY, MOTOR, SERVO = 100, 101, 102
OK, OFF, STUCK, GARBAGE, WRONG, SLOW, DELAYED, INTERMITTENT = range(8)

UNIT_NAMES = {
    GYRO: "gyro",
    ACCEL: "accel",
    MAG: "mag",
    BARO: "baro",
    GPS: "gps",
    5: "optical flow",
    6: "vio",
    7: "distance sensor",
    8: "airspeed",
    BATTERY: "battery",
    MOTOR: "motor",
    SERVO: "servo",
    103: "avoidance",
    104: "rc signal",
    105: "mavlink signal",
}
TYPE_NAMES = ("ok", "off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
SENSORS = (GYRO, ACCEL, MAG, BARO, GPS)
SENSOR_TYPES = (OK, OFF, STUCK, GARBAGE, WRONG, SLOW, INTERMITTENT)
SLOW_DIVIDER = 10
INTERMITTENT_BLOCK = 50  # samples (0.5 s at 100 Hz)

# result codes (MAV_RESULT)
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


class FailureInjector:
    """Holds the active failures and applies them. ``sim`` is the ``simulator.Simulation``;
    :meth:`install` makes every reader of ``sim.sensors()`` see the faulty sensors."""

    def __init__(self, sim, store: ParamStore, seed: int = 0) -> None:
        self.sim = sim
        self.store = store
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 14]))
        self.active: dict[int, int] = {}  # unit -> failure type (sensors, servo)
        self.motors_off: set[int] = set()  # motor indices 0..2
        self._last: object | None = None  # last sample delivered (stuck / slow)
        self._held: dict[int, object] = {}
        self._n = 0
        self._read = sim.sensors

    def install(self) -> None:
        self.sim.sensors = self.read

    # -- commands ------------------------------------------------------------------------------
    def inject(self, unit: int, ftype: int, instance: int) -> tuple[int, str]:
        """MAV_CMD_INJECT_FAILURE: (MAV_RESULT, text for the user)."""
        uname = UNIT_NAMES.get(unit, f"unit {unit}")
        tname = TYPE_NAMES[ftype] if 0 <= ftype < len(TYPE_NAMES) else f"type {ftype}"
        if not self.store.values["SYS_FAILURE_EN"]:
            return DENIED, "failure injection disabled: set SYS_FAILURE_EN to 1"
        if not 0 <= ftype < len(TYPE_NAMES):
            return DENIED, f"failure injection: unknown failure type {ftype}"
        if unit in SENSORS:
            if instance not in (0, 1):
                return DENIED, f"failure injection: there is one {uname} (instance {instance})"
            if ftype not in SENSOR_TYPES:
                return UNSUPPORTED, f"failure injection: {uname} {tname} is not simulated"
            if ftype == OK:
                self.active.pop(unit, None)
                self._held.pop(unit, None)
            else:
                self.active[unit] = ftype
                self._held.pop(unit, None)
            return ACCEPTED, f"failure injected: {uname} {tname}"
        if unit == MOTOR:
            if not 0 <= instance <= 3:
                return DENIED, f"failure injection: motors are 1-3 (0 = all), not {instance}"
            if ftype not in (OK, OFF):
                return UNSUPPORTED, f"failure injection: motor {tname} is not simulated (off, ok)"
            which = range(3) if instance == 0 else (instance - 1,)
            for i in which:
                if ftype == OFF:
                    self.motors_off.add(i)
                    self.sim.set_motor_efficiency(i, 0.0)
                else:
                    self.motors_off.discard(i)
                    self.sim.set_motor_efficiency(i, self.store.values[f"SIM_MOT{i + 1}_EFF"])
            label = "all motors" if instance == 0 else f"motor {instance}"
            return ACCEPTED, f"failure injected: {label} {tname}"
        if unit == SERVO:
            if instance not in (0, 1):
                return DENIED, f"failure injection: there is one servo (instance {instance})"
            if ftype == STUCK:
                self.active[SERVO] = STUCK
                self.sim.set_servo_stuck(float(self.sim.truth().alpha_rad))
            elif ftype == OK:
                self.active.pop(SERVO, None)
                s = self.store.values
                self.sim.set_servo_stuck(
                    math.radians(s["SIM_SRV_ANG"]) if s["SIM_SRV_STUCK"] else None
                )
            else:
                return UNSUPPORTED, f"failure injection: servo {tname} is not simulated (stuck, ok)"
            return ACCEPTED, f"failure injected: servo {tname}"
        if unit == BATTERY:
            return UNSUPPORTED, "failure injection: battery readings are the battery model's"
        return UNSUPPORTED, f"failure injection: {uname} is not simulated"

    def describe(self) -> list[str]:
        out = [f"{UNIT_NAMES[u]} {TYPE_NAMES[t]}" for u, t in sorted(self.active.items())]
        out += [f"motor {i + 1} off" for i in sorted(self.motors_off)]
        return out

    # -- the sensor seam -----------------------------------------------------------------------
    def read(self):
        """``sim.sensors()`` with the active sensor failures applied."""
        s = self._read()
        self._n += 1
        if not self.active or all(u == SERVO for u in self.active):
            return s
        changes: dict[str, object] = {}
        for unit, ftype in self.active.items():
            if unit == SERVO:
                continue
            if ftype == INTERMITTENT:
                if (self._n // INTERMITTENT_BLOCK) % 2 == 0:
                    continue
                ftype = OFF
            changes.update(self._fault(unit, ftype, s))
        return dataclasses.replace(s, **changes) if changes else s

    def _fault(self, unit: int, ftype: int, s) -> dict[str, object]:
        fields = _FIELDS[unit]
        if ftype == OFF:
            if unit == GPS:
                return {"gps_fix": 0, "gps_satellites": 0}
            if unit == BARO:
                return {"baro_alt_m": 0.0, "baro_pressure_pa": 0.0}
            return {fields[0]: np.zeros(3)}
        if ftype in (STUCK, SLOW):
            held = self._held.get(unit)
            refresh = held is None or (ftype == SLOW and self._n % SLOW_DIVIDER == 0)
            if refresh:
                held = {f: _copy(getattr(s, f)) for f in fields}
                self._held[unit] = held
            return dict(held)
        if ftype == GARBAGE:
            r = self.rng
            if unit == GYRO:
                return {"gyro_rad_s": r.uniform(-35.0, 35.0, 3)}  # 2000 deg/s full scale
            if unit == ACCEL:
                return {"accel_m_s2": r.uniform(-160.0, 160.0, 3)}  # 16 g
            if unit == MAG:
                return {"mag_gauss": r.uniform(-4.0, 4.0, 3)}
            if unit == BARO:
                alt = float(r.uniform(-500.0, 5000.0))
                return {"baro_alt_m": alt, "baro_pressure_pa": 101325.0 * math.exp(-alt / 8434)}
            return {
                "gps_position_ned_m": r.uniform(-1e4, 1e4, 3),
                "gps_velocity_ned_m_s": r.uniform(-50.0, 50.0, 3),
            }
        # WRONG: a constant, plausible-looking error
        if unit == GYRO:
            return {"gyro_rad_s": s.gyro_rad_s + np.array([0.2, 0.0, 0.0])}
        if unit == ACCEL:
            return {"accel_m_s2": s.accel_m_s2 + np.array([2.0, 0.0, 0.0])}
        if unit == MAG:
            m = s.mag_gauss
            return {"mag_gauss": np.array([-m[1], m[0], m[2]])}
        if unit == BARO:
            return {
                "baro_alt_m": s.baro_alt_m + 20.0,
                "baro_pressure_pa": s.baro_pressure_pa - 20.0 * 12.0,
            }
        return {"gps_position_ned_m": s.gps_position_ned_m + np.array([50.0, 0.0, 0.0])}


_FIELDS = {
    GYRO: ("gyro_rad_s",),
    ACCEL: ("accel_m_s2",),
    MAG: ("mag_gauss",),
    BARO: ("baro_alt_m", "baro_pressure_pa"),
    GPS: ("gps_position_ned_m", "gps_velocity_ned_m_s", "gps_fix", "gps_satellites"),
}


def _copy(x):
    return np.array(x, dtype=float) if isinstance(x, np.ndarray) else x
