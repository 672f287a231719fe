"""A top-down map in the terminal: braille lines (2 x 4 dots a cell) and marker glyphs.

Pure: a :class:`MapScene` (metres north/east of a reference point) in, lines of (text, style)
runs out. North is up. Braille carries the mission path, the trail and the geofence; letters
and arrows on top mark home (H), rally points (R), mission items (their number, the current one
highlighted), the go-here cursor (+) and the vehicle (an arrow along its heading).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

Run = tuple[str, str]
EARTH_M_PER_DEG = 111_319.49
CELL_ASPECT = 2.0  # a terminal cell is about twice as tall as it is wide
_BITS = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))  # [dot col][dot row]
ARROWS = "↑↗→↘↓↙←↖"
BG = "on #101418"


def to_local(lat: float, lon: float, ref: tuple[float, float]) -> tuple[float, float]:
    """(north, east) metres of (lat, lon) from ``ref`` (equirectangular; fine below ~10 km)."""
    n = (lat - ref[0]) * EARTH_M_PER_DEG
    e = (lon - ref[1]) * EARTH_M_PER_DEG * math.cos(math.radians(ref[0]))
    return n, e


def to_global(north: float, east: float, ref: tuple[float, float]) -> tuple[float, float]:
    lat = ref[0] + north / EARTH_M_PER_DEG
    lon = ref[1] + east / (EARTH_M_PER_DEG * math.cos(math.radians(ref[0])))
    return lat, lon


@dataclass
class MapScene:
    """Everything to draw, in metres (north, east) from the reference point."""

    vehicle: tuple[float, float] | None = None
    heading_deg: float | None = None
    home: tuple[float, float] | None = None
    trail: list[tuple[float, float]] = field(default_factory=list)
    mission: list[tuple[int, float, float]] = field(default_factory=list)  # (seq, n, e)
    current_seq: int | None = None
    fence: list[list[tuple[float, float]]] = field(default_factory=list)  # closed polygons
    fence_circles: list[tuple[float, float, float]] = field(default_factory=list)  # n, e, r
    rally: list[tuple[float, float]] = field(default_factory=list)
    cursor: tuple[float, float] | None = None
    stale: bool = False


@dataclass(frozen=True)
class Viewport:
    """The map's window: centre (north, east) [m] and metres per cell column."""

    centre_n: float
    centre_e: float
    m_per_col: float
    width: int
    height: int

    @property
    def m_per_row(self) -> float:
        return self.m_per_col * CELL_ASPECT

    def cell(self, n: float, e: float) -> tuple[int, int]:
        """(row, col) of a point."""
        col = (e - self.centre_e) / self.m_per_col + self.width / 2.0
        row = (self.centre_n - n) / self.m_per_row + self.height / 2.0
        return math.floor(row), math.floor(col)

    def dot(self, n: float, e: float) -> tuple[float, float]:
        """(dot row, dot col) of a point: 4 dot rows and 2 dot columns per cell."""
        col = ((e - self.centre_e) / self.m_per_col + self.width / 2.0) * 2.0
        row = ((self.centre_n - n) / self.m_per_row + self.height / 2.0) * 4.0
        return row, col

    def point(self, row: int, col: int) -> tuple[float, float]:
        """(north, east) at the centre of cell (row, col)."""
        e = (col + 0.5 - self.width / 2.0) * self.m_per_col + self.centre_e
        n = self.centre_n - (row + 0.5 - self.height / 2.0) * self.m_per_row
        return n, e


def fit(points: list[tuple[float, float]], width: int, height: int, min_span_m: float = 40.0,
        ) -> Viewport:  # fmt: skip
    """A viewport that shows all ``points`` with a margin (at least ``min_span_m`` across)."""
    if not points:
        points = [(0.0, 0.0)]
    ns = [p[0] for p in points]
    es = [p[1] for p in points]
    cn, ce = (min(ns) + max(ns)) / 2, (min(es) + max(es)) / 2
    span_e = max(max(es) - min(es), min_span_m) * 1.2
    span_n = max(max(ns) - min(ns), min_span_m) * 1.2
    w, h = max(width, 1), max(height, 1)
    m_per_col = max(span_e / w, span_n / (h * CELL_ASPECT))
    return Viewport(cn, ce, nice_scale(m_per_col), w, h)


def nice_scale(m_per_col: float) -> float:
    """Round metres-per-column up to 1, 2 or 5 x 10^k so the scale bar reads well."""
    if m_per_col <= 0 or not math.isfinite(m_per_col):
        return 1.0
    k = 10 ** math.floor(math.log10(m_per_col))
    for f in (1, 2, 2.5, 5, 10):
        if m_per_col <= f * k:
            return f * k
    return 10 * k


class _Canvas:
    def __init__(self, vp: Viewport) -> None:
        self.vp = vp
        self.bits = [[0] * vp.width for _ in range(vp.height)]
        self.color: list[list[str]] = [[""] * vp.width for _ in range(vp.height)]
        self.glyph: dict[tuple[int, int], Run] = {}

    def dot(self, r: int, c: int, color: str) -> None:
        row, col = r // 4, c // 2
        if 0 <= row < self.vp.height and 0 <= col < self.vp.width and r >= 0 and c >= 0:
            self.bits[row][col] |= _BITS[c % 2][r % 4]
            self.color[row][col] = color

    def line(self, a: tuple[float, float], b: tuple[float, float], color: str) -> None:
        r0, c0 = self.vp.dot(*a)
        r1, c1 = self.vp.dot(*b)
        steps = int(max(abs(r1 - r0), abs(c1 - c0), 1))
        if steps > 4000:  # far off screen: clip by sampling fewer points
            steps = 4000
        for i in range(steps + 1):
            t = i / steps
            self.dot(math.floor(r0 + (r1 - r0) * t), math.floor(c0 + (c1 - c0) * t), color)

    def mark(self, p: tuple[float, float], text: str, style: str) -> None:
        row, col = self.vp.cell(*p)
        for i, ch in enumerate(text):
            if 0 <= row < self.vp.height and 0 <= col + i < self.vp.width:
                self.glyph[(row, col + i)] = (ch, style)

    def lines(self) -> list[list[Run]]:
        out = []
        for row in range(self.vp.height):
            runs: list[Run] = []
            for col in range(self.vp.width):
                g = self.glyph.get((row, col))
                if g is not None:
                    ch, style = g
                else:
                    b = self.bits[row][col]
                    ch = chr(0x2800 + b) if b else " "
                    style = f"{self.color[row][col] or 'grey50'} {BG}"
                if runs and runs[-1][1] == style:
                    runs[-1] = (runs[-1][0] + ch, style)
                else:
                    runs.append((ch, style))
            out.append(runs)
        return out


def arrow(heading_deg: float | None) -> str:
    if heading_deg is None or not math.isfinite(heading_deg):
        return "●"
    return ARROWS[round((heading_deg % 360.0) / 45.0) % 8]


def render_map(scene: MapScene, vp: Viewport) -> list[list[Run]]:
    """``vp.height`` lines of the map."""
    if vp.width < 4 or vp.height < 2:
        return [[(" " * max(vp.width, 0), BG)] for _ in range(max(vp.height, 0))]
    dim = scene.stale
    cv = _Canvas(vp)
    for poly in scene.fence:
        for a, b in zip(poly, poly[1:] + poly[:1], strict=True):
            cv.line(a, b, "#d75f5f")
    for n, e, r in scene.fence_circles:
        k = max(24, int(2 * math.pi * r / vp.m_per_col))
        pts = [(n + r * math.cos(2 * math.pi * i / k), e + r * math.sin(2 * math.pi * i / k))
               for i in range(k)]  # fmt: skip
        for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
            cv.line(a, b, "#d75f5f")
    for a, b in zip(scene.trail, scene.trail[1:], strict=False):
        cv.line(a, b, "grey42" if dim else "#5f87af")
    path = [(n, e) for _, n, e in scene.mission]
    for i, (a, b) in enumerate(itertools.pairwise(path)):
        seq_b = scene.mission[i + 1][0]
        ahead = scene.current_seq is not None and seq_b >= scene.current_seq
        cv.line(a, b, "#ffd75f" if ahead else "#8a7a3a")
    for seq, n, e in scene.mission:
        cur = seq == scene.current_seq
        cv.mark((n, e), str(seq), "bold black on #ffd75f" if cur else f"bold #ffd75f {BG}")
    for p in scene.rally:
        cv.mark(p, "R", f"bold #87d787 {BG}")
    if scene.home is not None:
        cv.mark(scene.home, "H", "bold #ffffff on #005f87")
    if scene.cursor is not None:
        cv.mark(scene.cursor, "+", f"bold #ff5fff {BG}")
    if scene.vehicle is not None:
        style = f"bold grey50 {BG}" if dim else f"bold #00ff87 {BG}"
        cv.mark(scene.vehicle, arrow(scene.heading_deg), style)
    lines = cv.lines()
    bar = scale_bar(vp.m_per_col, max(4, vp.width // 4))
    if vp.height >= 3 and len(bar) + 2 <= vp.width:
        lines[-1] = _overlay(lines[-1], 1, bar, f"#e4e4e4 {BG}")
    if vp.width >= 3:
        lines[0] = _overlay(lines[0], vp.width - 2, "N↑", f"bold #e4e4e4 {BG}")
    return lines


def scale_bar(m_per_col: float, max_cols: int) -> str:
    """'├────┤ 20 m': a bar of a round length that fits ``max_cols`` columns."""
    best = m_per_col
    for f in (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000, 10000):
        length = f * 10 ** math.floor(math.log10(max(m_per_col, 1e-3)))
        if length / m_per_col <= max_cols - 2:
            best = length
    cols = max(1, round(best / m_per_col))
    label = f"{best:g} m" if best < 1000 else f"{best / 1000:g} km"
    return "├" + "─" * max(0, cols - 2) + "┤ " + label


def _overlay(runs: list[Run], col: int, text: str, style: str) -> list[Run]:
    """``runs`` with ``text`` written over from column ``col``."""
    cells: list[Run] = [(ch, st) for t, st in runs for ch in t]
    for i, ch in enumerate(text):
        if 0 <= col + i < len(cells):
            cells[col + i] = (ch, style)
    out: list[Run] = []
    for ch, st in cells:
        if out and out[-1][1] == st:
            out[-1] = (out[-1][0] + ch, st)
        else:
            out.append((ch, st))
    return out
