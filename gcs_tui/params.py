"""Parameter values: validation before sending, and parameter files (save and load).

Files: QGroundControl's ``.params`` (tab-separated ``sysid compid NAME VALUE TYPE`` with ``#``
comments) is written; reading also accepts MAVProxy/Mission Planner ``NAME VALUE`` lines
(spaces or a comma). Every problem names the file and line.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

from gcs_tui.store import ParamEntry

# MAV_PARAM_TYPE -> (min, max) for the integer types
_INT_RANGES = {
    1: (0, 2**8 - 1),
    2: (-(2**7), 2**7 - 1),
    3: (0, 2**16 - 1),
    4: (-(2**15), 2**15 - 1),
    5: (0, 2**32 - 1),
    6: (-(2**31), 2**31 - 1),
}
FLOAT32_MAX = 3.4028234663852886e38


class ParamValueError(ValueError):
    """A value the user typed that cannot be sent for this parameter."""


class ParamFileError(ValueError):
    """A parameter file that cannot be read or written; the message names file and line."""


def float32(value: float) -> float:
    """``value`` rounded to IEEE single precision, as PARAM_VALUE carries it."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def validate_value(text: str, entry: ParamEntry | None) -> float:
    """The number to send for ``text``; ParamValueError says why it cannot be sent."""
    s = text.strip()
    if not s:
        raise ParamValueError("enter a number")
    try:
        value = float(s)
    except ValueError:
        raise ParamValueError(f"{s!r} is not a number") from None
    if not math.isfinite(value):
        raise ParamValueError("NaN and infinity are not valid parameter values")
    if abs(value) > FLOAT32_MAX:
        raise ParamValueError(f"{value:g} does not fit a 32-bit float")
    if entry is not None and entry.type in _INT_RANGES:
        lo, hi = _INT_RANGES[entry.type]
        if value != int(value):
            raise ParamValueError(f"{entry.name} is an integer parameter; {s} is not an integer")
        if not lo <= value <= hi:
            raise ParamValueError(f"{entry.name} must lie in {lo}..{hi}")
    return value


def same_value(a: float, b: float) -> bool:
    """True if two values are equal once both are carried as 32-bit floats."""
    return float32(a) == float32(b) or math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)


@dataclass(frozen=True)
class FileParam:
    name: str
    value: float
    line: int


def format_params(params: dict[str, ParamEntry], sysid: int, compid: int) -> str:
    """QGC ``.params`` text for ``params`` (sorted by name)."""
    out = [
        f"# Onboard parameters for Vehicle {sysid}",
        "#",
        "# Vehicle-Id Component-Id Name Value Type",
    ]
    for name in sorted(params):
        e = params[name]
        out.append(f"{sysid}\t{compid}\t{name}\t{e.value:.9g}\t{e.type}")
    return "\n".join(out) + "\n"


def save_params(path: str | Path, params: dict[str, ParamEntry], sysid: int, compid: int) -> Path:
    """Write ``params`` to ``path`` atomically (temp file then rename); returns the path."""
    if not params:
        raise ParamFileError("no parameters to save: download them from the vehicle first")
    p = Path(path).expanduser()
    tmp = p.with_name(p.name + ".tmp")
    try:
        tmp.write_text(format_params(params, sysid, compid), encoding="utf-8")
        tmp.replace(p)
    except OSError as exc:
        raise ParamFileError(f"{p}: cannot write ({exc.strerror or exc})") from None
    return p


def parse_params(text: str, source: str = "<params>") -> list[FileParam]:
    """Parameters of a QGC ``.params`` or ``NAME VALUE`` file."""
    out: list[FileParam] = []
    seen: set[str] = set()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.split("\t") if "\t" in line else line.replace(",", " ").split()
        cols = [c.strip() for c in cols if c.strip()]
        if len(cols) == 5:
            name, value_text = cols[2], cols[3]
        elif len(cols) == 2:
            name, value_text = cols
        else:
            raise ParamFileError(f"{source}: line {lineno}: expected 'NAME VALUE' or 5 columns")
        if not 1 <= len(name) <= 16 or not name.isprintable():
            raise ParamFileError(f"{source}: line {lineno}: {name!r} is not a parameter name")
        try:
            value = validate_value(value_text, None)
        except ParamValueError as exc:
            raise ParamFileError(f"{source}: line {lineno}: {name}: {exc}") from None
        if name in seen:
            raise ParamFileError(f"{source}: line {lineno}: {name} appears twice")
        seen.add(name)
        out.append(FileParam(name, value, lineno))
    if not out:
        raise ParamFileError(f"{source}: no parameters in the file")
    return out


def load_params(path: str | Path) -> list[FileParam]:
    p = Path(path).expanduser()
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParamFileError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamFileError(f"{p}: cannot read ({exc})") from None
    return parse_params(text, str(p))
