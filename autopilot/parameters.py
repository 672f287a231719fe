"""The vehicle's parameters: definitions (units, ranges), validated values and atomic persistence.

Every parameter is a REAL32 on the wire (see MAVLINK_SPEC.md); ``integer=True`` marks the ones
whose value must be a whole number (modes, switches, rates). Values are validated here, once:
NaN, infinity, out-of-range, non-integral or refused-by-the-vehicle values never get in.

Persistence: the ``--params`` TOML file keeps the values that differ from their defaults
(``[params]`` table). It is written atomically (temporary file, fsync, ``os.replace``, fsync of the
directory), so a crash mid-write leaves either the old file or the new one, never half of one.
Temporary files a killed process left behind are removed at the next load. A corrupt or invalid
file is an error that names the file and the problem; it never silently resets the vehicle to
defaults. :class:`DurableWriter` does the writing off the control loop's thread, one write for
a whole burst of changes (group commit), and says which snapshot is on disk, so the protocol
acknowledges a change only once it is durable (``autopilot/mavlink/params.py``).
"""

from __future__ import annotations

import contextlib
import math
import os
import struct
import tempfile
import threading
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

NAME_MAX = 16  # MAVLink param_id length


class ParamsError(ValueError):
    """A parameter file or value is invalid; the message says which and why."""


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One parameter: name (<= 16 chars), default, inclusive range, unit and meaning."""

    name: str
    default: float
    min: float
    max: float
    units: str
    description: str
    integer: bool = False
    group: str = ""
    choices: tuple[tuple[int, str], ...] = ()

    def check(self, value: float) -> str | None:
        """Why ``value`` is not acceptable, or None if it is."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"{self.name}: {value!r} is not a number"
        v = float(value)
        if not math.isfinite(v):
            return f"{self.name}: {v} is not finite"
        if v < self.min or v > self.max:
            return f"{self.name}: {v:g} outside [{self.min:g}, {self.max:g}] {self.units}".rstrip()
        if self.integer and v != round(v):
            return f"{self.name}: {v:g} must be a whole number"
        if self.choices and round(v) not in {c for c, _ in self.choices}:
            allowed = ", ".join(f"{c}={n}" for c, n in self.choices)
            return f"{self.name}: {v:g} is not one of {allowed}"
        return None


def param_def(name, default, lo, hi, units, desc, integer=False, choices=(), group=""):
    """A ParamDef from plain numbers (the tables below and in autopilot/navigation/params.py)."""
    return ParamDef(
        name, float(default), float(lo), float(hi), units, desc, integer, group, choices
    )


_p = param_def


_ONOFF = ((0, "off"), (1, "on"))

#: The parameter table, in index order. Index order is part of the protocol (PARAM_VALUE
#: param_index), so new parameters are appended at the end of their group and the list is
#: stable within a build.
DEFAULT_DEFS: tuple[ParamDef, ...] = (
    # -- controller (CONTROL_SPEC.md section 2) -------------------------------------------------
    _p(
        "CTL_TYPE",
        0,
        0,
        3,
        "",
        "Attitude/altitude controller (applied when disarmed)",
        True,
        ((0, "fhybrid"), (1, "arst"), (2, "rst"), (3, "pid")),
    ),
    _p(
        "CTL_RATE_HZ",
        100,
        100,
        400,
        "Hz",
        "Control sample rate 1/Ts (100 or 400; when disarmed)",
        True,
        ((100, "100 Hz"), (400, "400 Hz")),
    ),
    _p("CTL_POLE_SLOW", 6, 1, 30, "rad/s", "Dominant closed-loop pole pair p1=p2 (Am)"),
    _p("CTL_POLE_FAST", 25, 2, 80, "rad/s", "Fast closed-loop pole pair p3=p4 (Am)"),
    _p("CTL_POLE_OBS", 50, 5, 200, "rad/s", "Observer pole of A0 = q - exp(-p Ts)"),
    _p(
        "CTL_FUZZY",
        1,
        0,
        1,
        "",
        "Fuzzy supervisor scales the MIT adaptation rates (0 = plain MIT)",
        True,
        _ONOFF,
    ),
    _p("CTL_ADAPT_G0", 1, 0.01, 50, "", "Base MIT adaptation gain g0 (Gamma = g0 G / G_nominal)"),
    _p(
        "CTL_ADAPT_BAND",
        0.5,
        0.05,
        0.95,
        "",
        "Projection: each coefficient within +-band x nominal",
    ),
    _p("CTL_RLS_LAMBDA", 0.99, 0.9, 1, "", "ARST: RLS forgetting factor"),
    _p("MPC_TILTMAX_AIR", 35, 5, 60, "deg", "Largest roll/pitch setpoint accepted from any source"),
    _p("MPC_MAN_Y_MAX", 90, 10, 360, "deg/s", "Largest yaw-rate setpoint"),
    # -- manual / stabilized / altitude modes ----------------------------------------------------
    _p("MPC_MAN_TILT", 25, 5, 60, "deg", "MANUAL_CONTROL full stick roll/pitch angle"),
    _p("MPC_Z_VEL_MAX", 2.0, 0.2, 8, "m/s", "ALTCTL full-stick climb/descent rate"),
    _p("MPC_THR_HOVER", 0.5, 0.1, 0.9, "", "Normalised thrust that hovers (SET_ATTITUDE_TARGET)"),
    # -- arming and failsafes -------------------------------------------------------------------
    _p("COM_DISARM_LAND", 2.0, 0, 20, "s", "Auto-disarm this long after landing (0 = never)"),
    _p("COM_DISARM_PRFLT", 10.0, 0, 60, "s", "Auto-disarm if armed on the ground without takeoff"),
    _p("COM_OF_LOSS_T", 0.5, 0.1, 5, "s", "Offboard setpoint loss timeout"),
    _p(
        "COM_OBL_ACT",
        0,
        0,
        3,
        "",
        "Offboard loss action",
        True,
        ((0, "ALTCTL level hold"), (1, "AUTO.LOITER"), (2, "AUTO.LAND"), (3, "AUTO.RTL")),
    ),
    _p("COM_DL_LOSS_T", 10.0, 5, 300, "s", "GCS link (heartbeat) loss timeout"),
    _p(
        "NAV_DLL_ACT",
        0,
        0,
        3,
        "",
        "GCS link loss action",
        True,
        ((0, "disabled"), (1, "hold"), (2, "RTL"), (3, "land")),
    ),
    _p("COM_MANCTL_LOSS", 1.0, 0.1, 10, "s", "MANUAL_CONTROL loss timeout (then level hold)"),
    _p("COM_ARM_TILT", 20, 2, 90, "deg", "Prearm: largest roll/pitch at which arming is allowed"),
    _p("BAT_LOW_THR", 0.15, 0.05, 0.5, "", "Low battery warning (fraction remaining)"),
    _p("BAT_CRIT_THR", 0.07, 0.02, 0.4, "", "Critical battery (fraction remaining)"),
    _p("BAT_ARM_MIN", 0.2, 0, 0.9, "", "Prearm: least battery fraction to arm"),
    # -- missions (issue 5 uses these) -----------------------------------------------------------
    _p("MIS_TAKEOFF_ALT", 2.5, 0.5, 100, "m", "Takeoff altitude when NAV_TAKEOFF gives none"),
    # -- telemetry rates (0 = off) ---------------------------------------------------------------
    _p("TEL_ATT_HZ", 50, 0, 400, "Hz", "ATTITUDE, ATTITUDE_QUATERNION"),
    _p("TEL_ATT_TGT_HZ", 20, 0, 400, "Hz", "ATTITUDE_TARGET"),
    _p("TEL_POS_HZ", 10, 0, 100, "Hz", "LOCAL_POSITION_NED, GLOBAL_POSITION_INT"),
    _p("TEL_HUD_HZ", 4, 0, 50, "Hz", "VFR_HUD, ALTITUDE"),
    _p("TEL_SYS_HZ", 2, 0, 50, "Hz", "SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE"),
    _p("TEL_GPS_HZ", 5, 0, 50, "Hz", "GPS_RAW_INT"),
    _p("TEL_SERVO_HZ", 10, 0, 200, "Hz", "SERVO_OUTPUT_RAW (3 motors + tail servo)"),
    _p("TEL_CTL_HZ", 5, 0, 100, "Hz", "Controller internals (NAMED_VALUE_FLOAT, DEBUG_VECT)"),
    _p("TEL_HOME_HZ", 0.2, 0, 10, "Hz", "HOME_POSITION"),
    _p(
        "TEL_WALL_CAP",
        1,
        0,
        1,
        "",
        "At --speedup max, cap each stream at its rate per wall second",
        True,
        _ONOFF,
    ),
    # -- simulation: act on the running physics --------------------------------------------------
    _p("SIM_WIND_N", 0, -30, 30, "m/s", "Mean wind, north component (NED)"),
    _p("SIM_WIND_E", 0, -30, 30, "m/s", "Mean wind, east component (NED)"),
    _p("SIM_WIND_D", 0, -10, 10, "m/s", "Mean wind, down component (NED)"),
    _p("SIM_WIND_TURB", 0, 0, 10, "m/s", "Turbulence standard deviation"),
    _p("SIM_NOISE", 0, 0, 1, "", "Sensor noise on (seeded)", True, _ONOFF),
    _p("SIM_MOT1_EFF", 1, 0, 1, "", "Motor 1 (front left) efficiency; 0 = motor lost"),
    _p("SIM_MOT2_EFF", 1, 0, 1, "", "Motor 2 (front right) efficiency; 0 = motor lost"),
    _p("SIM_MOT3_EFF", 1, 0, 1, "", "Motor 3 (rear, tilting) efficiency; 0 = motor lost"),
    _p("SIM_SRV_STUCK", 0, 0, 1, "", "Tail servo stuck at SIM_SRV_ANG", True, _ONOFF),
    _p("SIM_SRV_ANG", 0, -60, 60, "deg", "Angle the stuck tail servo holds"),
    _p("SIM_DIST_L", 0, -1, 1, "N m", "Disturbance torque about body x (roll)"),
    _p("SIM_DIST_M", 0, -1, 1, "N m", "Disturbance torque about body y (pitch)"),
    _p("SIM_DIST_N", 0, -1, 1, "N m", "Disturbance torque about body z (yaw)"),
    _p(
        "SIM_GPS_FAIL",
        0,
        0,
        1,
        "",
        "GPS fault: no fix (the estimator loses position)",
        True,
        _ONOFF,
    ),
)

Validator = Callable[[str, float], str | None]
Listener = Callable[[str, float], None]


@dataclass
class ParamStore:
    """Validated values for a table of :class:`ParamDef`, with listeners and persistence."""

    defs: tuple[ParamDef, ...] = DEFAULT_DEFS
    values: dict[str, float] = field(default_factory=dict)
    path: Path | None = None
    _index: dict[str, int] = field(default_factory=dict, repr=False)
    _validators: list[tuple[str, Validator]] = field(default_factory=list, repr=False)
    _listeners: list[tuple[str, Listener]] = field(default_factory=list, repr=False)
    _foreign: dict[str, object] = field(default_factory=dict, repr=False)
    _foreign_text: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._rebuild()

    def _rebuild(self) -> None:
        self._index = {}
        for i, d in enumerate(self.defs):
            if not d.name or len(d.name) > NAME_MAX or not d.name.isascii():
                raise ValueError(f"bad parameter name {d.name!r}")
            if d.name in self._index:
                raise ValueError(f"duplicate parameter {d.name}")
            if d.check(d.default) is not None:
                raise ValueError(f"default of {d.name} invalid: {d.check(d.default)}")
            self._index[d.name] = i
            self.values.setdefault(d.name, d.default)

    def register(self, *defs: ParamDef) -> None:
        """Append parameters (for other packages, e.g. missions); call before any client lists."""
        self.defs = (*self.defs, *defs)
        self._rebuild()

    # -- access --------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.defs)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def get(self, name: str) -> float:
        return self.values[name]

    def index_of(self, name: str) -> int:
        """Index of ``name``, or -1."""
        return self._index.get(name, -1)

    def definition(self, name: str) -> ParamDef:
        return self.defs[self._index[name]]

    def names(self) -> list[str]:
        return [d.name for d in self.defs]

    # -- change --------------------------------------------------------------------------------
    def add_validator(self, prefix: str, fn: Validator) -> None:
        """``fn(name, value)`` may refuse a change (returns why) for names with ``prefix``."""
        self._validators.append((prefix, fn))

    def on_change(self, prefix: str, fn: Listener) -> None:
        """``fn(name, value)`` runs after a change to a name starting with ``prefix``."""
        self._listeners.append((prefix, fn))

    def check(self, name: str, value: float) -> str | None:
        """Why setting ``name`` to ``value`` would be refused, or None."""
        i = self._index.get(name)
        if i is None:
            return f"unknown parameter {name!r}"
        reason = self.defs[i].check(value)
        if reason is not None:
            return reason
        for prefix, fn in self._validators:
            if name.startswith(prefix):
                reason = fn(name, float(value))
                if reason is not None:
                    return reason
        return None

    def set(self, name: str, value: float) -> str | None:
        """Set and notify; returns None on success or the reason it was refused (no change)."""
        reason = self.check(name, value)
        if reason is not None:
            return reason
        v = float(value)
        if self.defs[self._index[name]].integer:
            v = float(round(v))
        old = self.values[name]
        self.values[name] = v
        if v != old:
            for prefix, fn in self._listeners:
                if name.startswith(prefix):
                    fn(name, v)
        return None

    def changed(self) -> dict[str, float]:
        """Values that differ from their defaults."""
        return {d.name: self.values[d.name] for d in self.defs if self.values[d.name] != d.default}

    def notify_all(self) -> None:
        """Run every listener once with the current values (applies a loaded file at start)."""
        for d in self.defs:
            for prefix, fn in self._listeners:
                if d.name.startswith(prefix):
                    fn(d.name, self.values[d.name])

    # -- persistence ---------------------------------------------------------------------------
    def load(self, path: Path) -> list[str]:
        """Read ``path`` (missing file = all defaults). Returns warnings; raises ParamsError.

        Unknown names are kept (and written back on save) so a file from a newer build loses
        nothing; they are reported as warnings.
        """
        path = Path(path)
        self.path = path
        warnings = [f"{path}: {w}" for w in remove_stale_temp_files(path)]
        if not path.exists():
            return warnings
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ParamsError(f"cannot read parameter file {path}: {exc.strerror}") from None
        try:
            doc = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ParamsError(f"parameter file {path} is corrupt: {exc}") from None
        table = doc.get("params", {})
        if not isinstance(table, dict):
            raise ParamsError(f"parameter file {path}: [params] must be a table")
        staged: dict[str, float] = {}
        for name, value in table.items():
            if name not in self._index:
                self._foreign[name] = value
                self._foreign_text = None
                warnings.append(f"{path}: unknown parameter {name} kept but ignored")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParamsError(f"parameter file {path}: {name} = {value!r} is not a number")
            reason = self.defs[self._index[name]].check(float(value))
            if reason is not None:
                raise ParamsError(f"parameter file {path}: {reason}")
            staged[name] = float(value)
        self.values.update(staged)  # all or nothing: only after every entry checked out
        return warnings

    def serialize(self) -> bytes:
        """The parameter file's bytes for the current values (non-defaults + unknown names).

        Runs on the control loop's thread at every tick with a change (a PARAM_SET burst), so
        our own values are written directly (names are ASCII identifiers, values finite floats:
        ``repr`` is valid TOML and round-trips exactly); tomli_w only writes what an unknown
        name held in the file, once."""
        head = (
            "# trirotor-sitl parameters (values that differ from the defaults).\n"
            "# Written atomically by the vehicle; edit while it is not running.\n"
            "[params]\n"
        )
        if self._foreign_text is None:
            import tomli_w

            if any(isinstance(v, dict) for v in self._foreign.values()):
                table: dict[str, object] = dict(sorted(self._foreign.items()))
                table.update(self.changed())  # a sub-table: let tomli_w lay it all out
                return (head[: -len("[params]\n")] + tomli_w.dumps({"params": table})).encode()
            self._foreign_text = "".join(
                tomli_w.dumps({k: v}) for k, v in sorted(self._foreign.items())
            )
        ours = "".join(f"{k} = {v!r}\n" for k, v in self.changed().items())
        return (head + self._foreign_text + ours).encode("utf-8")

    def save(self, path: Path | None = None) -> None:
        """Write the non-default values atomically to ``path`` (or the loaded path).

        A store with no file (no ``--params``) keeps its values in memory only: nothing to do.
        """
        target = path if path is not None else self.path
        if target is None:
            return
        atomic_write(Path(target), self.serialize())

    def restore(self, name: str, value: float) -> None:
        """Put back a value that was in force before (a change that could not be stored),
        bypassing the validators (it was valid then) and notifying the listeners."""
        old = self.values[name]
        self.values[name] = float(value)
        if float(value) != old:
            for prefix, fn in self._listeners:
                if name.startswith(prefix):
                    fn(name, float(value))

    # -- QGC cache hash ------------------------------------------------------------------------
    def hash_check(self) -> int:
        """PX4's ``_HASH_CHECK``: CRC-32 (no pre/post inversion) over each name then its float.

        QGC computes the same over its cached copy; equal means the cache is current.
        """
        import zlib

        crc = 0
        for d in self.defs:
            for chunk in (d.name.encode("ascii"), struct.pack("<f", self.values[d.name])):
                crc = zlib.crc32(chunk, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF
        return crc


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def remove_stale_temp_files(path: Path) -> list[str]:
    """Delete the temporary files an interrupted :func:`atomic_write` of ``path`` left (a kill
    between mkstemp and rename); returns what was removed, for the log."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    removed = []
    with contextlib.suppress(OSError):
        for stale in directory.glob(f"{_temp_prefix(path)}*.tmp"):
            with contextlib.suppress(OSError):
                stale.unlink()
                removed.append(f"removed {stale.name}, left by an interrupted write")
    return removed


def atomic_write(path: Path, data: bytes, mode: int | None = None) -> None:
    """Replace ``path`` with ``data`` so that readers see the old or the new file, never a mix,
    and the new one survives a crash or power loss once this returns (file and directory
    fsync'd). ``mode`` sets the new file's permissions (a secret key: 0o600)."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=".tmp", dir=directory)
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    # Some filesystems cannot fsync a directory; the replace itself is still atomic.
    with contextlib.suppress(OSError):
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


class DurableWriter:
    """Writes snapshots of a file in a background thread; ``durable`` says which is on disk.

    ``submit(gen, data)`` hands over snapshot number ``gen`` (increasing) and returns at once;
    the thread writes the newest snapshot it has (older ones waiting are skipped: a burst of
    changes costs one write, not one per change) with :func:`atomic_write`. ``poll()`` returns
    ``(durable_gen, failures)``: the newest snapshot known to be on disk, and the
    ``(gen, error)`` of writes that failed since the last poll. The control loop never waits
    for the disk; only :meth:`flush` (at shutdown) does.
    """

    def __init__(
        self,
        path: Path,
        write: Callable[[Path, bytes], None] = atomic_write,
        name: str = "params-writer",
    ) -> None:
        self.path = Path(path)
        self._write = write
        self._cv = threading.Condition()
        self._next: tuple[int, bytes] | None = None
        self._busy = False
        self._durable = 0
        self._failures: list[tuple[int, Exception]] = []
        self._stop = False
        self.writes = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, gen: int, data: bytes) -> None:
        with self._cv:
            self._next = (gen, data)
            self._cv.notify()

    def poll(self) -> tuple[int, list[tuple[int, Exception]]]:
        with self._cv:
            failures, self._failures = self._failures, []
            return self._durable, failures

    def flush(self, timeout_s: float = 10.0) -> bool:
        """Wait until everything submitted is written (or failed); False on timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: self._next is None and not self._busy, timeout_s)

    def close(self, timeout_s: float = 10.0) -> None:
        self.flush(timeout_s)
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._next is not None or self._stop)
                if self._next is None:
                    return
                (gen, data), self._next = self._next, None
                self._busy = True
            try:
                self._write(self.path, data)
                err = None
            except Exception as exc:  # reported to the protocol, which undoes the change
                err = exc
            with self._cv:
                self._busy = False
                self.writes += 1
                if err is None:
                    self._durable = max(self._durable, gen)
                else:
                    self._failures.append((gen, err))
                self._cv.notify_all()


def param_table_markdown(defs: Iterable[ParamDef] = DEFAULT_DEFS) -> str:
    """The parameter reference table for docs/MAVLINK.md."""
    rows = ["| name | default | range | units | meaning |", "|---|---|---|---|---|"]
    for d in defs:
        meaning = d.description
        if d.choices:
            meaning += " (" + ", ".join(f"{c} = {n}" for c, n in d.choices) + ")"
        rows.append(
            f"| `{d.name}` | {d.default:g} | {d.min:g} .. {d.max:g} | {d.units} | {meaning} |"
        )
    return "\n".join(rows)
