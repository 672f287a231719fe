"""A tmux server of a test's own, to run ``trirotor-gcs`` in a real terminal and read its pane.

The program starts only once the pane has the size asked for: the session starts with an idle
placeholder, the helper waits until tmux reports ``WIDTHxHEIGHT`` for the pane, and then
respawns the pane with the command. Started as the session's own command, the ground station
was once seen drawing at tmux's 80x24 default inside a 120x40 pane (a full run under
pytest-xdist): it read the terminal's size before the pane had settled on the session's.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import time
import uuid


class Tmux:
    def __init__(self, width: int, height: int, command: str) -> None:
        self.sock = f"gcs-test-{uuid.uuid4().hex[:8]}"
        self.size = f"{width}x{height}"
        self._env = dict(os.environ, TERM="xterm-256color")
        self.run("new-session", "-d", "-x", str(width), "-y", str(height), "-s", "t", "sleep 600")
        deadline = time.monotonic() + 30
        while self.pane_size() != self.size and time.monotonic() < deadline:
            time.sleep(0.1)
        if self.pane_size() != self.size:
            self.close()
            raise RuntimeError(f"tmux pane is {self.pane_size()!r}, not {self.size}")
        self.run("respawn-pane", "-k", "-t", "t", command)

    def run(self, *args: str) -> str:
        out = subprocess.run(["tmux", "-L", self.sock, *args], capture_output=True, text=True,
                             timeout=20, env=self._env)  # fmt: skip
        return out.stdout

    def pane_size(self) -> str:
        return self.run("display-message", "-p", "-t", "t", "#{pane_width}x#{pane_height}").strip()

    def screen(self) -> list[str]:
        return self.run("capture-pane", "-p", "-t", "t").splitlines()

    def wait_for(self, pred, timeout_s: float = 60.0) -> list[str]:
        """The pane's lines once ``pred(lines)`` holds (or when the limit passes)."""
        deadline = time.monotonic() + timeout_s
        lines = self.screen()
        while time.monotonic() < deadline and not pred(lines):
            time.sleep(0.25)
            lines = self.screen()
        return lines

    def alive(self) -> bool:
        """The session still exists (its program has not exited)."""
        probe = subprocess.run(["tmux", "-L", self.sock, "has-session", "-t", "t"],
                               capture_output=True, env=self._env)  # fmt: skip
        return probe.returncode == 0

    def keys(self, *keys: str) -> None:
        self.run("send-keys", "-t", "t", *keys)

    def close(self) -> None:
        self.run("kill-server")


def quoted(*argv: str) -> str:
    """A shell command line for ``argv``."""
    return " ".join(shlex.quote(a) for a in argv)
