"""The tlog of a clean run reports no loss in pymavlink's ``mavloss.py``: each link's frames
carry that link's own sequence counter, so each link gets its own tlog (the view a ground
station on that link records)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import wait_heartbeat

pytestmark = pytest.mark.e2e


def test_mavloss_reports_no_loss_on_a_clean_run(sitl_factory, tmp_path):
    logdir = tmp_path / "tlogs"
    sitl = sitl_factory("--log", str(logdir), speedup="2")
    # one client on each output link; the second asks for the parameters, so that link
    # carries per-peer replies between the broadcast streams
    a = wait_heartbeat(sitl.gcs_port)
    b = wait_heartbeat(sitl.api_port)
    b.mav.param_request_list_send(1, 1)
    end = time.monotonic() + 20
    n = 0
    while time.monotonic() < end and n < 50:
        if b.recv_match(type="PARAM_VALUE", blocking=True, timeout=1) is not None:
            n += 1
    a.mav.param_request_list_send(1, 1)
    time.sleep(2.0)
    a.close()
    b.close()
    assert sitl.stop() == 0
    tlogs = sorted(logdir.glob("*.tlog"))
    assert len(tlogs) == 3, tlogs  # two --out links and the --listen link
    mavloss = Path(sys.executable).with_name("mavloss.py")
    total = 0
    for t in tlogs:
        # The vehicle speaks MAVLink 2's development dialect (CURRENT_MODE ...): mavloss's
        # default (MAVLink 1 ardupilotmega) cannot parse those frames and counts the gap
        # each leaves as loss. The vehicle's own stream (--sysid 1) is the one checked: the
        # harness's start-up probe and this test's clients are separate sessions with the
        # same ids, each starting its sequence at 0.
        out = subprocess.run(
            [sys.executable, str(mavloss), "--dialect", "development", "--sysid", "1", str(t)],
            capture_output=True,
            text=True,
            timeout=60,
            env=dict(os.environ, MAVLINK20="1"),
        ).stdout
        m = re.search(r"Total[^:]*: (\d+) packets, (\d+) lost", out)
        assert m, out
        total += int(m.group(1))
        assert int(m.group(2)) == 0, f"{t.name}: {out}"
    assert total > 500
