"""``trirotor-sitl``: the emulated flight controller (also ``python -m autopilot``).

Precedence: built-in defaults < ``--config FILE.toml`` < flags.
"""

from __future__ import annotations

import argparse
import sys

EPILOG = """\
examples:
  trirotor-sitl                                   # QGC on 14550, MAVSDK on 14540, real time
  trirotor-sitl --speedup 10 --duration 120       # ten times faster, stop after 120 sim-s
  trirotor-sitl --listen udp:0.0.0.0:14560        # accept clients that send first
  trirotor-sitl --serial /dev/ttyUSB0:921600      # a serial link as well
  trirotor-sitl --instance 1                      # second vehicle: ports +10, sysid 2

Parameters changed by a ground station are kept in --params (default: none, so they reset at
restart). See docs/MAVLINK.md for links, modes, parameters and how to connect each client.
"""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="trirotor-sitl",
        description="Emulated tri-rotor flight controller: BLDC + 6-DOF physics, the "
        "fuzzy-hybrid attitude controller, MAVLink 2 (PX4 conventions) for ground stations.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    a = ap.add_argument
    a(
        "--out",
        action="append",
        metavar="udp:HOST:PORT",
        help="send to this address (repeatable; default udp:127.0.0.1:14550 and :14540)",
    )
    a(
        "--listen",
        action="append",
        metavar="udp:HOST:PORT",
        help="bind here and answer clients that send first (repeatable)",
    )
    a(
        "--serial",
        action="append",
        metavar="DEVICE[:BAUD]",
        help="serial link, e.g. /dev/ttyUSB0:921600 (repeatable; default baud 57600)",
    )
    a(
        "--speedup",
        metavar="X|max",
        help="1 = real time (default), X = X times faster, max = as fast as possible",
    )
    a("--duration", type=float, metavar="SECONDS", help="stop after this much simulated time")
    a("--instance", type=int, metavar="N", help="run instance N: every port + 10 N, sysid + N")
    a("--sysid", type=int, metavar="N", help="MAVLink system id (default 1)")
    a(
        "--home",
        metavar="LAT,LON,ALT",
        help="home position, degrees and m AMSL (default 47.397742,8.545594,488: PX4 SITL's)",
    )
    a("--preset", choices=("paper", "realistic"), help="vehicle parameters (default realistic)")
    a(
        "--controller",
        choices=("fhybrid", "arst", "rst", "pid"),  # autopilot.config.CONTROLLERS
        help="attitude controller: fhybrid (default), arst (adaptive RST), rst (fixed RST), "
        "pid (cascaded PID)",
    )
    a("--params", metavar="FILE", help="persist parameters here (TOML, written atomically)")
    a(
        "--log",
        metavar="DIR",
        help="record every frame in and out to DIR/*.tlog (one per link) and flight logs "
        "to DIR/DATE/*.ulg (default ULog folder: log/ beside --params)",
    )
    a("--config", metavar="FILE.toml", help="read options from a TOML file ([sitl] table)")
    a(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing: 32-byte key, 64 hex chars or "
        "a passphrase (SHA-256, as MAVProxy's 'signing setup')",
    )
    a("--seed", type=int, metavar="N", help="random seed for noise and turbulence (default 0)")
    a("--sim-params", metavar="FILE.toml", help="simulator parameter file (see simulator docs)")
    a(
        "--quiet",
        action="store_true",
        default=None,
        help="console: warnings and errors only (events still go out as STATUSTEXT)",
    )
    a(
        "--peer-timeout",
        type=float,
        metavar="S",
        help="a client that sends nothing valid for S wall seconds stops getting telemetry "
        "(default 30; --out targets and serial devices always get it)",
    )
    a(
        "--realtime",
        action="store_true",
        default=None,
        help="ask for SCHED_FIFO priority (needs root or CAP_SYS_NICE) so other load on the "
        "machine cannot delay control ticks; only when paced (not with --speedup max)",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from autopilot.config import ConfigError, build_config, load_config_file

    try:
        cfg = None
        if args.config:
            cfg = build_config(load_config_file(args.config))
        values = {k: v for k, v in vars(args).items() if k != "config" and v is not None}
        cfg = build_config(values, cfg)
    except ConfigError as exc:
        print(f"trirotor-sitl: {exc}", file=sys.stderr)
        return 2
    from autopilot.runtime import main_loop

    return main_loop(cfg)


if __name__ == "__main__":
    sys.exit(main())
