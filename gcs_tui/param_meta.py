"""Parameter metadata (units, range, default, description) in the PX4 / QGroundControl form.

The vehicle publishes it as a JSON file (``parameters.json``: ``{"version": 1, "parameters":
[{"name", "type", "default", "min", "max", "units", "shortDesc", "longDesc", "group",
"decimalPlaces", "values": [{"value", "description"}]}]}``), pointed to by its general component
metadata, read over MAVLink FTP (``gcs_tui.ftp_client``). Parsing is strict about types and
lenient about missing fields: a field the vehicle does not give is shown as unknown.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

COMP_METADATA_TYPE_GENERAL = 0
COMP_METADATA_TYPE_PARAMETER = 1


class MetadataError(ValueError):
    """Metadata that cannot be read; the message says where."""


@dataclass(frozen=True)
class ParamMeta:
    name: str
    units: str = ""
    min: float | None = None
    max: float | None = None
    default: float | None = None
    short_desc: str = ""
    long_desc: str = ""
    group: str = ""
    decimal_places: int | None = None
    values: tuple[tuple[float, str], ...] = ()

    def range_text(self) -> str:
        if self.min is None and self.max is None:
            return ""
        lo = "" if self.min is None else f"{self.min:g}"
        hi = "" if self.max is None else f"{self.max:g}"
        return f"{lo}…{hi}"

    def check(self, value: float) -> str:
        """'' if ``value`` is inside the published range (and one of the values, if listed)."""
        if self.min is not None and value < self.min:
            return f"{self.name} must be at least {self.min:g} {self.units}".rstrip()
        if self.max is not None and value > self.max:
            return f"{self.name} must be at most {self.max:g} {self.units}".rstrip()
        if self.values and not any(v == value for v, _ in self.values):
            allowed = ", ".join(f"{v:g}={d}" for v, d in self.values)
            return f"{self.name} must be one of {allowed}"
        return ""

    def value_label(self, value: float) -> str:
        for v, d in self.values:
            if v == value:
                return d
        return ""


def _num(x: Any, where: str) -> float | None:
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(float(x)):
        raise MetadataError(f"{where}: not a finite number: {x!r}")
    return float(x)


def parse_parameter_metadata(text: str | bytes) -> dict[str, ParamMeta]:
    """name -> ParamMeta from a PX4-format ``parameters.json``."""
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MetadataError(f"parameter metadata is not JSON: {exc}") from None
    params = doc.get("parameters") if isinstance(doc, dict) else None
    if not isinstance(params, list):
        raise MetadataError("parameter metadata: no 'parameters' list")
    out: dict[str, ParamMeta] = {}
    for i, p in enumerate(params):
        where = f"parameter metadata entry {i}"
        if not isinstance(p, dict) or not isinstance(p.get("name"), str):
            raise MetadataError(f"{where}: no name")
        values = []
        for v in p.get("values") or ():
            if isinstance(v, dict) and "value" in v:
                values.append((_num(v["value"], where) or 0.0, str(v.get("description", ""))))
        dp = p.get("decimalPlaces")
        out[p["name"]] = ParamMeta(
            name=p["name"],
            units=str(p.get("units", "") or ""),
            min=_num(p.get("min"), where),
            max=_num(p.get("max"), where),
            default=_num(p.get("default"), where),
            short_desc=str(p.get("shortDesc", "") or ""),
            long_desc=str(p.get("longDesc", "") or ""),
            group=str(p.get("group", "") or ""),
            decimal_places=dp if isinstance(dp, int) and not isinstance(dp, bool) else None,
            values=tuple(values),
        )
    return out


def parameter_uri(general_json: str | bytes) -> str | None:
    """The parameter-metadata URI listed in a general component-metadata document."""
    try:
        doc = json.loads(general_json)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise MetadataError(f"component metadata is not JSON: {exc}") from None
    for entry in doc.get("metadataTypes", []) if isinstance(doc, dict) else []:
        if isinstance(entry, dict) and entry.get("type") == COMP_METADATA_TYPE_PARAMETER:
            uri = entry.get("uri")
            return uri if isinstance(uri, str) else None
    return None
