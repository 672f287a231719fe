"""The app driven by keys (Textual Pilot): actions, dialogs, refusals, link loss.

The vehicle is the scripted UDP vehicle of fake_vehicle.py (the real emulator is driven in
tests/e2e/test_gcs_tui_e2e.py).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from textual.widgets import DataTable, Input, OptionList, Static

from gcs_tui.app import GcsApp, check_takeoff_altitude, in_air
from gcs_tui.connection import parse_connection
from gcs_tui.link import MavClient
from gcs_tui.modes import PX4_SELECTABLE
from gcs_tui.screens.base import LinkBanner
from gcs_tui.screens.modals import ConfirmScreen, PromptScreen
from gcs_tui.screens.params import ParamsScreen
from gcs_tui.store import TelemetryStore, VehicleView
from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.fake_vehicle import FakeVehicle
from tests.gcs_tui.waits import until

SIZE = (120, 40)


@pytest.fixture
def live():
    port = free_port()
    store = TelemetryStore(link_timeout_s=2.0)  # a loaded 2-core machine stalls for ~1 s
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    with FakeVehicle(port) as vehicle:
        yield GcsApp(store, client, f"udpin:127.0.0.1:{port}"), vehicle


@pytest.mark.asyncio
async def test_arm_then_disarm_in_flight_asks_and_forces(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("a")
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        vehicle.landed_state = 2  # in the air
        assert await until(pilot, lambda: app.store.view(app.clock()).landed_state == 2)
        await pilot.press("D")
        await pilot.pause(0.1)
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("y")
        assert await until(pilot, lambda: not vehicle.armed)
        last = vehicle.of_type("COMMAND_LONG")[-1]
        assert (last.command, last.param1, last.param2) == (400, 0.0, 21196.0)


@pytest.mark.asyncio
async def test_quitting_while_armed_asks_first(live):
    app, vehicle = live
    vehicle.armed = True
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        await pilot.press("q")
        await pilot.pause(0.1)
        assert isinstance(app.screen, ConfirmScreen) and app.is_running
        await pilot.press("n")
        await pilot.pause(0.1)
        assert app.is_running and not isinstance(app.screen, ConfirmScreen)
        await pilot.press("q", "y")
        await pilot.pause(0.2)
    assert app.return_code == 0


@pytest.mark.asyncio
async def test_disarm_on_the_ground_needs_no_confirmation(live):
    app, vehicle = live
    vehicle.armed = True
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        await pilot.press("D")
        assert await until(pilot, lambda: not vehicle.armed)
        assert vehicle.of_type("COMMAND_LONG")[-1].param2 == 0.0


@pytest.mark.asyncio
async def test_a_refused_disarm_offers_to_force(live):
    app, vehicle = live
    vehicle.armed = True
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        vehicle.ack_result = 2  # DENIED, as a vehicle that believes it is flying answers
        await pilot.press("D")
        assert await until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        vehicle.ack_result = 0
        await pilot.press("y")
        assert await until(pilot, lambda: not vehicle.armed)
        assert vehicle.of_type("COMMAND_LONG")[-1].param2 == 21196.0


@pytest.mark.asyncio
async def test_mode_menu_sends_do_set_mode(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("m")
        await pilot.pause(0.1)
        menu = app.screen.query_one(OptionList)
        assert menu.highlighted == PX4_SELECTABLE.index("POSCTL")  # starts at the current mode
        await pilot.press("down", "down", "down")  # OFFBOARD, AUTO.TAKEOFF, AUTO.LOITER
        await pilot.press("enter")
        assert await until(
            pilot, lambda: any(m.command == 176 for m in vehicle.of_type("COMMAND_LONG"))
        )
        m = [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 176][-1]
        assert (m.param2, m.param3) == (4.0, 3.0)  # AUTO.LOITER


@pytest.mark.asyncio
async def test_takeoff_prompt_refuses_bad_altitudes(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).home_alt_m is not None)
        await pilot.press("t")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        prompt = app.screen
        assert isinstance(prompt, PromptScreen)
        prompt.query_one(Input).value = "high"
        await pilot.press("enter")
        await pilot.pause(0.05)
        assert "not a number" in str(prompt.query_one("#error", Static).render())
        assert app.screen is prompt
        prompt.query_one(Input).value = "12"
        await pilot.press("enter")
        assert await until(
            pilot, lambda: any(m.command == 22 for m in vehicle.of_type("COMMAND_LONG"))
        )
        assert [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 22][-1].param7 == 500.0


@pytest.mark.asyncio
async def test_parameter_edit_shows_refusal_and_confirmation(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        assert await until(pilot, lambda: isinstance(app.screen, ParamsScreen))
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: table.row_count == 3)
        table.move_cursor(row=table.get_row_index("MPC_THR_HOVER"))
        await pilot.press("enter")
        await pilot.pause(0.1)
        prompt = app.screen
        prompt.query_one(Input).value = "nan"
        await pilot.press("enter")
        await pilot.pause(0.05)
        assert "NaN" in str(prompt.query_one("#error", Static).render())
        prompt.query_one(Input).value = "0.95"  # outside the vehicle's limit
        await pilot.press("enter")
        status = app.screen.query_one("#pstatus", Static)
        assert await until(pilot, lambda: "REFUSED" in str(status.render()))
        assert "kept 0.5" in str(status.render())
        await pilot.press("enter")
        await pilot.pause(0.1)
        app.screen.query_one(Input).value = "0.45"
        await pilot.press("enter")
        assert await until(pilot, lambda: "confirmed" in str(status.render()))
        assert vehicle.params["MPC_THR_HOVER"] == pytest.approx(0.45)
        assert await until(pilot, lambda: table.get_cell("MPC_THR_HOVER", "value") == "0.45")


@pytest.mark.asyncio
async def test_parameter_file_load_sends_only_differences(live, tmp_path):
    app, vehicle = live
    f = tmp_path / "p.params"
    f.write_text("MPC_THR_HOVER 0.5\nMIS_TAKEOFF_ALT 4\nNOT_A_PARAM 1\n")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        assert await until(pilot, lambda: isinstance(app.screen, ParamsScreen))
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: table.row_count == 3)
        app.screen.load_file(f)
        status = app.screen.query_one("#pstatus", Static)
        assert await until(pilot, lambda: "1 changed" in str(status.render()))
        assert "unknown to this vehicle: NOT_A_PARAM" in str(status.render())
        assert vehicle.params["MIS_TAKEOFF_ALT"] == 4.0
        assert [m.param_id for m in vehicle.of_type("PARAM_SET")] == ["MIS_TAKEOFF_ALT"]


@pytest.mark.asyncio
async def test_mission_upload_of_a_malformed_file_is_a_message_not_a_crash(live, tmp_path):
    app, vehicle = live
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan", "mission": {"items": [{"command": 16}]}}')
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        await pilot.press("u")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        prompt = app.screen
        prompt.query_one(Input).value = str(bad)
        await pilot.press("enter")
        await pilot.pause(0.05)
        assert "item 1: missing 'params'" in str(prompt.query_one("#error", Static).render())
        prompt.query_one(Input).value = str(Path(__file__).parent / "data" / "square.plan")
        await pilot.press("enter")
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: table.row_count == 4)
        assert [m.command for m in vehicle.mission] == [22, 16, 16, 20]


@pytest.mark.asyncio
async def test_offboard_streaming_stops_when_leaving_the_screen(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("5")
        await pilot.press("right", "right", "space")
        streamer = app.client.offboard
        assert await until(pilot, lambda: len(vehicle.of_type("SET_ATTITUDE_TARGET")) >= 3)
        assert streamer.target()[0] == 2.0
        await pilot.press("1")
        await pilot.pause(0.1)
        assert not streamer.running and streamer.stop_reason == "left the offboard screen"
        texts = [ln.text for ln in app.store.messages_after(0)]
        assert "offboard streaming SET_ATTITUDE_TARGET at 20 Hz" in texts
        assert "offboard streaming stopped: left the offboard screen" in texts
        n = len(vehicle.of_type("SET_ATTITUDE_TARGET"))
        await asyncio.sleep(0.2)
        assert len(vehicle.of_type("SET_ATTITUDE_TARGET")) == n


@pytest.mark.asyncio
async def test_link_lost_banner_appears_when_heartbeats_stop(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        banner = app.screen.query_one(LinkBanner)
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.pause(0.3)
        assert not banner.has_class("shown")
        vehicle.heartbeats = False
        assert await until(
            pilot, lambda: "LINK LOST" in str(banner.render()) and banner.has_class("shown")
        )
        assert any("LINK LOST" in ln.text for ln in app.store.messages_after(0))


@pytest.mark.asyncio
async def test_offboard_stream_stops_and_says_so_when_the_link_drops(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("5")
        await pilot.press("space")
        assert await until(pilot, lambda: app.client.offboard.running)
        vehicle.heartbeats = False
        texts = lambda: [ln.text for ln in app.store.messages_after(0)]  # noqa: E731
        assert await until(pilot, lambda: any("stopped: link lost" in t for t in texts()))
        assert not app.client.offboard.running


@pytest.mark.asyncio
async def test_a_link_that_failed_to_open_is_shown_in_the_ui():
    app = GcsApp(
        TelemetryStore(),
        None,
        "udpin:0.0.0.0:14550",
        link_error="UDP port 0.0.0.0:14550 is already in use [Errno 98]",  # brackets: not markup
    )
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause(0.2)
        banner = app.screen.query_one(LinkBanner)
        assert "already in use" in str(banner.render())
        await pilot.press("a")  # an action without a link is refused, not a traceback
        await pilot.pause(0.1)
        assert app.is_running


def test_takeoff_altitude_check_and_in_air_rule():
    assert check_takeoff_altitude("10") == ""
    assert "between" in check_takeoff_altitude("nan")
    assert "between" in check_takeoff_altitude("0.1")
    assert in_air(VehicleView(landed_state=2)) and not in_air(VehicleView(landed_state=1))
    assert in_air(VehicleView(landed_state=3, alt_m=0.0))  # taking off counts, as for PX4
    assert in_air(VehicleView(armed=True, alt_m=3.0)) and not in_air(
        VehicleView(armed=False, alt_m=3.0)
    )


@pytest.mark.asyncio
async def test_a_vehicle_that_never_answers_is_waited_for_and_commands_say_so():
    port = free_port()  # nothing listens there
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpout:127.0.0.1:{port}"), store)
    client.start()
    app = GcsApp(store, client, f"udpout:127.0.0.1:{port}")
    async with app.run_test(size=SIZE) as pilot:
        banner = app.screen.query_one(LinkBanner)
        assert await until(pilot, lambda: "waiting for a vehicle heartbeat" in str(banner.render()))
        await pilot.press("a")
        assert await until(
            pilot, lambda: any("no vehicle heartbeat" in ln.text for ln in store.messages_after(0))
        )
        assert app.is_running


@pytest.mark.asyncio
async def test_parameter_filter_narrows_the_table(live):
    app, _ = live
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        assert await until(pilot, lambda: isinstance(app.screen, ParamsScreen))
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: table.row_count == 3)
        await pilot.press("slash", "t", "h", "r")
        assert await until(pilot, lambda: table.row_count == 1)
        assert table.get_row_at(0)[0] == "MPC_THR_HOVER"
        await pilot.press("escape")
        assert await until(pilot, lambda: app.screen.focused is table)


@pytest.mark.asyncio
async def test_a_dialog_over_the_offboard_screen_keeps_streaming_but_leaving_from_it_stops(live):
    app, _ = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("5")
        await pilot.press("space")
        streamer = app.client.offboard
        assert await until(pilot, lambda: streamer.running)
        await pilot.press("e")  # type a setpoint: a dialog, not leaving the screen
        await pilot.pause(0.1)
        prompt = app.screen
        assert isinstance(prompt, PromptScreen) and streamer.running
        prompt.query_one(Input).value = "4 -2 90 0.55"
        await pilot.press("enter")
        await pilot.pause(0.2)
        assert streamer.running and streamer.target() == (4.0, -2.0, 90.0, 0.55)
        await pilot.press("question_mark")  # help over the offboard screen...
        await pilot.pause(0.1)
        assert streamer.running, (streamer.stop_reason, type(app.screen))
        await app.switch_mode("dashboard")  # ...and a switch away while it is open: must stop
        assert await until(pilot, lambda: not streamer.running, 2.0)
        assert streamer.stop_reason == "left the offboard screen"


@pytest.mark.asyncio
async def test_offboard_mode_is_requested_only_after_setpoints_have_streamed(live):
    app, vehicle = live
    async with app.run_test(size=SIZE) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).connected)
        await pilot.press("5")
        await pilot.press("o")

        def mode_cmds():
            return [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 176]

        assert await until(pilot, lambda: mode_cmds() != [])
        assert mode_cmds()[0].param2 == 6.0  # PX4 main mode OFFBOARD
        received = vehicle.received
        first_mode = next(
            i for i, m in enumerate(received) if m.get_type() == "COMMAND_LONG" and m.command == 176
        )
        before = [m for m in received[:first_mode] if m.get_type() == "SET_ATTITUDE_TARGET"]
        assert len(before) >= 5  # setpoints streamed (0.5 s at 20 Hz) before the mode request


@pytest.mark.asyncio
async def test_internals_legends_show_how_far_adaptation_moved():
    from tests.gcs_tui.flight_data import feed, fhybrid_vectors, heartbeat

    store = TelemetryStore()
    feed(store, [(0.0, heartbeat()), *fhybrid_vectors(0.0, {"phi": 0.0})])
    feed(store, [(1.0, heartbeat()), *fhybrid_vectors(1.0, {"phi": 5.0})])  # s0 4.355 -> 4.455
    app = GcsApp(store, None, "recorded", clock=lambda: 1.0, t_ref=0.0)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("2")
        await pilot.pause(0.3)
        plots = {p.title: p for p in app.screen.query("PlotView")}
        legend = str(plots["roll: RST S"].border_subtitle)
        assert "s0 +4.455" in legend and "+2.3%" in legend  # compact when the plot is narrow
        assert "%" not in str(plots["roll: fuzzy gains"].border_subtitle)


@pytest.mark.asyncio
async def test_file_errors_with_brackets_are_shown_verbatim(live, tmp_path):
    app, _ = live
    odd = tmp_path / "[draft] plan.plan"
    odd.write_text("{broken")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        await pilot.pause(0.2)
        app.screen.upload_file(odd)
        await pilot.pause(0.2)
        shown = str(app.screen.query_one("#mstatus", Static).render())
        assert "[draft] plan.plan: not valid JSON" in shown
