"""The ground station in a real terminal (tmux): what the pilot reads at 80x24 and 120x40.

Textual's Pilot draws into a virtual screen; this starts ``trirotor-gcs`` itself inside a tmux
server of its own and reads the pane as text, so the footer, the banner and the dialogs are
checked as a terminal shows them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import uuid

import pytest

from tests.gcs_tui.conftest import free_port

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


class Tmux:
    def __init__(self, width: int, height: int, command: str) -> None:
        self.sock = f"gcs-test-{uuid.uuid4().hex[:8]}"
        self.run("new-session", "-d", "-x", str(width), "-y", str(height), "-s", "t", command)

    def run(self, *args: str) -> str:
        out = subprocess.run(["tmux", "-L", self.sock, *args], capture_output=True, text=True,
                             timeout=20)  # fmt: skip
        return out.stdout

    def screen(self) -> list[str]:
        return self.run("capture-pane", "-p", "-t", "t").splitlines()

    def wait_for(self, pred, timeout_s: float = 60.0) -> list[str]:
        deadline = time.monotonic() + timeout_s
        lines = self.screen()
        while time.monotonic() < deadline and not pred(lines):
            time.sleep(0.25)
            lines = self.screen()
        return lines

    def keys(self, *keys: str) -> None:
        self.run("send-keys", "-t", "t", *keys)

    def close(self) -> None:
        self.run("kill-server")


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_the_footer_shows_help_and_quit(size):
    port = free_port()
    cmd = f"{sys.executable} -m gcs_tui udpin:127.0.0.1:{port}; sleep 30"
    tmux = Tmux(*size, cmd)
    try:
        lines = tmux.wait_for(lambda ls: any("waiting" in line for line in ls))
        footer = [line for line in lines if line.strip()][-1]
        assert "? help" in footer and "q quit" in footer, footer
        tmux.keys("?")
        lines = tmux.wait_for(lambda ls: any("trirotor-gcs keys" in line for line in ls), 20)
        assert any("trirotor-gcs keys" in line for line in lines)
        tmux.keys("Escape")
        tmux.keys("q")  # no vehicle, nothing armed: quits at once
        lines = tmux.wait_for(lambda ls: not any("help" in line for line in ls), 20)
    finally:
        tmux.close()
