"""The long fuzz campaign: millions of seeded datagrams against a real trirotor-sitl.

    .venv/bin/python benchmarks/fuzz_campaign.py [--datagrams 1000000] [--seed 1] [--seeds N]

The same generator and checks as ``tests/e2e/test_fuzz.py`` (which runs 200,000 in CI):
every common-dialect message with NaN/inf/extreme fields, MAVLink 1 and 2, bit flips,
truncation, wrong CRC and length, the signed flag without a signature, glued frames, noise;
each batch of 500 must be answered (PING), a heartbeat must come every simulated second, and
the vehicle must answer a command and exit cleanly at the end. One fresh vehicle per seed.
Prints the figures per seed; exits 1 if any seed failed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.e2e.conftest import command, gcs_connection, start_sitl  # noqa: E402
from tests.e2e.fuzz_campaign import campaign  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--datagrams", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=1, help="run this many seeds from --seed")
    a = ap.parse_args(argv)
    failed = 0
    for seed in range(a.seed, a.seed + a.seeds):
        sitl = start_sitl(Path(tempfile.mkdtemp(prefix=f"fuzz-{seed}-")), "--peer-timeout", "5")
        try:
            res = campaign(sitl, seed, a.datagrams)
            ok = res.alive and res.heartbeats >= int(res.sim_s) - 2
            if ok:
                conn = gcs_connection(sitl)
                ok = command(conn, 512, 148).result == 0  # REQUEST_MESSAGE AUTOPILOT_VERSION
                conn.close()
            code = sitl.stop()
            out = sitl.output()
            ok = ok and code == 0 and "Traceback" not in out
        finally:
            sitl.stop()
        failed += not ok
        print(
            f"seed {seed}: {'ok' if ok else 'FAILED'}, {res.sent} datagrams in {res.wall_s:.1f} s "
            f"({res.sent / max(res.wall_s, 1e-9):.0f}/s), {res.heartbeats} heartbeats over "
            f"{res.sim_s:.1f} sim-s, max heartbeat gap {res.max_heartbeat_gap_wall_s:.2f} wall-s, "
            f"{res.unanswered_pings} PINGs resent, load {os.getloadavg()[0]:.2f}"
        )
        if not ok:
            print(out[-3000:])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
