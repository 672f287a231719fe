"""The assembled runtime in-process: determinism across speeds, startup errors, the CLI."""

import numpy as np
import pytest

from autopilot.cli import build_parser, main
from autopilot.config import build_config
from autopilot.core import FlightMode
from autopilot.runtime import Runtime, StartupError
from autopilot.vehicle import ManualInput


def _fly(speedup, seed=3, noise=1, seconds=2.0):
    cfg = build_config(
        {
            "out": ["udp:127.0.0.1:9"],
            "speedup": speedup,
            "seed": seed,
            "quiet": True,
            "duration": seconds,
            "_params": {"SIM_NOISE": noise, "SIM_WIND_TURB": 1.0},
        }
    )
    rt = Runtime(cfg)
    v = rt.vehicle

    # scripted input at fixed simulated times, through the scheduler like link input
    def pilot(t):
        if abs(t - 0.2) < 1e-9:
            v.set_mode(FlightMode.ALTCTL)
            assert v.arm().ok
        v.set_manual_input(ManualInput(0.3 if t > 1.5 else 0.0, 0.0, 0.1, 0.8, t))

    rt.scheduler.every(0.01, pilot, "pilot")
    rt.scheduler.tasks.insert(0, rt.scheduler.tasks.pop())  # before the control step
    try:
        rt.run()
        return rt.sim.state_vector()
    finally:
        rt.close()


def test_same_seed_same_trajectory_at_every_speed():
    a = _fly("max")
    b = _fly("max")
    c = _fly(20.0)
    assert np.array_equal(a, b)
    assert np.array_equal(a, c)
    d = _fly("max", seed=4)
    assert not np.array_equal(a, d)  # the seed matters (noise and turbulence are on)
    assert np.array_equal(_fly("1", seconds=0.6), _fly("max", seconds=0.6))  # real time too


def test_startup_errors_are_clear(tmp_path):
    bad = tmp_path / "params.toml"
    bad.write_text("[params\n")
    with pytest.raises(StartupError, match="corrupt"):
        Runtime(build_config({"out": ["udp:127.0.0.1:9"], "params": str(bad), "quiet": True}))
    with pytest.raises(StartupError, match="config \\[params\\]"):
        Runtime(
            build_config({"out": ["udp:127.0.0.1:9"], "quiet": True, "_params": {"TEL_ATT_HZ": -5}})
        )


def test_cli_documents_every_flag_and_rejects_bad_ones(capsys):
    text = build_parser().format_help()
    for flag in (
        "--out",
        "--listen",
        "--serial",
        "--speedup",
        "--duration",
        "--instance",
        "--sysid",
        "--home",
        "--preset",
        "--controller",
        "--params",
        "--log",
        "--config",
        "--signing-key",
        "--seed",
    ):
        assert flag in text
    assert main(["--speedup", "warp", "--out", "udp:127.0.0.1:9"]) == 2
    assert "speedup" in capsys.readouterr().err


def test_the_console_is_logging_and_quiet_is_a_level(capsys):
    """The runtime's console output goes through ``logging``; --quiet keeps WARNING and up."""
    import logging

    from autopilot.core import Severity
    from autopilot.runtime import LOG_LEVELS, configure_console
    from autopilot.runtime import console as log

    assert LOG_LEVELS[Severity.WARNING] == logging.WARNING
    assert LOG_LEVELS[Severity.CRITICAL] == logging.CRITICAL
    assert LOG_LEVELS[Severity.NOTICE] == LOG_LEVELS[Severity.INFO] == logging.INFO
    try:
        configure_console(quiet=True)
        log.info("an info line")
        log.warning("a warning line")
        out = capsys.readouterr().out
        assert "a warning line" in out and "an info line" not in out
        configure_console(quiet=False)
        log.info("an info line")
        assert capsys.readouterr().out == "an info line\n"
    finally:
        for h in list(log.handlers):
            log.removeHandler(h)
        log.setLevel(logging.NOTSET)
        log.propagate = True
