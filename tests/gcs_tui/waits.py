"""Waiting on the app's state in pilot tests: on events, never on how fast the machine is."""

from __future__ import annotations

import time
from collections.abc import Callable

FLOOR_S = 30.0
"""No wait gives up sooner: a 2-core machine running the suite beside other work stalls the
app (and an emulator) for seconds. A wait returns as soon as its condition holds, so the floor
costs a passing test nothing; it only bounds how long a failing one takes to say so."""


async def until(pilot, pred: Callable[[], object], timeout_s: float = FLOOR_S) -> bool:
    """Let the app run until ``pred()`` is true (True), or the limit passes (``pred()``).
    ``timeout_s`` below :data:`FLOOR_S` is raised to it: a short figure written in a test
    says what is expected on an idle machine, not a deadline the product must meet."""
    deadline = time.monotonic() + max(timeout_s, FLOOR_S)
    while time.monotonic() < deadline:
        if pred():
            return True
        await pilot.pause(0.05)
    return bool(pred())
