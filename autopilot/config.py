"""Runtime configuration: defaults < ``--config FILE.toml`` < command-line flags.

The TOML file uses one ``[sitl]`` table with the long flag names (``out``, ``listen``,
``serial`` as lists; ``speedup`` a number or ``"max"``; ``home = "LAT,LON,ALT"`` ...), plus an
optional ``[params]`` table of parameter values applied at start (below the ``--params`` file,
which holds what clients changed).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from autopilot.geo import DEFAULT_HOME, Home
from autopilot.link_spec import LinkSpec, parse_serial, parse_udp

DEFAULT_OUTS = ("udp:127.0.0.1:14550", "udp:127.0.0.1:14540")
PRESETS = ("paper", "realistic")
CONTROLLERS = ("fhybrid", "arst", "rst", "pid")
"""In CTL_TYPE order (autopilot.control.controllers.CONTROLLER_NAMES; a test checks they agree)."""


class ConfigError(ValueError):
    """Bad configuration (file or flags); the message is meant for the user."""


@dataclass(frozen=True)
class Config:
    """Everything the runtime needs to start. Times in seconds, rates in Hz."""

    outs: tuple[LinkSpec, ...] = tuple(parse_udp(s, "out") for s in DEFAULT_OUTS)
    listens: tuple[LinkSpec, ...] = ()
    serials: tuple[LinkSpec, ...] = ()
    speedup: float | None = 1.0  # None = as fast as possible
    duration_s: float | None = None
    instance: int = 0
    sysid: int = 1
    home: Home = field(default_factory=lambda: Home(*DEFAULT_HOME))
    preset: str = "realistic"
    controller: str = "fhybrid"
    params_path: Path | None = None
    log_dir: Path | None = None
    signing_key: Path | None = None
    seed: int = 0
    sim_params_path: Path | None = None
    initial_params: tuple[tuple[str, float], ...] = ()
    quiet: bool = False
    realtime: bool = False  # ask the OS for real-time (SCHED_FIFO) priority when paced
    peer_timeout_s: float = 30.0  # a client silent this long (wall s) stops getting telemetry

    def links(self) -> list[LinkSpec]:
        """Every link with the ``--instance`` port offset (10 N) applied."""
        off = 10 * self.instance
        return [s.shifted(off) for s in (*self.outs, *self.listens, *self.serials)]

    @property
    def effective_sysid(self) -> int:
        return self.sysid + self.instance


def parse_speedup(value: object) -> float | None:
    """``1`` / ``2.5`` / ``"max"`` -> factor or None (as fast as possible)."""
    if isinstance(value, str) and value.strip().lower() in ("max", "inf", "0"):
        return None
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"speedup must be a positive number or 'max', got {value!r}") from None
    if x == 0:
        return None
    if not math.isfinite(x) or x < 0.01 or x > 10000:
        raise ConfigError(f"speedup {value!r} outside 0.01 .. 10000 (or 'max')")
    return x


def load_config_file(path: Path) -> dict:
    """Read ``--config``: returns the ``[sitl]`` table (and ``params``) as a plain dict."""
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"config file {path} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"config file {path} is invalid: {exc}") from None
    unknown = set(doc) - {"sitl", "params"}
    if unknown:
        raise ConfigError(f"config file {path}: unknown table(s) {sorted(unknown)}")
    out = dict(doc.get("sitl", {}))
    params = doc.get("params", {})
    if not isinstance(params, dict):
        raise ConfigError(f"config file {path}: [params] must be a table")
    out["_params"] = params
    return out


_KEYS = {
    "out",
    "listen",
    "serial",
    "speedup",
    "duration",
    "instance",
    "sysid",
    "home",
    "preset",
    "controller",
    "params",
    "log",
    "signing_key",
    "seed",
    "sim_params",
    "quiet",
    "realtime",
    "peer_timeout",
}


def build_config(values: dict, base: Config | None = None) -> Config:
    """Apply a dict of option values (file or flags, long names) on top of ``base``."""
    cfg = base or Config()
    unknown = set(values) - _KEYS - {"_params"}
    if unknown:
        raise ConfigError(f"unknown option(s): {', '.join(sorted(unknown))}")
    kw: dict = {}
    try:
        if values.get("out") is not None:
            kw["outs"] = tuple(parse_udp(s, "out") for s in _as_list(values["out"]))
        if values.get("listen") is not None:
            kw["listens"] = tuple(parse_udp(s, "listen") for s in _as_list(values["listen"]))
        if values.get("serial") is not None:
            kw["serials"] = tuple(parse_serial(s) for s in _as_list(values["serial"]))
        if values.get("home") is not None:
            kw["home"] = Home.parse(str(values["home"]))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if "speedup" in values and values["speedup"] is not None:
        kw["speedup"] = parse_speedup(values["speedup"])
    if values.get("duration") is not None:
        d = _number(values["duration"], "duration")
        if d <= 0:
            raise ConfigError(f"duration must be positive seconds, got {d}")
        kw["duration_s"] = d
    if values.get("instance") is not None:
        n = _integer(values["instance"], "instance")
        if not 0 <= n <= 200:
            raise ConfigError(f"instance must be 0..200, got {n}")
        kw["instance"] = n
    if values.get("sysid") is not None:
        n = _integer(values["sysid"], "sysid")
        if not 1 <= n <= 254:
            raise ConfigError(f"sysid must be 1..254, got {n}")
        kw["sysid"] = n
    if values.get("preset") is not None:
        if values["preset"] not in PRESETS:
            raise ConfigError(f"preset must be one of {PRESETS}, got {values['preset']!r}")
        kw["preset"] = values["preset"]
    if values.get("controller") is not None:
        if values["controller"] not in CONTROLLERS:
            raise ConfigError(
                f"controller must be one of {CONTROLLERS}, got {values['controller']!r}"
            )
        kw["controller"] = values["controller"]
    for key, attr in (
        ("params", "params_path"),
        ("log", "log_dir"),
        ("signing_key", "signing_key"),
        ("sim_params", "sim_params_path"),
    ):
        if values.get(key) is not None:
            kw[attr] = Path(values[key]).expanduser()
    if values.get("seed") is not None:
        kw["seed"] = _integer(values["seed"], "seed")
        if kw["seed"] < 0:
            raise ConfigError("seed must be >= 0")
    if values.get("quiet") is not None:
        kw["quiet"] = bool(values["quiet"])
    if values.get("realtime") is not None:
        kw["realtime"] = bool(values["realtime"])
    if values.get("peer_timeout") is not None:
        t = _number(values["peer_timeout"], "peer_timeout")
        if not 1.0 <= t <= 86400.0:
            raise ConfigError(f"peer-timeout must be 1..86400 seconds, got {t:g}")
        kw["peer_timeout_s"] = t
    if values.get("_params"):
        items = []
        for k, v in values["_params"].items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"[params] {k} = {v!r} is not a number")
            items.append((str(k), float(v)))
        kw["initial_params"] = (*cfg.initial_params, *items)
    cfg = replace(cfg, **kw)
    if cfg.effective_sysid > 255:
        raise ConfigError("sysid + instance must not exceed 255")
    for spec in cfg.links():
        if spec.kind != "serial" and not 1 <= spec.port <= 65535:
            raise ConfigError(f"{spec} : port out of range after --instance offset")
    return cfg


def _as_list(v: object) -> list[str]:
    if isinstance(v, str):
        return [v]
    if isinstance(v, list | tuple):
        return [str(x) for x in v]
    raise ConfigError(f"expected a string or list of strings, got {v!r}")


def _number(v: object, name: str) -> float:
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name} must be finite, got {v!r}")
    return x


def _integer(v: object, name: str) -> int:
    x = _number(v, name)
    if x != int(x):
        raise ConfigError(f"{name} must be a whole number, got {v!r}")
    return int(x)
