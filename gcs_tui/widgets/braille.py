"""Line plots drawn with Unicode braille characters (2 x 4 dots per terminal cell).

Pure functions: series in, lines of (text, style) runs out, so they are testable without a
terminal and turn into Textual strips without any markup parsing (see ``widgets.lines``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Run = tuple[str, str]  # (text, Rich style string)

# Dot bit for (column 0/1, row 0..3) inside a braille cell (Unicode U+2800 block).
_BITS = np.array([[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]], dtype=np.uint8)


@dataclass(frozen=True)
class Trace:
    """One series to draw: sample times [s], values, and a Rich colour."""

    t: np.ndarray
    v: np.ndarray
    color: str
    label: str = ""


def nice_range(lo: float, hi: float, min_span: float) -> tuple[float, float]:
    """A y range holding [lo, hi], at least ``min_span`` tall, padded 8 %."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return -min_span / 2, min_span / 2
    mid = (lo + hi) / 2
    span = max(hi - lo, min_span) * 1.08
    return mid - span / 2, mid + span / 2


def rasterize(
    traces: list[Trace], t0: float, t1: float, y0: float, y1: float, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Dot bits (height, width) uint8 and colour index (height, width) int (-1 = empty).

    Each trace is resampled at every dot column inside its time span and consecutive columns
    are joined vertically, so fast changes draw as connected lines, not scattered dots.
    """
    bits = np.zeros((height, width), dtype=np.uint8)
    color = np.full((height, width), -1, dtype=np.int16)
    px_w, px_h = 2 * width, 4 * height
    if width <= 0 or height <= 0 or t1 <= t0 or y1 <= y0:
        return bits, color
    for k, tr in enumerate(traces):
        if len(tr.t) == 0:
            continue
        xs = np.arange(px_w)
        tx = t0 + (xs + 0.5) * (t1 - t0) / px_w
        inside = (tx >= tr.t[0]) & (tx <= tr.t[-1])
        if len(tr.t) == 1:
            inside = np.abs(tx - tr.t[0]) <= (t1 - t0) / px_w
        if not inside.any():
            continue
        xs = xs[inside]
        vals = np.interp(tx[inside], tr.t, tr.v) if len(tr.t) > 1 else np.full(len(xs), tr.v[0])
        ys = np.clip(np.round((y1 - vals) / (y1 - y0) * (px_h - 1)), 0, px_h - 1).astype(int)
        prev = ys[0]
        for x, y in zip(xs, ys, strict=True):
            lo, hi = (prev, y) if prev <= y else (y, prev)
            for yy in range(lo, hi + 1):
                r, c = yy // 4, x // 2
                bits[r, c] |= _BITS[x % 2, yy % 4]
                color[r, c] = k
            prev = y
    return bits, color


def render_plot(
    traces: list[Trace],
    t0: float,
    t1: float,
    width: int,
    height: int,
    min_span: float = 1.0,
    unit: str = "",
    y_range: tuple[float, float] | None = None,
) -> list[list[Run]]:
    """Plot lines: a 7-column y-axis gutter then the braille canvas, ``height`` rows."""
    gutter = 8
    cw = max(1, width - gutter)
    if y_range is None:
        lo, hi = math.inf, -math.inf
        for tr in traces:
            sel = tr.v[(tr.t >= t0) & (tr.t <= t1)] if len(tr.t) else tr.v
            if len(sel):
                lo, hi = min(lo, float(sel.min())), max(hi, float(sel.max()))
        y0, y1 = nice_range(lo, hi, min_span)
    else:
        y0, y1 = y_range
    bits, color = rasterize(traces, t0, t1, y0, y1, cw, height)
    lines: list[list[Run]] = []
    for r in range(height):
        if r == 0:
            label = _fmt(y1, y1 - y0)
        elif r == height - 1:
            label = _fmt(y0, y1 - y0)
        elif r == height // 2 and height >= 3:
            label = _fmt((y0 + y1) / 2, y1 - y0)
        else:
            label = ""
        line: list[Run] = [
            (f"{label:>{gutter - 1}}", "grey62"),
            ("│" if label == "" else "┤", "grey42"),
        ]
        run_style = ""
        run: list[str] = []
        for c in range(cw):
            b = int(bits[r, c])
            ch = chr(0x2800 + b) if b else " "
            style = traces[color[r, c]].color if b else ""
            if style != run_style and run:
                line.append(("".join(run), run_style))
                run = []
            run_style = style
            run.append(ch)
        if run:
            line.append(("".join(run), run_style))
        lines.append(line)
    return lines


def _fmt(v: float, span: float) -> str:
    """An axis label of at most 7 characters; values tiny against the span print as 0."""
    if abs(v) < 1e-3 * span:
        v = 0.0
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 0.01 or a == 0:
        return f"{v:.2f}"
    return f"{v:.0e}"  # at most 6 characters: the gutter is 7
