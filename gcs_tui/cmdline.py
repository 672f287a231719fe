"""The command line (``:``): what MAVProxy users type, on the ground station's own link.

Parsing and completion are pure (text in, words out), so they are tested without a terminal;
:class:`CommandRunner` turns a parsed line into link transactions through the screen context.

    mode POSCTL            arm / disarm [force]      takeoff 10       land / rtl / hold
    param set NAME VALUE   param show PATTERN        param fetch
    wp load FILE           wp set N                  wp list          wp start / pause / continue
    speed M_S              goto LAT LON [ALT_AMSL]   long CMD p1 .. p7
    rate MSG HZ            reboot                    help
"""

from __future__ import annotations

import fnmatch
import math
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from gcs_tui import commands as cmd
from gcs_tui.mav import cmd_names, cmd_number, msg_id, msg_names
from gcs_tui.missions import MissionFileError, load_mission_file
from gcs_tui.params import ParamValueError, validate_value
from gcs_tui.screens.modals import complete_path

if TYPE_CHECKING:
    from gcs_tui.context import GcsContext

VERBS = {
    "mode": "mode NAME: switch flight mode",
    "arm": "arm: arm the motors",
    "disarm": "disarm [force]: disarm (force: even in the air)",
    "takeoff": "takeoff ALT: take off to ALT metres above home",
    "land": "land: land here",
    "rtl": "rtl: return to launch",
    "hold": "hold: hold position (loiter)",
    "param": "param set NAME VALUE | param show PATTERN | param fetch",
    "wp": "wp load FILE | wp set N | wp list | wp start | wp pause | wp continue",
    "speed": "speed M_S: mission and reposition ground speed",
    "goto": "goto LAT LON [ALT_AMSL]: fly there and hold (DO_REPOSITION)",
    "long": "long CMD [p1 .. p7]: any COMMAND_LONG (name or number)",
    "rate": "rate MSG HZ: stream MSG at HZ (0 = default rate, -1 = off)",
    "reboot": "reboot: restart the autopilot",
    "help": "help [VERB]: this list",
}
SUBVERBS = {"param": ("set", "show", "fetch"), "wp": ("load", "set", "list", "start", "pause",
                                                       "continue")}  # fmt: skip


class CommandError(ValueError):
    """A line that cannot be run; the message says what was expected."""


@dataclass(frozen=True)
class Names:
    """What completion may offer beyond the verbs: this vehicle's modes and parameters."""

    modes: tuple[str, ...] = ()
    params: tuple[str, ...] = ()


def split(line: str) -> list[str]:
    try:
        return shlex.split(line)
    except ValueError as exc:
        raise CommandError(f"cannot read the line: {exc}") from None


def complete(line: str, names: Names) -> list[str]:
    """Whole-line completions of ``line`` (what the input shows greyed after the cursor)."""
    words = line.split(" ")
    head, last = words[:-1], words[-1]
    prefix = " ".join(head) + (" " if head else "")
    if not head:
        options: list[str] = list(VERBS)
    else:
        verb = head[0].lower()
        if len(head) == 1 and verb in SUBVERBS:
            options = list(SUBVERBS[verb])
        elif verb == "mode" and len(head) == 1:
            options = list(names.modes)
        elif verb == "param" and len(head) == 2 and head[1] in ("set", "show"):
            options = list(names.params)
        elif verb == "wp" and len(head) == 2 and head[1] == "load":
            done = complete_path(last, (".plan", ".waypoints", ".txt"))
            return [prefix + done] if done else []
        elif verb == "long" and len(head) == 1:
            options = cmd_names()
        elif verb == "rate" and len(head) == 1:
            options = msg_names()
        else:
            return []
    up = last.upper()
    hits = [o for o in options if o.upper().startswith(up) and o.upper() != up]
    return [prefix + h for h in hits]


def _float(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise CommandError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise CommandError(f"{what}: must be a finite number")
    return v


class CommandRunner:
    """Runs command lines through the context; ``out`` receives text for the pilot."""

    def __init__(self, ctx: GcsContext, out: Callable[[str], None], confirm=None) -> None:
        self.ctx = ctx
        self.out = out
        self.confirm = confirm  # confirm(question, yes_label, on_yes) for dangerous lines

    def run(self, line: str) -> None:
        words = split(line.strip())
        if not words:
            return
        verb, args = words[0].lower(), words[1:]
        handler = getattr(self, f"_do_{verb}", None)
        if handler is None:
            raise CommandError(f"unknown command {verb!r}; type help")
        handler(args)

    # ---------------------------------------------------------------------------- helpers
    def _client(self):
        c = self.ctx.client
        if c is None:
            raise CommandError(self.ctx.link_error or self.ctx.offline_reason)
        return c

    def _txn(self, label: str, work, done: Callable | None = None) -> None:
        def ok(result) -> None:
            self.out(f"{label}: done" if done is None else done(result))

        self.ctx.run_txn(label, work, ok, quiet=True, on_error=lambda e: self.out(f"✗ {e}"))

    @staticmethod
    def _need(args: list[str], n: int, usage: str) -> None:
        if len(args) != n:
            raise CommandError(f"usage: {usage}")

    # ---------------------------------------------------------------------------- verbs
    def _do_help(self, args: list[str]) -> None:
        if args and args[0] in VERBS:
            self.out(VERBS[args[0]])
            return
        for text in VERBS.values():
            self.out(text)

    def _do_mode(self, args: list[str]) -> None:
        self._need(args, 1, "mode NAME")
        self._client()
        self.ctx.set_mode(args[0].upper())

    def _do_arm(self, args: list[str]) -> None:
        self._need(args, 0, "arm")
        c = self._client()
        self._txn("arm", c.commands.arm)

    def _do_disarm(self, args: list[str]) -> None:
        c = self._client()
        force = args == ["force"]
        if args and not force:
            raise CommandError("usage: disarm [force]")
        if force and self.confirm is not None:
            self.confirm(
                "Force disarm: the motors stop even in the air. Force disarm?",
                "Force disarm",
                lambda: self._txn("force disarm", lambda: c.commands.disarm(force=True)),
            )
            return
        self._txn("disarm", c.commands.disarm)

    def _do_takeoff(self, args: list[str]) -> None:
        self._need(args, 1, "takeoff ALT")
        alt = _float(args[0], "takeoff")
        if not 0.5 <= alt <= 500:
            raise CommandError("takeoff: altitude above home must be 0.5-500 m")
        c = self._client()
        self._txn(f"takeoff to {alt:g} m", lambda: c.commands.takeoff(alt))

    def _do_land(self, args: list[str]) -> None:
        self._txn("land", self._client().commands.land)

    def _do_rtl(self, args: list[str]) -> None:
        self._txn("return to launch", self._client().commands.rtl)

    def _do_hold(self, args: list[str]) -> None:
        self._txn("hold", self._client().commands.hold)

    def _do_param(self, args: list[str]) -> None:
        if not args:
            raise CommandError("usage: " + VERBS["param"])
        sub, rest = args[0].lower(), args[1:]
        store = self.ctx.store
        if sub == "show":
            self._need(rest, 1, "param show PATTERN")
            pattern = rest[0].upper()
            if not any(ch in pattern for ch in "*?["):
                pattern = f"*{pattern}*"
            hits = [e for n, e in sorted(store.params().items()) if fnmatch.fnmatchcase(n, pattern)]
            if not hits:
                self.out(f"no parameter matches {rest[0]!r}" + ("" if store.params() else
                         " (none downloaded yet: param fetch)"))  # fmt: skip
            for e in hits[:40]:
                self.out(f"{e.name:<16} {e.value:.7g}")
            if len(hits) > 40:
                self.out(f"… and {len(hits) - 40} more")
            return
        if sub == "set":
            self._need(rest, 2, "param set NAME VALUE")
            name = rest[0].upper()
            entry = store.param(name)
            if entry is None and store.params():
                raise CommandError(f"param set: the vehicle has no parameter {name}")
            try:
                value = validate_value(rest[1], entry)
            except ParamValueError as exc:
                raise CommandError(f"param set {name}: {exc}") from None
            c = self._client()

            def said(res) -> str:
                if res.accepted:
                    return f"{name} = {res.echoed:.7g} (confirmed by the vehicle)"
                why = f": {res.reason}" if res.reason else ""
                return f"✗ {name}: REFUSED, the vehicle kept {res.echoed:.7g}{why}"

            self._txn(f"param set {name}", lambda: c.params.set(name, value), said)
            return
        if sub == "fetch":
            c = self._client()
            self._txn("param fetch", c.params.fetch, lambda n: f"{n} parameters downloaded")
            return
        raise CommandError("usage: " + VERBS["param"])

    def _do_wp(self, args: list[str]) -> None:
        if not args:
            raise CommandError("usage: " + VERBS["wp"])
        sub, rest = args[0].lower(), args[1:]
        c = self._client()
        if sub == "load":
            self._need(rest, 1, "wp load FILE")
            try:
                items = load_mission_file(rest[0])
            except MissionFileError as exc:
                raise CommandError(str(exc)) from None

            def work():
                c.mission.upload(items)
                return c.mission.download()

            name = Path(rest[0]).name
            self._txn(
                f"wp load {name}",
                work,
                lambda back: f"uploaded {len(items)} items; the vehicle holds {len(back)}",
            )
        elif sub == "set":
            self._need(rest, 1, "wp set N")
            if not rest[0].isdigit():
                raise CommandError("wp set: N is an item number (0, 1, …)")
            seq = int(rest[0])
            self._txn(f"wp set {seq}", lambda: c.mission.set_current(seq),
                      lambda _: f"item {seq} is now current")  # fmt: skip
        elif sub == "list":

            def show(items) -> str:
                lines = [f"{it.seq:>3} {it.name:<14} {it.lat_deg:.6f} {it.lon_deg:.6f} "
                         f"{it.z:.1f} m" for it in items]  # fmt: skip
                return "\n".join(lines) or "the vehicle holds no mission"

            self._txn("wp list", c.mission.download, show)
        elif sub == "start":
            self.ctx.set_mode("AUTO.MISSION")
        elif sub in ("pause", "continue"):
            pause = sub == "pause"
            self._txn(f"mission {sub}", lambda: c.commands.pause_continue(pause))
        else:
            raise CommandError("usage: " + VERBS["wp"])

    def _do_speed(self, args: list[str]) -> None:
        self._need(args, 1, "speed M_S")
        speed = _float(args[0], "speed")
        c = self._client()
        self._txn(f"speed {speed:g} m/s", lambda: c.commands.change_speed(speed))

    def _do_goto(self, args: list[str]) -> None:
        if len(args) not in (2, 3):
            raise CommandError("usage: goto LAT LON [ALT_AMSL]")
        lat, lon = _float(args[0], "goto lat"), _float(args[1], "goto lon")
        alt = _float(args[2], "goto alt") if len(args) == 3 else None
        c = self._client()
        self._txn("go here", lambda: c.commands.reposition(lat, lon, alt))

    def _do_long(self, args: list[str]) -> None:
        if not 1 <= len(args) <= 8:
            raise CommandError("usage: long CMD [p1 .. p7]")
        number = cmd_number(args[0])
        if number is None:
            raise CommandError(f"long: no MAV_CMD named {args[0]!r}")
        params = tuple(_float(a, f"long p{i + 1}") for i, a in enumerate(args[1:]))
        c = self._client()
        name = cmd.command_name(number)

        def work():
            c.commands.checked(number, params, name)

        self._txn(f"long {name}", work, lambda _: f"{name}: ACCEPTED")

    def _do_rate(self, args: list[str]) -> None:
        self._need(args, 2, "rate MSG HZ")
        mid = int(args[0]) if args[0].isdigit() else msg_id(args[0])
        if mid is None:
            raise CommandError(f"rate: no message named {args[0]!r}")
        hz = _float(args[1], "rate")
        c = self._client()
        self._txn(f"rate {args[0].upper()} {hz:g} Hz",
                  lambda: c.commands.set_message_interval(mid, hz))  # fmt: skip

    def _do_reboot(self, args: list[str]) -> None:
        c = self._client()
        if self.confirm is not None:
            self.confirm("Reboot the autopilot? The link drops while it restarts.", "Reboot",
                         lambda: self._txn("reboot", c.commands.reboot))  # fmt: skip
            return
        self._txn("reboot", c.commands.reboot)
