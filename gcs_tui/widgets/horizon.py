"""An artificial horizon drawn with half-block characters (two square pixels per cell)."""

from __future__ import annotations

import math

Run = tuple[str, str]  # (text, Rich style string)

SKY = "#2f6fb3"
GROUND = "#8a5a2b"
LADDER = "#e8e8e8"
PITCH_RANGE_DEG = 25.0  # half the screen height spans this much pitch


def render_horizon(
    roll_deg: float | None, pitch_deg: float | None, width: int, height: int,
    roll_sp_deg: float | None = None, pitch_sp_deg: float | None = None,
    yaw_deg: float | None = None,
) -> list[list[Run]]:  # fmt: skip
    """``height`` lines of a horizon for roll/pitch in degrees (FRD: roll right positive).

    Rolling right tilts the horizon counter-clockwise on screen; pitching up moves it down.
    A magenta ``◆`` marks where the setpoint attitude puts the aircraft's nose. With
    ``yaw_deg`` the last line is a heading tape.
    """
    if yaw_deg is not None and height >= 6:
        sky = render_horizon(roll_deg, pitch_deg, width, height - 1, roll_sp_deg, pitch_sp_deg)
        return [*sky, heading_tape(yaw_deg, width)]
    if roll_deg is None or pitch_deg is None or width < 5 or height < 3:
        return [[(" " * max(width, 0), "on grey15")] for _ in range(max(height, 0))]
    phi = math.radians(roll_deg)
    px_h = 2 * height
    cx, cy = (width - 1) / 2.0, (px_h - 1) / 2.0
    k = (px_h / 2.0) / PITCH_RANGE_DEG  # pixels per degree of pitch
    s, c = math.sin(phi), math.cos(phi)

    def elevation(x: float, y: float) -> float:
        """Degrees above the horizon of screen pixel (x, y) (y grows downwards)."""
        return (-s * (x - cx) + c * -(y - cy)) / k + pitch_deg

    marks = _ladder_cells(width, height, elevation, roll_deg)
    sp = None
    if roll_sp_deg is not None and pitch_sp_deg is not None:
        dp = (pitch_sp_deg - pitch_deg) * k
        sp = (round(cx), round((cy - dp) / 2.0))
    mid_r, mid_c = height // 2, width // 2
    plane = "━━┫●┣━━"
    p0 = max(0, mid_c - len(plane) // 2)
    lines: list[list[Run]] = []
    for row in range(height):
        cells: list[Run] = []
        for col in range(width):
            top = elevation(col, 2 * row) >= 0
            bot = elevation(col, 2 * row + 1) >= 0
            ch, style = _cell(top, bot)
            bg = SKY if top else GROUND
            if (row, col) in marks:
                ch, style = marks[(row, col)], f"{LADDER} on {bg}"
            if sp is not None and (col, row) == sp:
                ch, style = "◆", f"bold magenta on {bg}"
            if row == mid_r and p0 <= col < p0 + len(plane):
                ch, style = plane[col - p0], f"bold yellow on {bg}"
            cells.append((ch, style))
        lines.append(_merge(cells))
    return lines


def _merge(cells: list[Run]) -> list[Run]:
    """Join neighbouring cells of the same style into one run."""
    out: list[Run] = []
    for ch, style in cells:
        if out and out[-1][1] == style:
            out[-1] = (out[-1][0] + ch, style)
        else:
            out.append((ch, style))
    return out


def _cell(top: bool, bot: bool) -> tuple[str, str]:
    if top and bot:
        return " ", f"on {SKY}"
    if not top and not bot:
        return " ", f"on {GROUND}"
    if top:
        return "▀", f"{SKY} on {GROUND}"
    return "▀", f"{GROUND} on {SKY}"


def _ladder_cells(
    width: int, height: int, elevation, roll_deg: float = 0.0
) -> dict[tuple[int, int], str]:
    """Cells crossed by the +-10 and +-20 degree pitch ladder rungs (short centred dashes).

    The rungs turn with the horizon: the glyph follows the rung's slope on screen (rolling right
    tilts the horizon counter-clockwise, so the rung rises to the right: ╱)."""
    marks: dict[tuple[int, int], str] = {}
    half = max(2, width // 8)
    # a cell is twice as tall as wide: the on-screen slope of a rung is tan(roll) / 2 per cell
    slope = math.tan(math.radians(max(-80.0, min(80.0, roll_deg)))) / 2.0
    glyph = "─" if abs(slope) < 0.2 else "╱" if slope > 0 else "╲"
    if abs(slope) > 2.5:
        glyph = "│"
    for row in range(height):
        for col in range(width):
            if abs(col - (width - 1) / 2) > half:
                continue
            # the cell spans pixel rows 2*row and 2*row+1: from its top edge to its bottom edge
            e_top, e_bot = elevation(col, 2 * row - 0.5), elevation(col, 2 * row + 1.5)
            for rung in (-20.0, -10.0, 10.0, 20.0):
                if e_bot < rung <= e_top:  # the rung passes through this cell
                    marks[(row, col)] = glyph
    return marks


TAPE_DEG_PER_CELL = 3.0
_CARDINAL = {0: "N", 90: "E", 180: "S", 270: "W"}


def heading_tape(yaw_deg: float | None, width: int) -> list[Run]:
    """One line of compass tape centred on ``yaw_deg`` (degrees, 0 = north, clockwise):
    a tick every 10 degrees, a label every 30, the current heading in yellow in the middle."""
    if yaw_deg is None or width < 9:
        return [(" " * max(width, 0), "on grey11")]
    cells = [" "] * width
    cx = (width - 1) // 2
    for c in range(width):
        h0 = yaw_deg + (c - cx - 0.5) * TAPE_DEG_PER_CELL
        h1 = h0 + TAPE_DEG_PER_CELL
        tick = math.floor(h1 / 10.0) * 10.0
        if h0 < tick <= h1 or (tick == h0):
            cells[c] = "·" if int(tick) % 30 else "|"
    for c in range(width):  # labels centred on the 30-degree ticks
        if cells[c] != "|":
            continue
        h = round((yaw_deg + (c - cx) * TAPE_DEG_PER_CELL) / 30.0) * 30 % 360
        label = _CARDINAL.get(h, f"{h:03d}")
        start = c - len(label) // 2
        if start >= 0 and start + len(label) <= width:
            cells[start : start + len(label)] = list(label)
    hdg = f"{round(yaw_deg) % 360:03d}"  # -0.2 is 000, never 360
    runs: list[Run] = [("".join(cells[: cx - 2]), "grey70 on grey11")]
    runs.append((f"[{hdg}]"[: width - len(runs[0][0])], "bold yellow on grey11"))
    used = sum(len(t) for t, _ in runs)
    runs.append(("".join(cells[used:]), "grey70 on grey11"))
    return runs
