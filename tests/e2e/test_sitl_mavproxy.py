"""MAVProxy 1.8.75 headless under a pty (pexpect) against the real emulator.

MAVProxy first asks for ``@PARAM/param.pck`` over MAVLink FTP; the vehicle NAKs it at once so
MAVProxy falls back to PARAM_REQUEST_LIST. ``mode NAME`` cannot work against any PX4-identity
vehicle with this MAVProxy (it passes pymavlink's PX4 mode tuple where a number is expected:
"required argument is not a float"), so the mode change uses the documented raw command
``long DO_SET_MODE 1 <main> <sub>`` and the test checks that MAVProxy names the new mode.
"""

from __future__ import annotations

import os
import sys

import pytest

from .test_mission_mavproxy import stop_mavproxy

pytestmark = pytest.mark.e2e


def _mavproxy(sitl, tmp_path):
    import pexpect

    exe = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    child = pexpect.spawn(
        sys.executable,
        [
            exe,
            f"--master=udpin:127.0.0.1:{sitl.gcs_port}",
            f"--state-basedir={tmp_path}",
            "--nowait",
            "--default-modules=param,cmdlong,arm,mode,misc,signing,log,wp,link,rally",
        ],
        encoding="utf-8",
        timeout=90,  # an expect returns when its text appears; 90 s only bounds a failure
        env=dict(os.environ, TERM="dumb", PYTHONUNBUFFERED="1"),
        dimensions=(50, 200),
    )
    child.logfile_read = open(tmp_path / "mavproxy.out", "w")
    return child


def _until_shown(child, name: str, value_re: str, tries: int = 20) -> None:
    for _ in range(tries):
        child.sendline(f"param show {name}")
        if child.expect([rf"> {name}\s+{value_re}\r", rf"> {name}\s+\S+\r"], timeout=10) == 0:
            return
    raise AssertionError(f"MAVProxy never showed {name} = {value_re}")


def test_mavproxy_online_params_set_arm_and_mode(sitl_factory, tmp_path):
    sitl = sitl_factory(speedup="1")
    child = _mavproxy(sitl, tmp_path)
    try:
        child.expect("online system 1")
        child.expect(r"Received (\d+) parameters")
        n = int(child.match.group(1))
        assert n > 60
        child.sendline("param set SIM_WIND_N 2.5")
        # MAVProxy learns the value from the echo, which goes out once it is on disk: ask
        # until its cache has it (the typed command line itself also reads "SIM_WIND_N 2.5")
        _until_shown(child, "SIM_WIND_N", r"2\.5")
        child.sendline("param set SIM_WIND_N 999")  # out of range: refused, value unchanged
        child.expect("refused SIM_WIND_N")
        child.sendline("arm throttle")
        child.expect("COMPONENT_ARM_DISARM: ACCEPTED")
        child.expect("ARMED")
        child.sendline("long DO_SET_MODE 1 2 0")  # ALTCTL (PX4 main mode 2)
        child.expect("DO_SET_MODE: ACCEPTED")
        child.expect("Mode ALTCTL")  # MAVProxy decoded the heartbeat by name
        child.sendline("disarm")
        child.expect("COMPONENT_ARM_DISARM: ACCEPTED")
        child.expect("DISARMED")
    finally:
        stop_mavproxy(child)
