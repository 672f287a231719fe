"""Figures for the terminal ground station: ingest throughput, redraw cost, lag at 250 Hz.

    .venv/bin/python benchmarks/gcs_tui_bench.py            # all three
    .venv/bin/python benchmarks/gcs_tui_bench.py --no-live  # without starting the emulator

1. ingest: MAVLink 2 bytes -> pymavlink parse -> TelemetryStore.ingest, messages per second.
2. redraw: one full dashboard redraw at 120x40 (our widgets + Textual's paint), ms per frame.
3. replay: the recorded flight with ATTITUDE and ATTITUDE_TARGET at 250 Hz each, sent over UDP
   in real time by another thread; the app runs for 10 s and reports messages/s received, the
   ATTITUDE rate, redraws/s and the event loop's lag (a 100 Hz timer measures how late it
   fires: what a key press would wait).
4. live: the same against the real emulator, with ATTITUDE and ATTITUDE_TARGET asked for at
   250 Hz (MAV_CMD_SET_MESSAGE_INTERVAL); the ATTITUDE rate printed is what arrived.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_tui.app import GcsApp
from gcs_tui.connection import parse_connection
from gcs_tui.link import MavClient
from gcs_tui.store import TelemetryStore
from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.flight_data import Radio, feed, flight


def bench_ingest() -> None:
    radio = Radio()
    msgs = flight(60.0, att_hz=250.0)
    wire = b"".join(radio.wire(m) for _, m in msgs)
    times = [t for t, _ in msgs]
    store = TelemetryStore()
    t0 = time.perf_counter()
    parsed = radio.rx.parse_buffer(wire) or []
    t1 = time.perf_counter()
    for t, m in zip(times, parsed, strict=True):
        store.ingest(m, t)
    t2 = time.perf_counter()
    n = len(parsed)
    print(
        f"ingest: {n} messages; parse {n / (t1 - t0):,.0f} msg/s, "
        f"store.ingest {n / (t2 - t1):,.0f} msg/s, together {n / (t2 - t0):,.0f} msg/s"
    )


async def bench_redraw(frames: int = 100) -> None:
    store = TelemetryStore()
    feed(store, flight(20.0))
    app = GcsApp(store, None, "bench", clock=lambda: 20.0, t_ref=0.0)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause(0.3)
        screen = app.screen
        cost, cpu = [], []
        for _ in range(frames):
            t0, c0 = time.perf_counter(), time.process_time()
            screen.tick(store.view(20.0), 20.0)
            await pilot.pause()  # let Textual paint the frame
            cost.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    print(
        f"redraw: dashboard 120x40, CPU {statistics.median(cpu) * 1e3:.1f} ms median per frame, "
        f"wall {statistics.median(cost) * 1e3:.1f} ms median / {max(cost) * 1e3:.1f} ms max "
        f"({frames} frames)"
    )


async def measure(app: GcsApp, store: TelemetryStore, seconds: float, label: str) -> None:
    """Run the app for ``seconds`` and print rates and the event loop's lag."""
    lags: list[float] = []
    p0, r0 = store.view(time.monotonic()).packets, app.redraws
    a0 = store.type_counts().get("ATTITUDE", 0)
    t_start = time.monotonic()
    expected = time.monotonic() + 0.01
    while time.monotonic() - t_start < seconds:
        await asyncio.sleep(0.01)
        now = time.monotonic()
        lags.append(max(0.0, now - expected))
        expected = now + 0.01
    dt = time.monotonic() - t_start
    v = store.view(time.monotonic())
    att_hz = (store.type_counts().get("ATTITUDE", 0) - a0) / dt
    lags.sort()
    print(
        f"{label}: {(v.packets - p0) / dt:,.0f} msg/s received, ATTITUDE {att_hz:.0f} Hz "
        f"({v.lost} lost, {v.bad_data} bad), {(app.redraws - r0) / dt:.1f} redraws/s, "
        f"event-loop lag p50 {lags[len(lags) // 2] * 1e3:.1f} ms, "
        f"p95 {lags[int(len(lags) * 0.95)] * 1e3:.1f} ms, max {lags[-1] * 1e3:.1f} ms"
    )


async def bench_replay(seconds: float = 10.0) -> None:
    """The recorded flight with ATTITUDE and ATTITUDE_TARGET at 250 Hz each, sent over UDP in
    real time by a separate thread, as a fast vehicle would."""
    port = free_port()
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    app = GcsApp(store, client, "bench")
    stop = threading.Event()

    def blast() -> None:
        radio = Radio()
        msgs = flight(seconds + 5.0, att_hz=250.0)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t0 = time.monotonic()
        for t, m in msgs:
            if stop.is_set():
                break
            delay = t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            sock.sendto(radio.wire(m), ("127.0.0.1", port))
        sock.close()

    sender = threading.Thread(target=blast, daemon=True)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            sender.start()
            while not store.view(time.monotonic()).connected:
                await pilot.pause(0.05)
            await measure(app, store, seconds, "replay over UDP")
    finally:
        stop.set()
        client.close()


async def bench_live(seconds: float = 10.0) -> None:
    from tests.e2e.conftest import start_sitl

    sitl = start_sitl(Path(tempfile.mkdtemp(prefix="gcs-bench-")))
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{sitl.gcs_port}"), store)
    client.start()
    app = GcsApp(store, client, "bench")
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            while not store.view(time.monotonic()).connected:
                await pilot.pause(0.1)
            await asyncio.to_thread(client.commands.set_message_interval, 30, 250.0)  # ATTITUDE
            # ATTITUDE_TARGET
            await asyncio.to_thread(client.commands.set_message_interval, 83, 250.0)
            await pilot.pause(1.0)
            await measure(app, store, seconds, "live emulator")
    finally:
        client.close()
        sitl.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-live", action="store_true", help="skip the live emulator run")
    args = ap.parse_args()
    bench_ingest()
    asyncio.run(bench_redraw())
    asyncio.run(bench_replay())
    if not args.no_live:
        asyncio.run(bench_live())


if __name__ == "__main__":
    main()
