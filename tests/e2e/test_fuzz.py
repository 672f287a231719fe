"""A bounded, seeded fuzz campaign against the real trirotor-sitl (runs in CI).

200,000 datagrams (every common-dialect message with NaN/inf/extreme fields, MAVLink 1 and 2,
bit flips, truncation, wrong CRC and length, the signed flag without a signature, glued frames,
noise). The vehicle must not crash, must answer every batch's PING, must keep its heartbeat
(one per simulated second, counted against the simulated time that passed) and must still run
a command afterwards. The longer campaign is ``benchmarks/fuzz_campaign.py``.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as M

from .conftest import command, gcs_connection
from .fuzz_campaign import campaign

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

SEED = 11
DATAGRAMS = 200_000


def test_fuzz_campaign_leaves_the_vehicle_alive_and_answering(sitl_factory):
    sitl = sitl_factory("--peer-timeout", "5")
    res = campaign(sitl, SEED, DATAGRAMS)
    print(
        f"fuzz seed {SEED}: {res.sent} datagrams in {res.wall_s:.1f} s, "
        f"{res.heartbeats} heartbeats over {res.sim_s:.1f} sim-s, max gap "
        f"{res.max_heartbeat_gap_wall_s:.2f} wall-s, {res.unanswered_pings} PINGs resent"
    )
    assert res.alive, sitl.output()[-3000:]
    assert res.sent == DATAGRAMS
    # one heartbeat per simulated second (a fuzzed SET_MESSAGE_INTERVAL may raise it to 10 Hz,
    # never lower it); the first and last second may fall outside the window
    assert res.heartbeats >= int(res.sim_s) - 2, res
    conn = gcs_connection(sitl)
    ack = command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert sitl.stop() == 0
    out = sitl.output()
    assert "Traceback" not in out, out[-3000:]
