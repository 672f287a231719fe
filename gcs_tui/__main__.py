"""``trirotor-gcs [CONNECTION]`` / ``python -m gcs_tui``: start the terminal ground station."""

from __future__ import annotations

import argparse
import sys
import time

from gcs_tui.connection import (
    DEFAULT_CONNECTION,
    ConnectionStringError,
    LinkOpenError,
    parse_connection,
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="trirotor-gcs",
        description="Terminal ground station for MAVLink vehicles (trirotor-sitl, PX4, ArduPilot).",
        epilog="Keys: ? for help inside the program. Examples: trirotor-gcs; "
        "trirotor-gcs udpout:127.0.0.1:14555; trirotor-gcs /dev/ttyUSB0:57600",
    )
    p.add_argument(
        "connection",
        nargs="?",
        default=DEFAULT_CONNECTION,
        help=f"udpin:HOST:PORT (listen, default {DEFAULT_CONNECTION}), udpout:HOST:PORT "
        "(send first), serial:DEVICE[:BAUD] or /dev/DEVICE[:BAUD]",
    )
    p.add_argument(
        "--link-timeout",
        type=float,
        default=3.5,
        metavar="S",
        help="seconds without heartbeat before LINK LOST (default 3.5, as QGroundControl)",
    )
    p.add_argument(
        "--history", type=float, default=120.0, metavar="S", help="plot history kept (s)"
    )
    p.add_argument(
        "--replay",
        metavar="FILE.tlog",
        help="play a telemetry log (trirotor-sitl --log, QGC, MAVProxy) instead of a live link",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, metavar="X", help="replay speed factor (default 1)"
    )
    p.add_argument(
        "--log",
        metavar="FILE.tlog",
        help="record every received message to this telemetry log (appends; replay it with "
        "--replay)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.replay and args.connection != DEFAULT_CONNECTION:
        print("trirotor-gcs: give either a connection or --replay, not both", file=sys.stderr)
        return 2
    try:
        spec = parse_connection(args.connection)
    except ConnectionStringError as exc:
        print(f"trirotor-gcs: {exc}", file=sys.stderr)
        return 2
    if not (0.5 <= args.link_timeout <= 120.0):
        print("trirotor-gcs: --link-timeout must lie in 0.5..120 s", file=sys.stderr)
        return 2
    if not (5.0 <= args.history <= 3600.0):
        print("trirotor-gcs: --history must lie in 5..3600 s", file=sys.stderr)
        return 2
    if args.log and args.replay:
        print("trirotor-gcs: --log records a live link; it cannot be used with --replay",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.log:
        from pathlib import Path

        folder = Path(args.log).expanduser().parent
        if not folder.is_dir():
            print(f"trirotor-gcs: --log: folder {folder} does not exist", file=sys.stderr)
            return 2

    from gcs_tui.app import GcsApp
    from gcs_tui.link import MavClient
    from gcs_tui.store import TelemetryStore

    store = TelemetryStore(history_s=args.history, link_timeout_s=args.link_timeout)
    if args.replay:
        return _replay(args, store)
    client = None
    error = ""
    try:
        client = MavClient(spec, store, clock=time.monotonic, log_path=args.log)
    except LinkOpenError as exc:
        error = exc.strerror or str(exc)
    except OSError as exc:  # the --log file
        print(f"trirotor-gcs: --log {args.log}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if client is not None:
        client.start()
    app = GcsApp(store, client, str(spec), link_error=error)
    try:
        app.run()
    finally:
        if client is not None:
            client.close()
    return 0


def _replay(args: argparse.Namespace, store) -> int:
    from gcs_tui.app import GcsApp
    from gcs_tui.replay import ReplayError, open_replay

    try:
        replay = open_replay(args.replay, store, args.speed)
    except ReplayError as exc:
        print(f"trirotor-gcs: {exc}", file=sys.stderr)
        return 2
    from pathlib import Path

    label = f"replay {Path(args.replay).name} x{args.speed:g}"
    app = GcsApp(
        store,
        None,
        label,
        clock=replay.clock,
        offline_reason="replaying a log: there is no vehicle to command",
    )
    replay.start()
    try:
        app.run()
    finally:
        replay.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
