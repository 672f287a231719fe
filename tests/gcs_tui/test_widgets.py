"""Braille plots and the horizon: pure drawing from numbers."""

import numpy as np
import pytest

from gcs_tui.widgets.braille import Trace, nice_range, rasterize, render_plot
from gcs_tui.widgets.horizon import GROUND, SKY, render_horizon


def test_constant_series_draws_one_row_of_dots():
    t = np.linspace(0.0, 10.0, 100)
    bits, color = rasterize([Trace(t, np.zeros_like(t), "cyan")], 0, 10, -1, 1, 20, 5)
    rows = np.nonzero(bits.any(axis=1))[0]
    assert list(rows) == [2]  # value 0 on [-1, 1] lies on the middle row of 5
    assert np.all(bits[2] != 0) and np.all(color[2] == 0)


def test_a_step_is_joined_by_a_vertical_line():
    t = np.array([0.0, 4.99, 5.0, 10.0])
    v = np.array([0.0, 0.0, 1.0, 1.0])
    bits, _ = rasterize([Trace(t, v, "c")], 0, 10, 0, 1, 10, 4)
    assert bits[:, 5].all() or bits[:, 4].all()  # one column carries dots in every row


def test_samples_outside_the_window_and_degenerate_ranges_draw_nothing():
    t = np.array([20.0, 30.0])
    bits, _ = rasterize([Trace(t, np.ones(2), "c")], 0, 10, 0, 2, 10, 3)
    assert not bits.any()
    bits, _ = rasterize([Trace(t, np.ones(2), "c")], 0, 0, 0, 2, 10, 3)
    assert not bits.any()


def test_render_plot_fills_exactly_its_box():
    t = np.linspace(0, 5, 50)
    lines = render_plot([Trace(t, np.sin(t), "cyan"), Trace(t, np.cos(t), "magenta")], 0, 5, 40, 6)
    assert len(lines) == 6 and all(len(plain(line)) == 40 for line in lines)
    assert plain(lines[0]).strip().startswith("1.")  # top label near the maximum


def test_nice_range_keeps_a_minimum_span():
    lo, hi = nice_range(5.0, 5.0, 2.0)
    assert hi - lo == pytest.approx(2.16) and (lo + hi) / 2 == 5.0


def plain(line) -> str:
    return "".join(text for text, _ in line)


def styles(line) -> list[str]:
    """The style of every cell of a line of (text, style) runs."""
    return [style for text, style in line for _ in text]


def _sky_ground(lines, cols):
    sky = ground = 0
    for line in lines:
        for col in cols:
            s = styles(line)[col]
            if s == f"on {SKY}":
                sky += 1
            elif s == f"on {GROUND}":
                ground += 1
    return sky, ground


def test_level_horizon_splits_sky_over_ground():
    lines = render_horizon(0.0, 0.0, 21, 10)
    sky, ground = _sky_ground(lines[:4], range(21))
    assert ground == 0 and sky > 0
    sky, ground = _sky_ground(lines[6:], range(21))
    assert sky == 0 and ground > 0


def test_roll_right_raises_the_ground_on_the_right():
    lines = render_horizon(20.0, 0.0, 41, 12)
    _, left = _sky_ground(lines, range(0, 15))
    _, right = _sky_ground(lines, range(26, 41))
    assert right > left


def test_pitch_up_moves_the_horizon_down():
    level = _sky_ground(render_horizon(0.0, 0.0, 21, 10), range(21))
    up = _sky_ground(render_horizon(0.0, 10.0, 21, 10), range(21))
    assert up[0] > level[0] and up[1] < level[1]


def test_no_attitude_draws_a_blank_box():
    lines = render_horizon(None, None, 10, 3)
    assert [plain(line) for line in lines] == [" " * 10] * 3


def test_heading_tape_centres_the_heading_and_places_cardinals_clockwise():
    from gcs_tui.widgets.horizon import heading_tape

    line = plain(heading_tape(60.0, 41))
    assert len(line) == 41 and line[18:23] == "[060]"
    e = line.index("E")  # east is 30 degrees clockwise: to the right, 10 cells at 3 deg a cell
    assert e == 20 + 10
    assert "030" in line[:18]  # 30 degrees to the left
    assert plain(heading_tape(None, 12)) == " " * 12


def test_horizon_with_heading_keeps_its_height():
    lines = render_horizon(5.0, 2.0, 30, 10, yaw_deg=45.0)
    assert len(lines) == 10 and all(len(plain(line)) == 30 for line in lines)
    assert "[045]" in plain(lines[-1])
