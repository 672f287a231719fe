"""The ground station in a real terminal (tmux): what the pilot reads at 80x24 and 120x40.

Textual's Pilot draws into a virtual screen; this starts ``trirotor-gcs`` itself inside a tmux
server of its own and reads the pane as text, so the footer, the banner and the dialogs are
checked as a terminal shows them.
"""

from __future__ import annotations

import shutil
import sys

import pytest

from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.tmux import Tmux

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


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
