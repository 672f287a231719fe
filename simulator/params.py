"""Simulator parameters: typed, validated, loadable from presets and TOML files.

``load_params("realistic")`` returns the preset; ``load_params("paper", path="my.toml",
overrides={"mass_kg": 0.8, "motor.resistance_ohm": 0.12})`` layers a TOML file and then a dict
on top of it. A TOML file has the preset's shape: top-level vehicle keys and the tables
``[motor]``, ``[battery]``, ``[sensors]``, ``[environment]``; it may name its base with
``preset = "paper"``. Unknown keys, wrong types, NaN/inf and non-physical values raise
:class:`ParamsError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simulator import layout as L
from simulator.presets import PRESETS


class ParamsError(ValueError):
    """A parameter file, preset name or value is invalid; the message names the key."""


# --- field specifications -------------------------------------------------------------------
# kind: "float", "int", "bool", "str", "vec3"; lo/hi bounds; lo_open: strict lower bound.


def _f(
    doc: str,
    kind: str = "float",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
) -> Any:
    return field(
        metadata={"doc": doc, "kind": kind, "lo": lo, "hi": hi, "lo_open": lo_open, "ch": choices}
    )


@dataclass(frozen=True)
class MotorParams:
    """BLDC motor and ESC (paper Eqs (5)-(10) with the load torque)."""

    resistance_ohm: float = _f("phase-equivalent resistance R [ohm]", lo=0.0, lo_open=True)
    inductance_h: float = _f("inductance L - M [H]", lo=0.0, lo_open=True)
    ke_v_s_rad: float = _f("back-EMF constant Ke [V s/rad]", lo=0.0, lo_open=True)
    kt_nm_a: float = _f("torque constant Kt [N m/A]", lo=0.0, lo_open=True)
    friction_nm_s_rad: float = _f("viscous friction beta [N m s/rad]", lo=0.0)
    pole_pairs: int = _f("pole pairs P/2 [-] (theta_e = P/2 theta_m)", kind="int", lo=1)
    rotor_inertia_kg_m2: float = _f("rotor + propeller inertia Jr [kg m^2]", lo=0.0, lo_open=True)
    esc_kp_v_s_rad: float = _f("ESC proportional speed gain [V s/rad]", lo=0.0)


@dataclass(frozen=True)
class BatteryParams:
    """LiPo pack: Thevenin model, OCV(SoC) per cell, R0 + (R1 || C1)."""

    cells: int = _f("cells in series [-]", kind="int", lo=1, hi=14)
    capacity_ah: float = _f("capacity [A h]", lo=0.0, lo_open=True)
    r0_ohm: float = _f("ohmic resistance [ohm]", lo=0.0)
    r1_ohm: float = _f("polarisation resistance [ohm]", lo=0.0, lo_open=True)
    c1_f: float = _f("polarisation capacitance [F]", lo=0.0, lo_open=True)
    avionics_current_a: float = _f("constant avionics current [A]", lo=0.0)
    initial_soc: float = _f("state of charge at reset [0..1]", lo=0.0, hi=1.0)


@dataclass(frozen=True)
class SensorParams:
    """Sensor noise (1-sigma, white, per sample) and constant biases."""

    gyro_noise_rad_s: float = _f("gyro noise [rad/s]", lo=0.0)
    gyro_bias_rad_s: tuple[float, float, float] = _f("gyro bias, body FRD [rad/s]", kind="vec3")
    accel_noise_m_s2: float = _f("accelerometer noise [m/s^2]", lo=0.0)
    accel_bias_m_s2: tuple[float, float, float] = _f("accel bias, body FRD [m/s^2]", kind="vec3")
    mag_noise_gauss: float = _f("magnetometer noise [gauss]", lo=0.0)
    mag_field_ned_gauss: tuple[float, float, float] = _f("Earth field, NED [gauss]", kind="vec3")
    mag_bias_gauss: tuple[float, float, float] = _f(
        "magnetometer hard-iron offset, body FRD [gauss]", kind="vec3"
    )
    baro_noise_m: float = _f("barometer altitude noise [m]", lo=0.0)
    baro_bias_m: float = _f("barometer altitude bias [m]")
    gps_position_noise_m: float = _f("GPS position noise per axis [m]", lo=0.0)
    gps_position_bias_m: tuple[float, float, float] = _f(
        "GPS position offset, NED [m]", kind="vec3"
    )
    gps_velocity_noise_m_s: float = _f("GPS velocity noise per axis [m/s]", lo=0.0)
    gps_satellites: int = _f("satellites reported [-]", kind="int", lo=0, hi=64)


@dataclass(frozen=True)
class EnvironmentParams:
    """Where the vehicle flies."""

    ground_altitude_amsl_m: float = _f("ground (home) altitude above sea level [m]", lo=-500.0)
    turbulence_tau_s: float = _f("turbulence correlation time [s]", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class SimParams:
    """Everything the simulator needs. Fields the controller design may use as nominal
    knowledge: mass_kg, inertia_kg_m2, arm_length_m, kf, km, motor_time_constant_s,
    max_rotor_speed_rad_s, servo_limit_rad, servo_tau_s, gravity_m_s2."""

    name: str = _f("preset name this set derives from", kind="str")
    mass_kg: float = _f("vehicle mass [kg]", lo=0.0, lo_open=True)
    inertia_kg_m2: tuple[float, float, float] = _f(
        "principal inertias (Ix, Iy, Iz) about body FRD axes [kg m^2]", kind="vec3"
    )
    arm_length_m: float = _f("arm length l, centre to each rotor [m]", lo=0.0, lo_open=True)
    kf: float = _f("thrust coefficient, T = kf w^2 [N/(rad/s)^2]", lo=0.0, lo_open=True)
    km: float = _f("drag-torque coefficient, Q = km w^2 [N m/(rad/s)^2]", lo=0.0, lo_open=True)
    max_rotor_speed_rad_s: float = _f("ESC command limit [rad/s]", lo=0.0, lo_open=True)
    servo_tau_s: float = _f("tail servo first-order time constant [s]", lo=0.0, lo_open=True)
    servo_limit_rad: float = _f(
        "tail tilt limit |alpha| [rad]", lo=0.0, hi=math.pi / 2, lo_open=True
    )
    gravity_m_s2: float = _f("gravity [m/s^2]", lo=0.0)
    drag_coeff_n_s_m: float = _f("linear translational drag [N/(m/s)]", lo=0.0)
    gyroscopic: bool = _f("rotor gyroscopic torques on", kind="bool")
    physics_dt_s: float = _f("fixed physics step [s]", lo=1e-6, hi=5e-3)
    integrator: str = _f(
        "'fast' (exact current + RK3, 1 ms) or 'rk4' (full RK4 reference, use 1e-4 s)",
        kind="str",
        choices=("fast", "rk4"),
    )
    motor: MotorParams = field(default=None, metadata={"kind": "table"})  # type: ignore[assignment]
    battery: BatteryParams = field(default=None, metadata={"kind": "table"})  # type: ignore[assignment]
    sensors: SensorParams = field(default=None, metadata={"kind": "table"})  # type: ignore[assignment]
    environment: EnvironmentParams = field(default=None, metadata={"kind": "table"})  # type: ignore[assignment]

    @property
    def motor_time_constant_s(self) -> float:
        """Linearised lag [s] from w_ref to rotor speed around hover (motor + ESC).

        The slow eigenvalue of the motor's two states (current, speed) linearised at the hover
        speed, with the ESC's feedforward and proportional loop. The controller design uses it
        as tau_m. Derived, so it cannot be set in a file.
        """
        from simulator.trim import motor_time_constant  # local: trim imports this module

        return motor_time_constant(self)

    @property
    def spin_directions(self) -> tuple[float, float, float]:
        """Spin sense of rotors 1..3 seen from above (-1 CW, +1 CCW)."""
        return L.SPIN_DIRECTIONS

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict in TOML shape (tuples as lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if dataclasses.is_dataclass(v):
                out[f.name] = {
                    g.name: (
                        list(getattr(v, g.name))
                        if isinstance(getattr(v, g.name), tuple)
                        else getattr(v, g.name)
                    )
                    for g in dataclasses.fields(v)
                }
            else:
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def to_toml(self) -> str:
        """TOML text that load_params(path=...) reads back to an equal SimParams."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def replace(self, **changes: Any) -> SimParams:
        """A validated copy with top-level or dotted ('motor.resistance_ohm') keys changed."""
        return _build(_merge(self.to_dict(), changes, "overrides"))


_TABLES: dict[str, type] = {
    "motor": MotorParams,
    "battery": BatteryParams,
    "sensors": SensorParams,
    "environment": EnvironmentParams,
}


def _check_value(key: str, spec: Mapping[str, Any], v: Any) -> Any:
    kind = spec["kind"]
    if kind == "bool":
        if not isinstance(v, bool):
            raise ParamsError(f"{key}: expected true/false, got {v!r}")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise ParamsError(f"{key}: expected a string, got {v!r}")
        if spec["ch"] is not None and v not in spec["ch"]:
            raise ParamsError(f"{key}: must be one of {', '.join(spec['ch'])}, got {v!r}")
        return v
    if kind == "vec3":
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise ParamsError(f"{key}: expected a list of 3 numbers, got {v!r}")
        return tuple(_number(f"{key}[{i}]", x, {"lo": None, "hi": None}) for i, x in enumerate(v))
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise ParamsError(f"{key}: expected an integer, got {v!r}")
        _bounds(key, float(v), spec)
        return v
    return _number(key, v, spec)


def _number(key: str, v: Any, spec: Mapping[str, Any]) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParamsError(f"{key}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ParamsError(f"{key}: must be finite, got {v!r}")
    _bounds(key, x, spec)
    return x


def _bounds(key: str, x: float, spec: Mapping[str, Any]) -> None:
    lo, hi = spec.get("lo"), spec.get("hi")
    if lo is not None:
        if spec.get("lo_open") and x <= lo:
            raise ParamsError(f"{key}: must be > {lo:g}, got {x:g}")
        if x < lo:
            raise ParamsError(f"{key}: must be >= {lo:g}, got {x:g}")
    if hi is not None and x > hi:
        raise ParamsError(f"{key}: must be <= {hi:g}, got {x:g}")


def _build_table(name: str, cls: type, d: Any) -> Any:
    if not isinstance(d, Mapping):
        raise ParamsError(f"{name}: expected a table, got {d!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        raise ParamsError(f"{name}.{unknown[0]}: unknown key (known: {', '.join(fields)})")
    missing = sorted(set(fields) - set(d))
    if missing:
        raise ParamsError(f"{name}.{missing[0]}: missing")
    return cls(**{k: _check_value(f"{name}.{k}", f.metadata, d[k]) for k, f in fields.items()})


def _build(d: Mapping[str, Any]) -> SimParams:
    fields = {f.name: f for f in dataclasses.fields(SimParams)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        k = unknown[0]
        hint = (
            " (derived from the motor parameters, not settable)"
            if k == "motor_time_constant_s"
            else ""
        )
        raise ParamsError(f"{k}: unknown key{hint}")
    missing = sorted(set(fields) - set(d))
    if missing:
        raise ParamsError(f"{missing[0]}: missing")
    vals: dict[str, Any] = {}
    for k, f in fields.items():
        if f.metadata["kind"] == "table":
            vals[k] = _build_table(k, _TABLES[k], d[k])
        else:
            vals[k] = _check_value(k, f.metadata, d[k])
    p = SimParams(**vals)
    _check_physics(p)
    return p


def _check_physics(p: SimParams) -> None:
    ix, iy, iz = p.inertia_kg_m2
    for name, v in zip(("Ix", "Iy", "Iz"), (ix, iy, iz), strict=True):
        if v <= 0.0:
            raise ParamsError(f"inertia_kg_m2: {name} must be > 0, got {v:g}")
    # a rigid body's principal inertias obey the triangle inequalities
    if ix + iy < iz or iy + iz < ix or iz + ix < iy:
        raise ParamsError(
            f"inertia_kg_m2: {p.inertia_kg_m2} violates the triangle inequality "
            "(Ix + Iy >= Iz etc.), no rigid body has it"
        )
    tau_e = p.motor.inductance_h / p.motor.resistance_ohm
    if p.integrator == "rk4" and p.physics_dt_s > 0.5 * tau_e:
        raise ParamsError(
            f"physics_dt_s: the 'rk4' reference must resolve the electrical time constant "
            f"({tau_e:.2e} s): needs <= {0.5 * tau_e:.2e} s, got {p.physics_dt_s:g}"
        )
    from simulator.trim import max_steady_speed, motor_time_constant

    tau_m = motor_time_constant(p)
    if not (math.isfinite(tau_m) and tau_m > 0.0):
        raise ParamsError("motor: these motor and ESC parameters give an unstable speed loop")
    if p.integrator == "fast" and p.physics_dt_s > 0.25 * tau_m:
        raise ParamsError(
            f"physics_dt_s: {p.physics_dt_s:g} s does not resolve the rotor-speed lag "
            f"({tau_m:.2e} s); needs <= {0.25 * tau_m:.2e} s"
        )

    w_lim = max_steady_speed(p, p.battery.cells * 4.2)
    if p.max_rotor_speed_rad_s > w_lim:
        raise ParamsError(
            f"max_rotor_speed_rad_s: {p.max_rotor_speed_rad_s:g} exceeds what the motor reaches "
            f"on a full battery ({w_lim:.0f} rad/s)"
        )
    from simulator.trim import hover_thrust_ratio

    if hover_thrust_ratio(p) >= 1.0:
        raise ParamsError(
            "max_rotor_speed_rad_s: the rotors cannot lift the vehicle "
            f"(thrust-to-weight {1.0 / hover_thrust_ratio(p):.2f})"
        )


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str) -> dict[str, Any]:
    """base updated by over; over may be nested or use dotted keys. Returns a new dict."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for key, v in over.items():
        if not isinstance(key, str):
            raise ParamsError(f"{where}: keys must be strings, got {key!r}")
        parts = key.split(".")
        if len(parts) > 2:
            raise ParamsError(f"{key}: unknown key")
        if len(parts) == 2:
            tab, sub = parts
            if tab not in _TABLES:
                raise ParamsError(f"{key}: unknown table {tab!r}")
            if sub not in {f.name for f in dataclasses.fields(_TABLES[tab])}:
                raise ParamsError(f"{key}: unknown key")
            out[tab][sub] = v
        elif key in _TABLES:
            if not isinstance(v, Mapping):
                raise ParamsError(f"{key}: expected a table, got {v!r}")
            known = {f.name for f in dataclasses.fields(_TABLES[key])}
            for sk, sv in v.items():
                if sk not in known:
                    raise ParamsError(
                        f"{key}.{sk}: unknown key (known: {', '.join(sorted(known))})"
                    )
                out[key][sk] = sv
        else:
            if key not in {f.name for f in dataclasses.fields(SimParams)}:
                hint = (
                    " (derived from the motor parameters, not settable)"
                    if key == "motor_time_constant_s"
                    else ""
                )
                raise ParamsError(f"{key}: unknown key{hint}")
            out[key] = v
    return out


def load_params(
    preset: str | None = "realistic",
    path: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> SimParams:
    """Parameters from a preset, then a TOML file, then a dict of overrides.

    preset: "paper" or "realistic"; None takes the file's ``preset = ...`` key (else
    "realistic"). A file's own ``preset`` key must agree with an explicit preset argument.
    """
    file_data: dict[str, Any] = {}
    if path is not None:
        pth = Path(path)
        try:
            text = pth.read_text(encoding="utf-8")
        except FileNotFoundError as e:
            raise ParamsError(f"{pth}: parameter file not found") from e
        except OSError as e:
            raise ParamsError(f"{pth}: cannot read ({e.strerror})") from e
        except UnicodeDecodeError as e:
            raise ParamsError(f"{pth}: not UTF-8 text, so not a TOML file") from e
        try:
            file_data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ParamsError(f"{pth}: not valid TOML ({e})") from e
    file_preset = file_data.pop("preset", None)
    if file_preset is not None and not isinstance(file_preset, str):
        raise ParamsError(f"preset: expected a string, got {file_preset!r}")
    if preset is None:
        preset = file_preset or "realistic"
    elif file_preset is not None and file_preset != preset:
        raise ParamsError(f"preset: file says {file_preset!r} but {preset!r} was asked for")
    if preset not in PRESETS:
        raise ParamsError(f"preset: unknown preset {preset!r} (known: {', '.join(PRESETS)})")
    d = PRESETS[preset]()
    if file_data:
        d = _merge(d, file_data, str(path))
    if overrides:
        d = _merge(d, overrides, "overrides")
    return _build(d)


def pack(p: SimParams) -> np.ndarray:
    """The flat float64 parameter vector (layout.P_*) the kernels take."""
    a = np.zeros(L.NP)
    a[L.P_MASS] = p.mass_kg
    a[L.P_IX], a[L.P_IY], a[L.P_IZ] = p.inertia_kg_m2
    a[L.P_ARM] = p.arm_length_m
    a[L.P_KF] = p.kf
    a[L.P_KM] = p.km
    m = p.motor
    a[L.P_JR] = m.rotor_inertia_kg_m2
    a[L.P_RES] = m.resistance_ohm
    a[L.P_IND] = m.inductance_h
    a[L.P_KE] = m.ke_v_s_rad
    a[L.P_KT] = m.kt_nm_a
    a[L.P_BETA] = m.friction_nm_s_rad
    a[L.P_POLES] = m.pole_pairs
    a[L.P_ESC_KP] = m.esc_kp_v_s_rad
    a[L.P_SERVO_TAU] = p.servo_tau_s
    a[L.P_SERVO_LIM] = p.servo_limit_rad
    a[L.P_G] = p.gravity_m_s2
    a[L.P_DRAG] = p.drag_coeff_n_s_m
    a[L.P_GYRO] = 1.0 if p.gyroscopic else 0.0
    a[L.P_WMAX] = p.max_rotor_speed_rad_s
    b = p.battery
    a[L.P_CELLS] = b.cells
    a[L.P_CAP_C] = b.capacity_ah * 3600.0
    a[L.P_BR0] = b.r0_ohm
    a[L.P_BR1] = b.r1_ohm
    a[L.P_BC1] = b.c1_f
    a[L.P_AVIONICS_A] = b.avionics_current_a
    a[L.P_MODE] = L.MODE_RK4 if p.integrator == "rk4" else L.MODE_FAST
    return with_reciprocals(a)


def with_reciprocals(a: np.ndarray) -> np.ndarray:
    """Fill the packed reciprocal slots (P_INV_*) from their sources, in place; returns a.
    Call it after editing a packed vector by hand."""
    a[L.P_INV_MASS] = 1.0 / a[L.P_MASS]
    a[L.P_INV_IX] = 1.0 / a[L.P_IX]
    a[L.P_INV_IY] = 1.0 / a[L.P_IY]
    a[L.P_INV_IZ] = 1.0 / a[L.P_IZ]
    a[L.P_INV_JR] = 1.0 / a[L.P_JR]
    a[L.P_INV_SERVO_TAU] = 1.0 / a[L.P_SERVO_TAU]
    return a
