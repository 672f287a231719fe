"""The command line (``:``): an input at the bottom with completion, history and its output."""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.suggester import Suggester
from textual.widgets import Input, RichLog

from gcs_tui.cmdline import CommandError, CommandRunner, Names, complete
from gcs_tui.context import GcsContext
from gcs_tui.screens.modals import ConfirmScreen, type_into

HISTORY_MAX = 200


class CommandSuggester(Suggester):
    def __init__(self, names: Callable[[], Names]) -> None:
        super().__init__(use_cache=False, case_sensitive=True)
        self.names = names

    async def get_suggestion(self, value: str) -> str | None:
        hits = complete(value, self.names())
        return hits[0] if hits else None


class CommandLineScreen(ModalScreen[None]):
    """``:`` opens it; Enter runs the line, ↑/↓ walk the history, Tab or → completes,
    Escape closes. Output stays above the line (and results also go to the messages log)."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape", "close", "close"),
        Binding("up", "history(-1)", "previous", show=False),
        Binding("down", "history(1)", "next", show=False),
        Binding("tab", "complete", "complete", show=False, priority=True),
    ]
    DEFAULT_CSS = """
    CommandLineScreen { align: left bottom; background: $background 40%; }
    CommandLineScreen #cmdbox { height: auto; max-height: 60%; width: 100%; dock: bottom;
                                background: $surface; border-top: solid $primary; }
    CommandLineScreen #cmdout { height: auto; max-height: 14; min-height: 1; padding: 0 1; }
    CommandLineScreen #cmdline { border: none; height: 1; padding: 0 1; }
    """

    def __init__(self, ctx: GcsContext, app_host) -> None:
        super().__init__()
        self.ctx = ctx
        self.host = app_host
        self._pos = len(ctx.history)
        self.runner = CommandRunner(ctx, self.write, self._confirm)

    def compose(self) -> ComposeResult:
        with Vertical(id="cmdbox"):
            yield RichLog(id="cmdout", wrap=True, markup=False, max_lines=300)
            yield Input(placeholder=":  mode POSCTL · arm · takeoff 10 · param show MPC_* · help",
                        id="cmdline", suggester=CommandSuggester(self._names),
                        select_on_focus=False)  # fmt: skip (modals.type_into)

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def _names(self) -> Names:
        from gcs_tui.modes import PX4_SELECTABLE, decode_mode

        v = self.ctx.view()
        modes = list(self.host.mode_names(v))
        for m in v.available_modes:  # the names the heartbeat decodes to complete too
            decoded = decode_mode(v.autopilot or 0, v.mav_type or 0, 1, m.custom_mode)
            if not decoded.startswith("MODE(") and decoded not in modes:
                modes.append(decoded)
        if v.autopilot == 12:  # PX4: its classic names always work (DO_SET_MODE encoding)
            modes += [m for m in PX4_SELECTABLE if m not in modes]
        return Names(tuple(modes), tuple(sorted(self.ctx.store.params())))

    def write(self, text: str) -> None:
        """Output for the pilot (safe from any thread the app's callbacks run on)."""
        if not self.is_mounted:
            return
        log = self.query_one(RichLog)
        for line in text.splitlines() or [""]:
            style = "red" if line.startswith("✗") else ""
            log.write(Text(line, style=style))

    def _confirm(self, question: str, yes_label: str, on_yes: Callable[[], None]) -> None:
        self.app.push_screen(ConfirmScreen(question, yes_label), lambda yes: yes and on_yes())

    def on_input_submitted(self, event: Input.Submitted) -> None:
        line = event.value.strip()
        event.input.value = ""
        if not line:
            return
        hist = self.ctx.history
        if not hist or hist[-1] != line:
            hist.append(line)
            del hist[:-HISTORY_MAX]
        self._pos = len(hist)
        self.write(f": {line}")
        try:
            self.runner.run(line)
        except CommandError as exc:
            self.write(f"✗ {exc}")

    def action_history(self, step: int) -> None:
        hist = self.ctx.history
        if not hist:
            return
        self._pos = max(0, min(len(hist), self._pos + step))
        inp = self.query_one(Input)
        inp.value = hist[self._pos] if self._pos < len(hist) else ""
        inp.cursor_position = len(inp.value)

    def action_complete(self) -> None:
        inp = self.query_one(Input)
        hits = complete(inp.value, self._names())
        if len(hits) == 1 or (hits and inp.value == ""):
            inp.value = hits[0] + ("" if hits[0].endswith("/") else " ")
        elif hits:
            common = _common_prefix(hits)
            if len(common) > len(inp.value):
                inp.value = common
            else:
                self.write("  ".join(h.split(" ")[-1] for h in hits[:30]))
        inp.cursor_position = len(inp.value)

    def action_close(self) -> None:
        self.dismiss(None)

    def on_key(self, event: events.Key) -> None:
        type_into(self.query_one(Input), event)


def _common_prefix(words: list[str]) -> str:
    first, last = min(words), max(words)
    n = 0
    while n < min(len(first), len(last)) and first[n] == last[n]:
        n += 1
    return first[:n]
