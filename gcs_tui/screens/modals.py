"""Modal dialogs: confirm, prompt with validation, mode menu, help."""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Markdown, OptionList, Static
from textual.widgets.option_list import Option

MODAL_CSS = """
ConfirmScreen, PromptScreen, ModeScreen, HelpScreen { align: center middle; }
#dialog { width: 64; height: auto; max-height: 90%; border: thick $warning; background: $surface;
          padding: 1 2; }
#dialog.help { width: 90; height: 90%; border: thick $primary; }
#dialog Label { width: 100%; margin-bottom: 1; }
#dialog .error { color: $error; height: auto; }
#dialog Horizontal { height: auto; }
#buttons { height: 3; align-horizontal: right; }
"""


class ConfirmScreen(ModalScreen[bool]):
    """Yes/no question; ``y``/Enter answers yes, ``n``/Escape no."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("y", "answer(True)", "yes"),
        Binding("n,escape", "answer(False)", "no"),
    ]
    DEFAULT_CSS = MODAL_CSS

    def __init__(self, question: str, yes_label: str = "Yes") -> None:
        super().__init__()
        self.question = question
        self.yes_label = yes_label

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(Text(self.question))
            with Vertical(id="buttons"):
                yield Button(f"{self.yes_label} (y)", variant="error", id="yes")
                yield Button("Cancel (n)", id="no")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class PromptScreen(ModalScreen[str | None]):
    """One line of input; ``check`` returns an error text (shown, input kept) or ''."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape", "cancel", "cancel")]
    DEFAULT_CSS = MODAL_CSS

    def __init__(
        self, question: str, value: str = "", check: Callable[[str], str] | None = None
    ) -> None:
        super().__init__()
        self.question = question
        self.value = value
        self.check = check

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(Text(self.question))
            yield Input(value=self.value, id="answer")
            yield Static("", classes="error", id="error")
            yield Label("[$text-muted]Enter to accept, Escape to cancel[/]")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        text = event.value
        problem = self.check(text) if self.check else ""
        if problem:
            self.query_one("#error", Static).update(Text(problem, style="red"))
            return
        self.dismiss(text)

    def action_cancel(self) -> None:
        self.dismiss(None)


class ModeScreen(ModalScreen[str | None]):
    """Pick a flight mode from the vehicle's list."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape", "cancel", "cancel")]
    DEFAULT_CSS = MODAL_CSS

    def __init__(self, modes: tuple[str, ...], current: str) -> None:
        super().__init__()
        self.modes = modes
        self.current = current

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(f"Flight mode (now {self.current}); Enter selects, Escape cancels")
            yield OptionList(*[Option(m, id=m) for m in self.modes], id="modes")

    def on_mount(self) -> None:
        ol = self.query_one(OptionList)
        if self.current in self.modes:
            ol.highlighted = self.modes.index(self.current)

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option.id)

    def action_cancel(self) -> None:
        self.dismiss(None)


HELP = """\
# trirotor-gcs keys

Screens: `1` dashboard · `2` F-Hybrid internals · `3` parameters · `4` mission ·
`5` offboard. `Esc` closes a dialog; the mouse works too.

## Flight actions (any screen)
- `a` arm · `D` disarm (asks first in the air, then forces) · `m` flight-mode menu
- `t` take off to an altitude · `l` land · `r` return to launch · `h` hold (loiter)
- `?` this help (↑/↓ scroll) · `q` quit (asks while armed) · `Ctrl-C` quit at once

## Parameters (3)
`/` filter, `Enter` edit the selected parameter (checked before sending; the vehicle's
echoed value is shown, and a refusal when it did not change), `R` reload all,
`s` save to a file, `o` load a file and send the values that differ.

## Mission (4)
`d` download from the vehicle, `u` upload a QGroundControl `.plan` or WPL file, `c` clear
the vehicle's mission, `s` start it (AUTO.MISSION), `g` make an item current. `▶` marks the
current item, `✓` the reached ones.

## Offboard (5)
`←/→` roll −/+1°, `↑/↓` pitch +/−1° (nose up/down), `[`/`]` yaw −/+5°, `+`/`-` thrust,
`0` level, `e` type a setpoint, `Space` start/stop streaming SET_ATTITUDE_TARGET at 20 Hz,
`o` stream and switch to OFFBOARD. Streaming stops when you leave the screen or the link drops.

## Internals (2)
Every NAMED_VALUE_FLOAT / DEBUG_VECT the vehicle sends, grouped by name prefix.
`+`/`-` lengthen/shorten the plotted window.
"""


class HelpScreen(ModalScreen[None]):
    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape,question_mark,q", "close", "close")]
    DEFAULT_CSS = MODAL_CSS

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="dialog", classes="help"):
            yield Markdown(HELP)

    def action_close(self) -> None:
        self.dismiss(None)
