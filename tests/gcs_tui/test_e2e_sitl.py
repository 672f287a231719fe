"""trirotor-gcs against the real emulator process (``python -m autopilot`` on free ports).

Textual Pilot drives the app as a pilot would (keys, dialogs); an independent pymavlink link
on the emulator's listening port checks what the vehicle really holds.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from textual.widgets import DataTable, Input, OptionList, Static

from gcs_tui.app import GcsApp, in_air
from gcs_tui.connection import parse_connection
from gcs_tui.link import MavClient
from gcs_tui.screens.mission import MissionScreen
from gcs_tui.screens.modals import ConfirmScreen, PromptScreen
from gcs_tui.screens.offboard import OffboardScreen
from gcs_tui.screens.params import ParamsScreen
from gcs_tui.store import TelemetryStore
from tests.e2e.conftest import REPO, sitl_factory  # noqa: F401  (fixture)
from tests.gcs_tui.tmux import Tmux, quoted
from tests.gcs_tui.waits import until

pytestmark = pytest.mark.e2e
SIZE = (120, 40)
PLAN = Path(__file__).parent / "data" / "square.plan"


def make_app(connection: str) -> GcsApp:
    store = TelemetryStore()
    client = MavClient(parse_connection(connection), store)
    client.start()
    return GcsApp(store, client, connection)


def view(app: GcsApp):
    return app.store.view(app.clock())


def checker(sitl):
    """An independent pymavlink link to the vehicle's listening port (send first)."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{sitl.listen_port}", source_system=254, source_component=190
    )
    conn.mav.heartbeat_send(6, 8, 0, 0, 4)
    assert conn.wait_heartbeat(timeout=10) is not None
    return conn


def drain(conn) -> None:
    """Read what queued up while the app ran: a full socket buffer would drop the answer."""
    drained = 0
    while conn.recv_msg() is not None:
        drained += 1
    conn.mav.heartbeat_send(6, 8, 0, 0, 4)


def read_param(conn, name: str) -> float:
    for _ in range(5):
        drain(conn)
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
        while m is not None and m.param_id != name:
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
        if m is not None:
            return m.param_value
    raise AssertionError(f"{name} never read back")


@pytest.mark.asyncio
async def test_arm_mode_change_and_disarm(sitl_factory):  # noqa: F811
    sitl = sitl_factory()
    app = make_app(f"udpin:127.0.0.1:{sitl.gcs_port}")
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: view(app).connected and view(app).prearm_ok)
        assert view(app).mode == "STABILIZED" and not view(app).armed
        await pilot.press("a")
        assert await until(pilot, lambda: view(app).armed, 5.0)
        await pilot.press("m")
        await pilot.pause(0.2)
        # the vehicle's own list (AVAILABLE_MODES): Manual, Stabilized, Altitude, Position, …
        assert await until(pilot, lambda: bool(app.screen.query(OptionList)), 2.0)
        await pilot.press("down", "enter")  # Stabilized -> Altitude (ALTCTL)
        assert await until(pilot, lambda: view(app).mode == "ALTCTL", 5.0)
        on_pad = not in_air(view(app))
        await pilot.press("D")
        if on_pad:  # no confirmation on the ground: the vehicle disarms at once
            assert await until(pilot, lambda: not view(app).armed, 5.0)
            assert not any("force" in ln.text for ln in app.store.messages_after(0))
        else:  # a vehicle that reports "taking off" here: the pilot is asked first
            assert await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2.0)
            await pilot.press("y")
            assert await until(pilot, lambda: not view(app).armed, 5.0)
        texts = [ln.text for ln in app.store.messages_after(0)]
        assert "arm: done" in texts and "mode Altitude: done" in texts


@pytest.mark.asyncio
async def test_parameter_edit_round_trip_and_refusal(sitl_factory):  # noqa: F811
    sitl = sitl_factory()
    app = make_app(f"udpin:127.0.0.1:{sitl.gcs_port}")
    conn = checker(sitl)
    try:
        async with app.run_test(size=SIZE) as pilot:
            assert await until(pilot, lambda: view(app).connected)
            await pilot.press("3")
            assert await until(pilot, lambda: isinstance(app.screen, ParamsScreen))
            table = app.screen.query_one(DataTable)
            assert await until(
                pilot, lambda: view(app).param_count and table.row_count == view(app).param_count
            )
            status = app.screen.query_one("#pstatus", Static)

            async def edit(value: str) -> None:
                table.move_cursor(row=table.get_row_index("MIS_TAKEOFF_ALT"))
                await pilot.press("enter")
                assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
                app.screen.query_one(Input).value = value
                await pilot.press("enter")

            await edit("7.5")
            assert await until(pilot, lambda: "confirmed" in str(status.render()), 5.0)
            assert read_param(conn, "MIS_TAKEOFF_ALT") == pytest.approx(7.5)
            assert table.get_cell("MIS_TAKEOFF_ALT", "value") == "7.5"
            # the vehicle's published metadata (COMPONENT_METADATA + MAVLink FTP): range shown,
            # and a value outside it refused in the dialog before anything is sent
            assert await until(pilot, lambda: "MIS_TAKEOFF_ALT" in app.store.param_meta(), 15.0)
            assert await until(pilot, lambda: table.get_cell("MIS_TAKEOFF_ALT", "units") == "m")
            await edit("1000")  # outside the vehicle's 0.5..100 m range
            assert await until(
                pilot,
                lambda: (
                    isinstance(app.screen, PromptScreen)
                    and "at most 100 m" in str(app.screen.query_one("#error", Static).render())
                ),
            )
            assert isinstance(app.screen, PromptScreen)
            assert "at most 100 m" in str(app.screen.query_one("#error", Static).render())
            assert "range 0.5…100 m" in str(app.screen.query_one("#details", Static).render())
            await pilot.press("escape")
            assert read_param(conn, "MIS_TAKEOFF_ALT") == pytest.approx(7.5)
    finally:
        conn.close()


@pytest.mark.asyncio
async def test_mission_upload_from_a_plan_file(sitl_factory):  # noqa: F811
    sitl = sitl_factory()
    app = make_app(f"udpin:127.0.0.1:{sitl.gcs_port}")
    conn = checker(sitl)
    try:
        async with app.run_test(size=SIZE) as pilot:
            assert await until(pilot, lambda: view(app).connected)
            await pilot.press("4")
            assert await until(pilot, lambda: isinstance(app.screen, MissionScreen))
            await pilot.press("u")
            assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
            app.screen.query_one(Input).value = str(PLAN)
            await pilot.press("enter")
            assert await until(pilot, lambda: isinstance(app.screen, MissionScreen))
            table = app.screen.query_one(DataTable)
            assert await until(pilot, lambda: table.row_count == 4, 10.0)
            await pilot.press("g")  # make item 2 current
            assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
            app.screen.query_one(Input).value = "2"
            await pilot.press("enter")
            assert await until(pilot, lambda: view(app).mission_seq == 2, 5.0)
            assert await until(pilot, lambda: table.get_cell("2", "state") == "▶", 2.0)
        drain(conn)
        conn.mav.mission_request_list_send(1, 1, 0)
        count = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
        assert count is not None and count.count == 4
        items = []
        for seq in range(4):
            conn.mav.mission_request_int_send(1, 1, seq, 0)
            items.append(conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=3))
        conn.mav.mission_ack_send(1, 1, 0, 0)
        assert [i.command for i in items] == [22, 16, 16, 20]
        assert (items[2].x, items[2].y, items[2].z) == (473978320, 85457270, 12.0)
    finally:
        conn.close()


@pytest.mark.asyncio
async def test_offboard_nudge_rolls_the_vehicle_and_leaving_stops_it(sitl_factory, tmp_path):  # noqa: F811
    # What this checks is the nudge reaching the vehicle, not the setpoint-loss timeout (that
    # has its own tests, tests/e2e/test_px4_offboard.py). At load 5-6 on two cores the ground
    # station's stream thread, sharing this process with the pilot, can stall past PX4's 0.5 s
    # default and the vehicle rightly leaves OFFBOARD; 5 s (the maximum) tolerates that.
    params = tmp_path / "offboard-params.toml"
    params.write_text("[params]\nCOM_OF_LOSS_T = 5.0\n")
    sitl = sitl_factory(params_file=params)
    app = make_app(f"udpin:127.0.0.1:{sitl.gcs_port}")
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: view(app).connected and view(app).prearm_ok)
        await pilot.press("a")
        assert await until(pilot, lambda: view(app).armed, 5.0)
        await pilot.press("t")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        app.screen.query_one(Input).value = "3"
        await pilot.press("enter")
        assert await until(
            pilot, lambda: (view(app).alt_m or 0) > 2.5 and view(app).mode == "AUTO.LOITER", 30.0
        )
        roll_before = view(app).roll_deg
        await pilot.press("5")
        assert await until(pilot, lambda: isinstance(app.screen, OffboardScreen))
        await pilot.press("o")  # stream, then switch to OFFBOARD
        assert await until(pilot, lambda: view(app).mode == "OFFBOARD", 5.0)
        await pilot.press(*["right"] * 6)  # +6 degrees of roll
        assert app.client.offboard.target()[0] == 6.0
        assert await until(pilot, lambda: view(app).roll_deg > roll_before + 4.0), (
            roll_before,
            view(app).roll_deg,
            view(app).mode,
            [ln.text for ln in app.store.messages_after(0)][-6:],
        )
        await pilot.press("1")  # leaving the screen stops the stream; the vehicle must fail safe
        assert await until(pilot, lambda: view(app).mode != "OFFBOARD", 5.0)
        assert not app.client.offboard.running
        assert view(app).landed_state == 2  # still flying: disarming must ask, then force
        await pilot.press("D")
        assert await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2.0)
        await pilot.press("y")
        assert await until(pilot, lambda: not view(app).armed, 5.0)
        assert any("forced" in ln.text for ln in app.store.messages_after(0))


@pytest.mark.asyncio
async def test_send_first_connection_reaches_the_vehicle(sitl_factory):  # noqa: F811
    sitl = sitl_factory()
    app = make_app(f"udpout:127.0.0.1:{sitl.listen_port}")
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: view(app).connected, 10.0)
        assert view(app).autopilot == 12 and view(app).mav_type == 15


def test_trirotor_gcs_in_tmux_shows_the_vehicle(sitl_factory):  # noqa: F811
    assert shutil.which("tmux"), (
        "tmux reads the screen as a person sees it (scripts/test installs it)"
    )
    sitl = sitl_factory()
    exe = Path(REPO) / ".venv" / "bin" / "trirotor-gcs"
    tmux = Tmux(120, 40, quoted(str(exe), f"udpin:127.0.0.1:{sitl.gcs_port}"))
    try:
        lines = tmux.wait_for(
            lambda ls: (
                any("PX4 tricopter" in x for x in ls)
                and any("ready to arm" in x for x in ls)
                and any("msg/s" in x for x in ls)
            ),
            30,
        )
        screen = "\n".join(lines)
        assert "PX4 tricopter" in screen, f"pane {tmux.pane_size()}:\n{screen}"
        assert "DISARMED" in screen and "STABILIZED" in screen
        assert "G_R" in screen  # the F-Hybrid gains table on the dashboard
        tmux.keys("q")
        deadline = time.monotonic() + 10
        while tmux.alive() and time.monotonic() < deadline:
            time.sleep(0.2)  # the program quits and its session closes
        assert not tmux.alive(), "trirotor-gcs did not quit on q"
    finally:
        tmux.close()


def test_the_emulators_tlog_replays(sitl_factory, tmp_path):  # noqa: F811
    from gcs_tui.replay import TlogReplay, read_tlog

    logdir = tmp_path / "logs"
    sitl = sitl_factory("--log", str(logdir))
    deadline = time.monotonic() + 60  # a few seconds of every stream, however loaded the machine
    while time.monotonic() < deadline:
        sizes = [p.stat().st_size for p in logdir.glob("*.tlog") if "-link" not in p.name]
        if sizes and sizes[0] > 40_000:
            break
        time.sleep(0.1)
    sitl.stop()
    # one tlog per link; the first link's (the GCS port) has the plain name
    (log,) = [p for p in logdir.glob("*.tlog") if "-link" not in p.name]
    messages = read_tlog(log)
    kinds = {m.get_type() for _, m in messages}
    assert {"HEARTBEAT", "ATTITUDE", "DEBUG_VECT", "GLOBAL_POSITION_INT"} <= kinds
    store = TelemetryStore()
    replay = TlogReplay(messages, store, speed=200.0)
    replay.start()
    assert replay.done.wait(10.0)
    v = store.view(replay.clock())
    assert (v.system_id, v.autopilot, v.mode) == (1, 12, "STABILIZED")
    assert v.internals["G.phi.x"] == pytest.approx(0.667, abs=0.01)  # fuzzy G_R at rest
