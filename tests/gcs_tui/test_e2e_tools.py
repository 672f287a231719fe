"""The pilot's tools against the real emulator: one flight, as a pilot flies it.

Command line (``:``): parameter look-up, a refused set with the vehicle's reason, ``mode``,
``arm``, ``takeoff``. Map (6): a click, ``g``, and the vehicle reaches the clicked point.
Virtual sticks (7): ``mode POSCTL`` + the pitch stick moves the vehicle forward. Internals (2):
the DEBUG_VECT rate goes up while shown and back to the default when left (checked by an
independent client's GET_MESSAGE_INTERVAL). Parameter metadata arrives over MAVLink FTP.
"""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil
from textual.widgets import Input, RichLog

from gcs_tui.app import GcsApp
from gcs_tui.connection import parse_connection
from gcs_tui.geo import distance_m
from gcs_tui.link import MavClient
from gcs_tui.screens.cmdline import CommandLineScreen
from gcs_tui.screens.map import MapView
from gcs_tui.store import TelemetryStore
from tests.e2e.conftest import sitl_factory  # noqa: F401  (fixture)
from tests.gcs_tui.waits import until

pytestmark = pytest.mark.e2e
SIZE = (120, 40)
DEBUG_VECT = 250


def view(app: GcsApp):
    return app.store.view(app.clock())


def cmd_output(app: GcsApp) -> str:
    log = app.screen.query_one(RichLog)
    return "\n".join(strip.text for strip in log.lines)


async def command(app: GcsApp, pilot, line: str) -> None:
    if not isinstance(app.screen, CommandLineScreen):
        await pilot.press("colon")
        assert await until(pilot, lambda: isinstance(app.screen, CommandLineScreen), 5.0)
    app.screen.query_one(Input).value = line
    await pilot.press("enter")


def debug_interval_us(conn) -> int | None:
    """GET_MESSAGE_INTERVAL(DEBUG_VECT) from a client of its own."""
    while conn.recv_msg() is not None:
        pass
    for _ in range(3):
        conn.mav.command_long_send(1, 1, 510, 0, DEBUG_VECT, 0, 0, 0, 0, 0, 0)
        m = conn.recv_match(type="MESSAGE_INTERVAL", blocking=True, timeout=2.0)
        if m is not None and m.message_id == DEBUG_VECT:
            return m.interval_us
    return None


@pytest.mark.asyncio
async def test_a_flight_with_the_command_line_the_map_and_the_sticks(sitl_factory):  # noqa: F811
    sitl = sitl_factory()
    store = TelemetryStore()
    connection = f"udpin:127.0.0.1:{sitl.gcs_port}"
    client = MavClient(parse_connection(connection), store)
    client.start()
    app = GcsApp(store, client, connection)
    app._bell = lambda: None
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=253, source_component=190
    )
    conn.mav.heartbeat_send(6, 8, 0, 0, 4)
    try:
        async with app.run_test(size=SIZE) as pilot:
            assert await until(pilot, lambda: view(app).connected and view(app).prearm_ok, 60.0)
            default_us = debug_interval_us(conn)
            assert default_us is not None and default_us > 0

            # -- internals: the debug stream goes up while shown, back down when left
            await pilot.press("2")
            assert await until(pilot, lambda: debug_interval_us(conn) == 50000, 10.0)
            await pilot.press("1")
            assert await until(pilot, lambda: debug_interval_us(conn) == default_us, 10.0)

            # -- parameters: the vehicle's metadata (COMPONENT_METADATA, MAVLink FTP)
            await pilot.press("3")
            assert await until(pilot, lambda: "MIS_TAKEOFF_ALT" in store.param_meta(), 30.0)
            meta = store.param_meta()["MIS_TAKEOFF_ALT"]
            assert (meta.units, meta.min, meta.max) == ("m", 0.5, 100.0) and meta.short_desc

            # -- command line: look up, a refused set with the reason, mode, arm, takeoff
            await pilot.press("1")
            assert await until(pilot, lambda: view(app).param_count is not None, 20.0)
            await command(app, pilot, "param show MIS_TAKE")
            assert await until(pilot, lambda: "MIS_TAKEOFF_ALT" in cmd_output(app), 5.0)
            await command(app, pilot, "param set MIS_TAKEOFF_ALT 1000")
            assert await until(pilot, lambda: "REFUSED" in cmd_output(app), 10.0)
            assert "1000" in cmd_output(app).split("REFUSED")[1]  # the vehicle's reason
            await command(app, pilot, "arm")
            assert await until(pilot, lambda: view(app).armed, 10.0)
            await command(app, pilot, "takeoff 10")
            assert await until(
                pilot, lambda: (view(app).alt_m or 0) > 9.0 and view(app).mode == "AUTO.LOITER",
                60.0,
            )  # fmt: skip
            await pilot.press("escape")

            # -- map: click a point, g, the vehicle flies there
            await pilot.press("6")
            mv = app.screen.query_one(MapView)
            assert await until(pilot, lambda: mv.vp is not None, 10.0)
            await pilot.press("minus")  # a zoom with room around the vehicle
            await pilot.pause(0.5)
            vrow, vcol = mv.vp.cell(*mv.scene.vehicle)
            await pilot.click(MapView, offset=(vcol + 1 + 16, vrow + 1 - 4))  # + the border
            target = app.screen.cursor
            assert target is not None
            start = (view(app).lat_deg, view(app).lon_deg)
            assert distance_m(*start, *target) > 10.0
            await pilot.press("g")
            assert await until(
                pilot, lambda: distance_m(view(app).lat_deg, view(app).lon_deg, *target) < 2.0,
                90.0,
            )  # fmt: skip

            # -- virtual sticks: POSCTL + pitch forward moves the vehicle along its heading
            await pilot.press("7", "space")
            assert await until(pilot, lambda: app.client.sticks.running, 5.0)
            await command(app, pilot, "mode POSCTL")
            assert await until(pilot, lambda: view(app).mode == "POSCTL", 10.0)
            await pilot.press("escape")
            await pilot.pause(1.0)
            n0, e0 = view(app).north_m, view(app).east_m
            yaw = math.radians(view(app).yaw_deg or 0.0)
            for _ in range(60):  # ~6 s of a held pitch-forward stick (key repeats)
                await pilot.press("up")
                await pilot.pause(0.1)
            n1, e1 = view(app).north_m, view(app).east_m
            forward = (n1 - n0) * math.cos(yaw) + (e1 - e0) * math.sin(yaw)
            assert forward > 3.0, (n0, e0, n1, e1, yaw)
            sent = app.client.sticks.sent
            assert sent > 100  # 25 Hz for the whole time
            await pilot.press("1")  # leaving the screen stops the sticks
            assert await until(pilot, lambda: not app.client.sticks.running, 3.0)
            await command(app, pilot, "land")
            await pilot.press("escape")
    finally:
        conn.close()
        client.close()
