"""Modal dialogs: confirm, prompt with validation, mode menu, help."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

from rich.text import Text
from textual import events
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.suggester import Suggester
from textual.widgets import Button, Input, Label, Markdown, OptionList, Static
from textual.widgets.option_list import Option

MODAL_CSS = """
ConfirmScreen, PromptScreen, ModeScreen, HelpScreen { align: center middle; }
#dialog { width: 64; max-width: 100%; height: auto; max-height: 90%; border: thick $warning;
          background: $surface;
          padding: 1 2; }
#dialog.help { width: 100%; max-width: 96; height: 100%; max-height: 100%;
               border: thick $primary; padding: 0 1; }
#dialog Label { width: 100%; margin-bottom: 1; }
#dialog .error { color: $error; height: auto; }
#dialog Horizontal { height: auto; }
#buttons { height: auto; width: 100%; align-horizontal: right; }
#buttons Button { margin-left: 2; min-width: 14; }
"""


class ConfirmScreen(ModalScreen[bool]):
    """Yes/no question about a destructive action. Both buttons are always drawn side by side
    and **Cancel has the focus**, so Enter (or a stray key) never means yes: only ``y`` or a
    click on the red button does; ``n``/Escape/Enter cancel."""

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
            with Horizontal(id="buttons"):
                yield Button("Cancel (n)", variant="primary", id="no")
                yield Button(f"{self.yes_label} (y)", variant="error", id="yes")

    def on_mount(self) -> None:
        self.query_one("#no", Button).focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class PathSuggester(Suggester):
    """Completes a file path as you type (→ or Tab accepts), preferring ``suffixes``."""

    def __init__(self, suffixes: tuple[str, ...] = ()) -> None:
        super().__init__(use_cache=False, case_sensitive=True)
        self.suffixes = suffixes

    async def get_suggestion(self, value: str) -> str | None:
        return complete_path(value, self.suffixes)


def complete_path(value: str, suffixes: tuple[str, ...] = ()) -> str | None:
    """The first existing path that extends ``value`` (directories get a trailing '/')."""
    if not value:
        return None
    base = Path(value).expanduser()
    folder, stem = (base, "") if value.endswith("/") else (base.parent, base.name)
    try:
        names = sorted(p.name for p in folder.iterdir() if p.name.startswith(stem))
    except OSError:
        return None
    names = [n for n in names if not n.startswith(".") or stem.startswith(".")]
    if not names:
        return None
    preferred = [n for n in names if n.endswith(suffixes)] if suffixes else []
    name = (preferred or names)[0]
    head = value if value.endswith("/") else value[: len(value) - len(stem)]
    full = head + name
    if (folder / name).is_dir():
        full += "/"
    return full if full != value else None


def type_into(inp: Input, event: events.Key) -> None:
    """A printable key that reached a dialog's screen and not its input (typed before the input
    had the focus, or handed to the dialog by the app because it was typed just before the
    dialog opened: ``GcsApp.on_event``) goes into the input as the input takes a key itself:
    it replaces the selection (the dialog's initial value) or is inserted at the cursor. The
    input stops every printable key it gets, so one that arrives here was never typed into it.
    The input must have ``select_on_focus`` off: its Focus event can come after this key, and
    would then select it for the next key to replace (": m o d e" became "ode")."""
    if not (event.is_printable and event.character):
        return
    event.stop()
    inp.focus()
    selection = inp.selection
    if selection.is_empty:
        inp.insert_text_at_cursor(event.character)
    else:
        inp.replace(event.character, *selection)


class PromptScreen(ModalScreen[str | None]):
    """One line of input; ``check`` returns an error text (shown, input kept) or ''.

    The initial value is selected, so typing replaces it and Enter accepts it. A key typed
    before the input has the focus (right after the dialog opened) is not lost: the dialog
    forwards it to the input. An empty line is never accepted."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape", "cancel", "cancel")]
    DEFAULT_CSS = MODAL_CSS

    def __init__(
        self,
        question: str,
        value: str = "",
        check: Callable[[str], str] | None = None,
        suggester: Suggester | None = None,
        details: str = "",
    ) -> None:
        super().__init__()
        self.question = question
        self.value = value
        self.check = check
        self.suggester = suggester
        self.details = details

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(Text(self.question))
            if self.details:
                yield Static(Text(self.details, style="grey70"), id="details")
            # select_on_focus off: the Focus event may come after a handed-on key (type_into) and
            # would select it for the next key to replace; on_mount selects the initial value.
            yield Input(value=self.value, id="answer", suggester=self.suggester,
                        select_on_focus=False)  # fmt: skip
            yield Static("", classes="error", id="error")
            hint = "Enter accepts, Escape cancels"
            if self.suggester is not None:
                hint += ", → completes"
            yield Label(f"[$text-muted]{hint}[/]")

    def on_mount(self) -> None:
        inp = self.query_one(Input)
        inp.focus()
        inp.select_all()

    def on_key(self, event: events.Key) -> None:
        type_into(self.query_one(Input), event)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        text = event.value
        problem = self.check(text) if self.check else ""
        if not problem and not text.strip():
            problem = "type a value (Escape cancels)"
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

    def __init__(
        self, modes: tuple[str, ...], current: str, labels: dict[str, str] | None = None
    ) -> None:
        super().__init__()
        self.modes = modes
        self.current = current
        self.labels = labels or {}

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Label(f"Flight mode (now {self.current}); Enter selects, Escape cancels")
            yield OptionList(*[Option(self.labels.get(m, m), id=m) for m in self.modes], id="modes")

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

Screens: `1` dashboard · `2` internals · `3` parameters · `4` mission · `5` offboard ·
`6` map · `7` virtual sticks. `Esc` closes a dialog; the mouse works too.

## Flight actions (any screen)
- `a` arm · `D` disarm (asks first in the air, then forces) · `m` flight-mode menu
- `t` take off to an altitude · `l` land · `r` return to launch · `h` hold (loiter)
- `:` command line · `?` this help (↑/↓ scroll) · `q` quit (asks while armed) · `Ctrl-C` quit

Dialogs that do something destructive (force disarm, quit while armed, clear the mission) have
**Cancel** focused: Enter cancels; only `y` or a click on the red button confirms.

## Command line (:)
`mode POSCTL` · `arm` · `disarm [force]` · `takeoff 10` · `land` · `rtl` · `hold` ·
`param set NAME VALUE` · `param show PATTERN` · `param fetch` · `wp load FILE` · `wp set N` ·
`wp list` · `wp start|pause|continue` · `speed M_S` · `goto LAT LON [ALT]` ·
`long CMD p1..p7` · `rate MSG HZ` · `reboot` · `help`.
Tab or → completes (verbs, modes, parameter and message names, file paths); ↑/↓ history.

## Parameters (3)
`/` filter, `Enter` edit the selected parameter (checked against the vehicle's published range
before sending; the vehicle's echoed value is shown, and its reason when it refused), `R` reload
all, `s` save to a file, `o` load a file and send the values that differ.

## Mission (4)
`d` download, `u` upload a QGroundControl `.plan` or WPL file (→ completes the path), `c` clear,
`s` start (AUTO.MISSION), `p` pause, `P` continue, `v` change speed, `g` make an item current.
`▶` marks the current item, `✓` the reached ones.

## Offboard (5)
`←/→` roll −/+1°, `↑/↓` pitch +/−1° (nose up/down), `[`/`]` yaw −/+5°, `+`/`-` thrust,
`0` level, `e` type a setpoint, `Space` start/stop streaming SET_ATTITUDE_TARGET at 20 Hz,
`o` stream and switch to OFFBOARD. Streaming stops when you leave the screen or the link drops;
after a vehicle restart the old setpoint is forgotten.

## Map (6)
Click a point or move `+` with the arrows, then `g`/Enter: go there (DO_REPOSITION).
`+`/`-` zoom, `f` fit all, `c` follow the vehicle, `d` download mission, geofence and rally.

## Virtual sticks (7)
`Space` start/stop MANUAL_CONTROL at 25 Hz, arrows roll/pitch, `[`/`]` yaw, `+`/`-` throttle
(0.5 holds altitude in ALTCTL/POSCTL), `0` centre, `<`/`>` stick gain. Sticks spring back to
centre when a key is released; streaming stops on leaving the screen, focus loss, link loss.

## Internals (2)
Every NAMED_VALUE_FLOAT / DEBUG_VECT the vehicle sends, grouped by name prefix.
`+`/`-` lengthen/shorten the plotted window. DEBUG_VECT is raised to 20 Hz while shown.

## Alerts
The terminal bell rings for LINK LOST, a vehicle restart, failsafe messages and low battery.
"""


class HelpScreen(ModalScreen[None]):
    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape,question_mark,q", "close", "close")]
    DEFAULT_CSS = MODAL_CSS

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="dialog", classes="help"):
            yield Markdown(HELP)

    def action_close(self) -> None:
        self.dismiss(None)
