"""A widget that draws (text, style) runs straight into Textual strips.

Plots and the horizon change every frame and have one style run per few cells; going through
Rich ``Text`` and Textual's markup conversion cost ~70 ms a dashboard frame (measured with
benchmarks/gcs_tui_bench.py). Building Segments with cached Styles does the same in a
fraction of that, and lines are rebuilt only when the data or the size changed.
"""

from __future__ import annotations

from functools import lru_cache

from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip
from textual.widget import Widget

Run = tuple[str, str]


@lru_cache(maxsize=1024)
def style_of(spec: str) -> Style:
    """A parsed Rich style, cached (the same few dozen styles recur every frame)."""
    return Style.parse(spec) if spec else Style.null()


def to_strip(runs: list[Run]) -> Strip:
    return Strip([Segment(text, style_of(style)) for text, style in runs])


class LinesWidget(Widget):
    """Subclasses implement :meth:`build` and call :meth:`invalidate` when their data change."""

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self._strips: list[Strip] = []
        self._built_for: tuple[int, int] | None = None

    def build(self, width: int, height: int) -> list[list[Run]]:
        """The lines to show in a content area of ``width`` x ``height`` cells (base: none)."""
        return []

    def invalidate(self) -> None:
        self._built_for = None
        self.refresh()

    def render_line(self, y: int) -> Strip:
        size = (self.content_size.width, self.content_size.height)
        if self._built_for != size:
            self._strips = [to_strip(runs) for runs in self.build(*size)]
            self._built_for = size
        if 0 <= y < len(self._strips):
            return self._strips[y].extend_cell_length(size[0]).crop(0, size[0])
        return Strip.blank(size[0])
