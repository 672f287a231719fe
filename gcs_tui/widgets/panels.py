"""The dashboard's panels. Each takes a VehicleView (or store windows) and draws text."""

from __future__ import annotations

from rich.text import Text
from textual.markup import escape as escape_markup
from textual.widgets import Static

from gcs_tui.geo import distance_m, fmt_distance, fmt_duration
from gcs_tui.store import GPS_FIX, LANDED_STATES, SEVERITY_NAMES, LogLine, VehicleView
from gcs_tui.widgets.braille import Trace, render_plot
from gcs_tui.widgets.horizon import render_horizon
from gcs_tui.widgets.lines import LinesWidget

AUTOPILOTS = {0: "generic", 3: "ArduPilot", 12: "PX4", 8: "none"}
MAV_TYPES = {
    1: "fixed wing",
    2: "quadrotor",
    13: "hexarotor",
    14: "octorotor",
    15: "tricopter",
    4: "helicopter",
    10: "ground rover",
    11: "boat",
    6: "GCS",
}
SEVERITY_STYLE = {
    0: "bold white on red",
    1: "bold white on red",
    2: "bold red",
    3: "red",
    4: "yellow",
    5: "cyan",
    6: "white",
    7: "grey50",
}
# Hex, so the same names work in Rich styles and in Textual markup (border legends).
SERIES_COLORS = ("#00d7d7", "#ff5fff", "#ffd75f", "#5fd75f", "#ff5f5f", "#5f87ff", "#e4e4e4")


def _num(v: float | None, fmt: str, unit: str = "") -> str:
    return "—" if v is None else f"{format(v, fmt)}{unit}"


class LinkPanel(Static):
    """Connection string, heartbeat age, packet rate, drops and bad frames."""

    DEFAULT_CSS = "LinkPanel { border: round $primary; border-title-color: $text; padding: 0 1; }"

    def __init__(self, connection: str, compact: bool = False, **kw) -> None:
        super().__init__(**kw)
        self.connection = connection
        self.compact = compact
        self.border_title = "Link"

    def show(self, v: VehicleView, error: str = "") -> None:
        if self.compact:
            self._show_line(v, error)
            return
        t = Text()
        t.append(self.connection + "\n", style="bold")
        if error:
            t.append(error, style="bold red")
            self.update(t, layout=False)
            return
        if v.system_id is None:
            t.append("waiting for a vehicle heartbeat…\n", style="yellow")
        else:
            ap = AUTOPILOTS.get(v.autopilot or 0, f"autopilot {v.autopilot}")
            kind = MAV_TYPES.get(v.mav_type or 0, f"type {v.mav_type}")
            t.append(f"vehicle {v.system_id}/{v.component_id}  {ap} {kind}\n")
        age = v.heartbeat_age_s
        if age is None:
            t.append("heartbeat —\n", style="grey50")
        else:
            style = "green" if v.connected else "bold red"
            t.append("heartbeat ", style="default")
            t.append(f"{age:4.1f} s ago ", style=style)
            t.append("●\n" if v.connected else "LOST\n", style=style)
        t.append(f"{v.packet_rate_hz:5.0f} msg/s  ")
        t.append(f"lost {v.lost}", style="yellow" if v.lost else "default")
        t.append("  ")
        t.append(f"bad {v.bad_data}", style="red" if v.bad_data else "default")
        self.update(t, layout=False)

    def _show_line(self, v: VehicleView, error: str) -> None:
        """The same facts on one line, for narrow terminals."""
        t = Text(self.connection, style="bold")
        if error:
            t.append(f"  {error}", style="bold red")
        elif v.system_id is None:
            t.append("  waiting for a vehicle heartbeat…", style="yellow")
        else:
            ap = AUTOPILOTS.get(v.autopilot or 0, f"autopilot {v.autopilot}")
            t.append(f"  vehicle {v.system_id} {ap}  ")
            age = v.heartbeat_age_s or 0.0
            t.append(f"hb {age:.1f} s", style="green" if v.connected else "bold red")
            t.append(f"  {v.packet_rate_hz:.0f} msg/s  lost {v.lost}  bad {v.bad_data}")
        self.update(t, layout=False)


class VehiclePanel(Static):
    """Armed state, mode, landed state, battery, GPS and the prearm verdict with reasons."""

    DEFAULT_CSS = "VehiclePanel { border: round $primary; padding: 0 1; }"

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.border_title = "Vehicle"

    def show(self, v: VehicleView) -> None:
        t = Text()
        if v.system_id is None:
            t.append("no vehicle", style="grey50")
            self.update(t, layout=False)
            return
        if v.stale:
            t.append(" STALE ", style="bold white on grey30")
            t.append(f" last: {'ARMED' if v.armed else 'disarmed'} {v.mode}\n", style="grey50")
        elif v.armed:
            t.append(" ARMED ", style="bold white on red")
            t.append(f"  {v.mode}\n", style="bold cyan")
        else:
            t.append(" DISARMED ", style="bold black on green")
            t.append(f"  {v.mode}\n", style="bold cyan")
        landed = LANDED_STATES.get(v.landed_state, "—") if v.landed_state is not None else "—"
        home = None
        if None not in (v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg):
            home = distance_m(v.lat_deg, v.lon_deg, v.home_lat_deg, v.home_lon_deg)
        t.append(f"{landed}  ")
        t.append(f"⏱ {fmt_duration(v.flight_time_s)}  ⌂ {fmt_distance(home)}\n", style="grey70")
        t.append("battery ")
        pct = v.battery_pct
        bstyle = (
            "red"
            if pct is not None and pct < 20
            else "yellow"
            if pct is not None and pct < 40
            else "green"
        )
        t.append(_num(v.battery_v, ".2f", " V"), style=bstyle)
        t.append(f"  {_num(pct, '.0f', ' %')}\n", style=bstyle)
        fix = GPS_FIX.get(v.gps_fix, str(v.gps_fix)) if v.gps_fix is not None else "—"
        gstyle = "green" if (v.gps_fix or 0) >= 3 else "yellow"
        t.append("GPS ")
        t.append(fix, style=gstyle)
        t.append(f"  {_num(v.gps_sats, 'd')} sats\n")
        if v.prearm_ok is True and not v.armed:
            t.append("ready to arm ✓", style="green")
        elif v.prearm_ok is False:
            t.append("NOT READY", style="bold red")
        for reason in v.prearm_reasons[-2:]:
            t.append(f"\n{reason}", style="yellow")
        if v.stale:
            t = stale(t)  # nothing here is live: no green "ready", no red "ARMED"
        self.update(t, layout=False)


class AttitudePanel(Static):
    """Attitude against setpoints (degrees), altitude, speeds and position."""

    DEFAULT_CSS = "AttitudePanel { border: round $primary; padding: 0 1; }"

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.border_title = "Attitude"
        self._last: tuple = ()

    def show(self, v: VehicleView) -> None:
        rows = [
            ("", "actual", "setpoint", "rate"),
            (
                "roll",
                _num(v.roll_deg, "+.1f", "°"),
                _num(v.roll_sp_deg, "+.1f", "°"),
                _num(v.rollspeed_dps, "+.0f", "°/s"),
            ),
            (
                "pitch",
                _num(v.pitch_deg, "+.1f", "°"),
                _num(v.pitch_sp_deg, "+.1f", "°"),
                _num(v.pitchspeed_dps, "+.0f", "°/s"),
            ),
            (
                "yaw",
                _num(v.yaw_deg, "+.1f", "°"),
                _num(v.yaw_sp_deg, "+.1f", "°"),
                _num(v.yawspeed_dps, "+.0f", "°/s"),
            ),
            ("alt", _num(v.alt_m, ".2f", " m"), "vs", _num(v.climb_m_s, "+.2f", " m/s")),
        ]
        pos = "—"
        if v.north_m is not None and v.east_m is not None:
            fmt = "+.1f" if max(abs(v.north_m), abs(v.east_m)) < 10 else "+.0f"
            pos = f"N{v.north_m:{fmt}} E{v.east_m:{fmt}}"  # fits its 13 columns
        rows.append(("gs", _num(v.groundspeed_m_s, ".2f", " m/s"), "pos", pos))
        if v.lat_deg is not None and v.lon_deg is not None:
            rows.append(("lat/lon", f"{v.lat_deg:.6f}", f"{v.lon_deg:.6f}", heading(v.heading_deg)))
        key = (*rows, v.stale)
        if key == self._last:
            return  # unchanged: no repaint
        self._last = key
        t = Text()
        for i, (label, a, b, c) in enumerate(rows):
            t.append(f"{label:<8}", style="grey62")
            t.append(f"{a:>10}", style="bold" if i else "grey62")
            setpoint = i and label in ("roll", "pitch", "yaw")  # only these columns are setpoints
            t.append(f"{b:>11}", style="magenta" if setpoint else "bold" if i else "grey62")
            t.append(f"  {c}\n" if label == "gs" else f"{c:>13}\n", style="grey62")
        if v.stale:
            t = stale(t)
        self.update(t, layout=False)


class HorizonView(LinesWidget):
    """The artificial horizon for the last attitude (and the setpoint marker)."""

    DEFAULT_CSS = "HorizonView { border: round $primary; }"

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.border_title = "Horizon"
        self._att: tuple[float | None, ...] = (None, None, None, None, None)

    def show(self, v: VehicleView) -> None:
        att = (v.roll_deg, v.pitch_deg, v.roll_sp_deg, v.pitch_sp_deg, v.yaw_deg)
        if att != self._att:
            self._att = att
            self.invalidate()

    def build(self, width: int, height: int) -> list:
        roll, pitch, rsp, psp, yaw = self._att
        return render_horizon(roll, pitch, width, height, rsp, psp, yaw)


class PlotView(LinesWidget):
    """A scrolling plot of some store series over the last ``window_s`` seconds."""

    DEFAULT_CSS = "PlotView { border: round $primary-darken-1; height: 1fr; width: 1fr; }"

    def __init__(
        self,
        title: str,
        series: list[tuple[str, str]],
        unit: str = "",
        min_span: float = 1.0,
        window_s: float = 20.0,
        reference: dict[str, float] | None = None,
        **kw,
    ) -> None:
        super().__init__(**kw)
        # with reference values (e.g. the first ones the vehicle sent), the legend also shows
        # each series' change from them in percent: how far an adaptive law has moved
        self.reference = reference
        self.title = title
        self.series = list(series)  # (store key, label)
        self.unit = unit
        self.min_span = min_span
        self.window_s = window_s
        self._data: dict = {}
        self._now = 0.0
        self.border_title = title.replace("[", "\\[")  # titles are markup: "[rad]" is text

    def feed(self, data: dict, now_s: float) -> None:
        """Store windows for this plot's series (from TelemetryStore.window) at ``now_s``."""
        self._data = data
        self._now = now_s
        parts = []  # (plain text, colour) of each series' legend
        for i, (key, label) in enumerate(self.series):
            d = data.get(key)
            last = "—" if d is None or len(d[1]) == 0 else _legend_value(d[1][-1])
            ref = None if self.reference is None else self.reference.get(key)
            if ref and d is not None and len(d[1]):
                last += f" ({(d[1][-1] - ref) / abs(ref) * 100.0:+.1f}%)"
            parts.append((f"━ {label} {last}", SERIES_COLORS[i % len(SERIES_COLORS)]))
        tail = f"{self.unit}, {self.window_s:.0f} s".lstrip(", ")
        room = max(8, self.size.width - 6) if self.size.width else 200
        # Too long for the border: drop the unit/window note, then the percentages, then
        # shorten labels, so every series keeps its value instead of an ellipsis at the end.
        texts = [t for t, _ in parts]
        if len("  ".join(texts)) + len(tail) + 2 > room:
            tail = ""
        if len("  ".join(texts)) > room:  # shorter labels (values and changes stay)
            texts = [
                t.replace(f"━ {lab} ", f"━ {lab[:4]} ", 1)
                for t, (_, lab) in zip(texts, self.series, strict=True)
            ]
        sep = "  "
        if len(sep.join(texts)) > room:  # compact: "━s0 +4.455 +2.3%"
            texts = [t.replace("━ ", "━", 1).replace(" (", " ").rstrip(")") for t in texts]
            sep = " "
        if len(sep.join(texts)) > room:  # then the changes in percent go
            texts = [t.split(" ")[0] + " " + t.split(" ")[1] for t in texts]
        legend = [f"[{c}]{escape_markup(t)}[/]" for t, (_, c) in zip(texts, parts, strict=True)]
        subtitle = sep.join(legend) + (f"  [#808080]{escape_markup(tail)}[/]" if tail else "")
        if subtitle != self.border_subtitle:
            self.border_subtitle = subtitle
        self.invalidate()

    def build(self, width: int, height: int) -> list:
        w, h = width, height
        if h <= 0:
            return []
        traces = []
        for i, (key, label) in enumerate(self.series):
            d = self._data.get(key)
            if d is not None:
                traces.append(Trace(d[0], d[1], SERIES_COLORS[i % len(SERIES_COLORS)], label))
        if not traces:
            return [[("no data yet", "grey50")]]
        t1 = self._now
        return render_plot(traces, t1 - self.window_s, t1, w, h, self.min_span, self.unit)


def stale(t: Text) -> Text:
    """``t`` greyed out (the link is lost: the numbers are old)."""
    return Text(t.plain, style="grey42")


def heading(deg: float | None) -> str:
    """0..359° (never '360°' for a heading a hair below north)."""
    if deg is None:
        return "—"
    return f"{round(deg) % 360:.0f}°"


def _legend_value(v: float) -> str:
    """A short signed number: 3 significant digits, never scientific for small noise."""
    a = abs(v)
    if a >= 1000:
        return f"{v:+.0f}"
    if a >= 10:
        return f"{v:+.1f}"
    if a >= 0.001:
        return f"{v:+.3f}"
    return f"{v:+.1e}" if a >= 1e-6 else "+0"


def format_log_line(line: LogLine, t_ref: float) -> Text:
    """One messages-log line: time, severity tag and text coloured by severity."""
    sev = max(0, min(7, line.severity))
    t = Text(f"{line.t_s - t_ref:8.1f} ", style="grey50")
    tag = {"vehicle": "", "ack": "ack ", "gcs": "gcs "}.get(line.source, "")
    t.append(f"{SEVERITY_NAMES[sev]:<6} ", style=SEVERITY_STYLE[sev])
    if tag:
        t.append(tag, style="grey62")
    t.append(line.text, style=SEVERITY_STYLE[sev])
    return t
