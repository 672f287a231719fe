"""MAVProxy 1.8.75, headless under a pty: ``wp load`` / ``wp list`` / ``wp save`` round trip of a
QGC WPL mission file, and AUTO mode changes with the raw DO_SET_MODE command.

MAVProxy cannot change PX4 modes by name (see CLIENTS.md): ``long DO_SET_MODE 29 4 3`` (base
mode, PX4 main mode, sub mode) is what users type, and MAVProxy names the mode it then sees
in the HEARTBEAT by pymavlink's PX4 table ("Mode LOITER").
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import pexpect
import pytest

pytestmark = pytest.mark.e2e

MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.000000\t1
2\t0\t3\t16\t0\t2\t0\t0\t47.397922\t8.545594\t10.000000\t1
3\t0\t3\t19\t5\t0\t0\t0\t47.397922\t8.545860\t12.000000\t1
4\t0\t3\t178\t1\t3\t-1\t0\t0\t0\t0\t1
5\t0\t3\t16\t0\t0\t0\t0\t47.397742\t8.545860\t12.000000\t1
6\t0\t3\t177\t2\t1\t0\t0\t0\t0\t0\t1
7\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def rows(text: str) -> list[tuple]:
    """The WPL rows as numbers (the 'current' column dropped: it is the vehicle's state)."""
    out = []
    for line in text.strip().splitlines()[1:]:
        f = line.split("\t")
        out.append((int(f[0]), int(f[2]), int(f[3]), *(round(float(v), 6) for v in f[4:11])))
    return out


def mavproxy(port: int, workdir: Path) -> pexpect.spawn:
    exe = str(Path(sys.executable).with_name("mavproxy.py"))
    child = pexpect.spawn(
        exe,
        [f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={workdir}", "--nowait"],
        encoding="utf-8",
        timeout=90,  # an expect returns when its text appears; 90 s only bounds a failure
        cwd=str(workdir),
        env={"PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin", "HOME": str(workdir)},
    )
    child.logfile_read = open(workdir / "mavproxy.out", "w")  # the test closes it
    child.expect("online system 1")
    child.sendline("set param_ftp 0")  # no MAVFTP parameter download: use the list
    return child


def stop_mavproxy(child: pexpect.spawn) -> None:
    """Ask MAVProxy to quit and wait for it to go (on a loaded machine it can take longer than
    pexpect's own terminate grace, which then raises), then close.

    End of input (Ctrl-D) is what quits it: ``exit`` works only with its ``requireexit``
    setting on and ``quit`` is no command, so sending either left every MAVProxy test waiting
    out the 60 s below before the kill."""
    if child.isalive():
        child.sendeof()
        with contextlib.suppress(pexpect.TIMEOUT):  # still running: close(force=True) kills it
            child.expect(pexpect.EOF, timeout=60)
    child.close(force=True)
    if child.logfile_read is not None:
        child.logfile_read.close()


def test_mavproxy_wp_load_list_round_trip_and_auto_mode_changes(sitl, tmp_path):
    (tmp_path / "mission.txt").write_text(MISSION)
    child = mavproxy(sitl.gcs_port, tmp_path)
    try:
        child.sendline(f"wp load {tmp_path / 'mission.txt'}")
        child.expect(r"Sent all 8 waypoints")
        child.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        child.sendline("wp list")
        child.expect(r"Requesting 8 waypoints")
        child.expect(r"Saved 8 waypoints|7\s+0\s+\d+\s+20\s")  # the last row printed
        child.sendline(f"wp save {tmp_path / 'back.txt'}")
        child.expect(r"Saved 8 waypoints")
        assert rows((tmp_path / "back.txt").read_text()) == rows(MISSION)

        # AUTO modes by the raw command (MAVProxy cannot name PX4 modes itself).
        # MAVProxy names PX4 modes by pymavlink's table: LOITER, MISSION, RTL.
        for sub, name in ((3, "LOITER"), (4, "MISSION"), (5, "RTL")):
            child.sendline(f"long DO_SET_MODE 29 4 {sub}")
            child.expect(r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED")
            child.expect(f"Mode {name}")
        child.sendline("status HEARTBEAT")
        child.expect(r"custom_mode : (\d+)")
        assert int(child.match.group(1)) == (4 << 16) | (5 << 24)
        # A mode we do not have is refused with a reason, not silently ignored.
        child.sendline("long DO_SET_MODE 29 4 9")
        child.expect(r"Got COMMAND_ACK: DO_SET_MODE: DENIED")
    finally:
        stop_mavproxy(child)
