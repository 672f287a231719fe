"""How the controller internals a vehicle sends are grouped and labelled for plotting.

Any NAMED_VALUE_FLOAT or DEBUG_VECT is shown. Names that follow the F-Hybrid convention of
trirotor-sitl (DEBUG_VECT ``<kind>.<channel>``, docs/MAVLINK.md) get readable titles and axis
labels; everything else is grouped by name prefix (``store.internals_group``), so a PX4 or
ArduPilot vehicle that sends its own debug values still gets sensible plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gcs_tui.store import internals_group

CHANNELS = {"phi": "roll", "the": "pitch", "theta": "pitch", "psi": "yaw", "h": "altitude"}
CHANNEL_ORDER = ("phi", "the", "theta", "psi", "h")
# kind -> (title, labels of x, y, z)
KINDS = {
    "G": ("fuzzy gains", ("G_R", "G_S", "G_T")),
    "E": ("errors", ("e_mit", "e_track", "y_m")),
    "S": ("RST S", ("s0", "s1", "s2")),
    "RT": ("RST R, T", ("r0", "r1", "t0")),
    "A": ("ARST model", ("a1", "a2", "a3")),
}
KIND_ORDER = ("G", "E", "A", "S", "RT")


@dataclass(frozen=True)
class PlotGroup:
    """One plot: a key for ordering, a title and its (series name, legend label) members."""

    key: tuple
    title: str
    members: tuple[tuple[str, str], ...]
    adaptive: bool = False  # adapted coefficients: show the change from their first value


def _known(vector: str) -> tuple[str, str] | None:
    kind, dot, ch = vector.partition(".")
    if dot and kind in KINDS and ch in CHANNELS:
        return kind, ch
    return None


def plot_groups(names: list[str]) -> list[PlotGroup]:
    """Plot groups for the series ``names`` (as the store names them), in display order."""
    buckets: dict[str, list[str]] = {}
    for n in sorted(names):
        buckets.setdefault(internals_group(n), []).append(n)
    out: list[PlotGroup] = []
    for g, members in buckets.items():
        known = _known(g)
        if known is not None:
            kind, ch = known
            title, labels = KINDS[kind]
            axis = {"x": labels[0], "y": labels[1], "z": labels[2]}
            mem = tuple((m, axis.get(m[-1], m)) for m in members)
            key = (0, CHANNEL_ORDER.index(ch), KIND_ORDER.index(kind))
            if kind == "E":  # the vehicle reports errors in SI units: rad, or m for altitude
                title += " [m]" if ch == "h" else " [rad]"
            adaptive = kind in ("S", "RT", "A")
            out.append(PlotGroup(key, f"{CHANNELS[ch]}: {title}", mem, adaptive))
        else:
            mem = tuple((m, m[len(g) :].lstrip("_./:") or m) for m in members)
            out.append(PlotGroup((1, g), g, mem))
    out.sort(key=lambda p: p.key)
    return out


def summary_rows(latest: dict[str, float]) -> list[tuple[str, list[tuple[str, float]]]]:
    """Dashboard rows: per channel its fuzzy gains (or ARST model) and tracking error (in
    degrees for the angle channels, metres for altitude), then the latest values of any other
    group. RST coefficients stay on the internals screen."""
    per_channel: dict[str, list[tuple[str, float]]] = {}
    others: list[tuple[str, list[tuple[str, float]]]] = []
    for grp in plot_groups(list(latest)):
        if grp.key[0] == 1:
            others.append((grp.title, [(label, latest[n]) for n, label in grp.members]))
            continue
        kind = KIND_ORDER[grp.key[2]]
        ch = CHANNEL_ORDER[grp.key[1]]
        if kind in ("G", "A"):
            per_channel.setdefault(ch, [])[:0] = [(lb, latest[n]) for n, lb in grp.members]
        elif kind == "E":
            scale = 1.0 if ch == "h" else 180.0 / math.pi
            per_channel.setdefault(ch, []).extend(
                (lb, latest[n] * scale) for n, lb in grp.members if lb == "e_track"
            )
    rows = [(CHANNELS[ch], vals) for ch, vals in per_channel.items()]
    return rows + others
