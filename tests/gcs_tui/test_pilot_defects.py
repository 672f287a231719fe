"""Issue 12's defects, each driven as a pilot would (Textual Pilot, keys) against the scripted
UDP vehicle of fake_vehicle.py. Each test failed on the ground station before its fix.

(The real emulator is driven in test_e2e_sitl.py and test_e2e_tools.py.)
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from textual import events
from textual.widgets import Button, DataTable, Footer, Input, OptionList, Static

from gcs_tui.app import GcsApp
from gcs_tui.connection import parse_connection
from gcs_tui.link import MavClient
from gcs_tui.screens.base import LinkBanner
from gcs_tui.screens.cmdline import CommandLineScreen
from gcs_tui.screens.modals import ConfirmScreen, ModeScreen, PromptScreen
from gcs_tui.store import TelemetryStore
from gcs_tui.widgets.horizon import heading_tape
from gcs_tui.widgets.panels import AttitudePanel, VehiclePanel
from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.fake_vehicle import FakeVehicle
from tests.gcs_tui.waits import until

SIZES = [(80, 24), (120, 40)]
PLAN = Path(__file__).parent / "data" / "square.plan"


@pytest.fixture
def live():
    port = free_port()
    store = TelemetryStore(link_timeout_s=2.0)
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    with FakeVehicle(port) as vehicle:
        app = GcsApp(store, client, f"udpin:127.0.0.1:{port}")
        app._bell = lambda: None  # no real bell in the test terminal; app.alerts records them
        yield app, vehicle


def connected(app) -> bool:
    return app.store.view(app.clock()).connected


def text_of(widget) -> str:
    return str(widget.render())


def visible(app, widget) -> bool:
    """The widget is drawn with a real size inside the terminal."""
    r = widget.region
    w, h = app.size
    return r.width > 2 and r.height > 0 and r.x >= 0 and r.y >= 0 and r.right <= w and r.bottom <= h


# ------------------------------------------------------------------ 1. confirm dialogs
async def _both_buttons_and_enter_cancels(app, pilot) -> None:
    assert await until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
    await pilot.pause(0.2)
    dialog = app.screen
    yes, no = dialog.query_one("#yes", Button), dialog.query_one("#no", Button)
    assert visible(app, yes) and visible(app, no), (yes.region, no.region, app.size)
    assert no.has_focus  # Cancel has the focus: Enter must not mean yes
    await pilot.press("enter")
    assert await until(pilot, lambda: not isinstance(app.screen, ConfirmScreen))


@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_force_disarm_in_the_air_shows_both_buttons_and_enter_cancels(live, size):
    app, vehicle = live
    vehicle.armed, vehicle.landed_state = True, 2
    async with app.run_test(size=size) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).landed_state == 2)
        await pilot.press("D")
        await _both_buttons_and_enter_cancels(app, pilot)
        await pilot.pause(0.3)
        assert vehicle.armed
        assert not [m for m in vehicle.of_type("COMMAND_LONG") if m.command == 400]


@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_quit_while_armed_shows_both_buttons_and_enter_cancels(live, size):
    app, vehicle = live
    vehicle.armed = True
    async with app.run_test(size=size) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        await pilot.press("q")
        await _both_buttons_and_enter_cancels(app, pilot)
        assert app.is_running


@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_clear_mission_shows_both_buttons_and_enter_keeps_the_mission(live, size):
    app, vehicle = live
    async with app.run_test(size=size) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("4")
        app.screen.upload_file(PLAN)
        assert await until(pilot, lambda: len(vehicle.mission) == 4)
        await pilot.press("c")
        await _both_buttons_and_enter_cancels(app, pilot)
        await pilot.pause(0.3)
        assert len(vehicle.mission) == 4 and not vehicle.of_type("MISSION_CLEAR_ALL")


# ------------------------------------------------------------------ 2. stale state, reboot
@pytest.mark.asyncio
async def test_link_lost_greys_the_panels_instead_of_live_colours(live):
    app, vehicle = live
    vehicle.armed, vehicle.landed_state = True, 2
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).armed)
        vehicle.heartbeats = False
        assert await until(pilot, lambda: not connected(app))
        await pilot.pause(0.4)
        panel = app.screen.query_one(VehiclePanel)
        rendered = panel.render()
        assert "STALE" in str(rendered)
        spans = [str(s.style) for s in getattr(rendered, "spans", [])]
        assert not any("red" in s or "green" in s for s in spans)  # no live ARMED / ready
        assert "STALE" in text_of(app.screen.query_one(LinkBanner))
        assert "LINK LOST" in next(iter(app.alerts))


@pytest.mark.asyncio
async def test_a_vehicle_restart_is_noticed_and_nothing_old_is_sent_to_it(live):
    app, vehicle = live
    vehicle.armed, vehicle.landed_state = True, 2
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        # a mission on the vehicle, and an offboard target
        await pilot.press("4")
        app.screen.upload_file(PLAN)
        assert await until(pilot, lambda: app.ctx.plan(0) is not None and len(app.ctx.plan(0)) == 4)
        await pilot.press("5")
        await pilot.press("right_square_bracket", "right_square_bracket")  # yaw +10
        streamer = app.client.offboard
        assert streamer.has_target
        sets_before = len(vehicle.of_type("PARAM_REQUEST_LIST"))
        vehicle.reboot()
        assert await until(pilot, lambda: app.store.view(app.clock()).boot_epoch == 1)
        await pilot.pause(0.3)
        assert not streamer.has_target and not streamer.running  # the old +10° is gone
        assert any("VEHICLE REBOOTED" in ln.text for ln in app.store.messages_after(0))
        assert "VEHICLE REBOOTED" in app.alerts
        assert await until(pilot, lambda: len(vehicle.of_type("PARAM_REQUEST_LIST")) > sets_before)
        # the mission screen shows what the vehicle holds now: nothing
        await pilot.press("4")
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: app.ctx.plan(0) == [] and table.row_count == 0)
        # offboard again: the target starts from the vehicle as it is now, not the old one
        await pilot.press("5", "space")
        assert await until(pilot, lambda: len(vehicle.of_type("SET_ATTITUDE_TARGET")) >= 2)
        assert abs(streamer.target()[2] - heading_of(vehicle)) < 1.0


def heading_of(vehicle) -> float:
    return 5.729577951308232  # the fake vehicle's ATTITUDE yaw (0.1 rad) in degrees


# ------------------------------------------------------------------ 3. offboard screen
@pytest.mark.asyncio
async def test_offboard_screen_shows_altitude_climb_and_position(live):
    app, vehicle = live
    vehicle.position = (473977420, 85455940, 7500)
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).alt_m is not None)
        await pilot.press("5")
        await pilot.pause(0.4)
        state = text_of(app.screen.query_one("#ostate", Static))
        assert "7.50 m" in state and "climb" in state and "-3.00 m/s" in state, state
        assert "pos" in state


# ------------------------------------------------------------------ 4. debug stream
def intervals(vehicle) -> list[float]:
    """SET_MESSAGE_INTERVAL(DEBUG_VECT) values asked, a retry of the same value counted once."""
    out: list[float] = []
    for m in vehicle.of_type("COMMAND_LONG"):
        if m.command == 511 and m.param1 == 250 and (not out or out[-1] != m.param2):
            out.append(m.param2)
    return out


@pytest.mark.asyncio
async def test_the_internals_screen_gives_the_debug_rate_back_when_left_and_on_quit(live):
    app, vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("2")
        assert await until(pilot, lambda: intervals(vehicle) == [50000.0]), intervals(vehicle)
        await pilot.press("1")
        assert await until(pilot, lambda: intervals(vehicle) == [50000.0, 0.0])
        await pilot.press("2")
        assert await until(pilot, lambda: intervals(vehicle)[-1] == 50000.0)
        await pilot.press("q")
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline and intervals(vehicle)[-1] != 0.0:
        time.sleep(0.05)
    assert intervals(vehicle)[-1] == 0.0


async def param_row(app, pilot, name: str) -> None:
    """The parameter screen, its table filled, the cursor on ``name``."""
    await pilot.press("3")
    table = app.screen.query_one(DataTable)
    assert await until(pilot, lambda: table.row_count == 3)
    table.move_cursor(row=table.get_row_index(name))


# ------------------------------------------------------------------ 5. parameters
@pytest.mark.asyncio
async def test_parameter_refusal_shows_the_vehicles_reason(live):
    app, _vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        await param_row(app, pilot, "MPC_THR_HOVER")
        await pilot.press("enter")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        app.screen.query_one(Input).value = "0.95"
        await pilot.press("enter")
        status = app.screen.query_one("#pstatus", Static)
        assert await until(pilot, lambda: "REFUSED" in text_of(status))
        assert "outside [0.1, 0.9]" in text_of(status)


@pytest.mark.asyncio
async def test_a_digit_typed_at_once_replaces_the_value_and_enter_never_sends_empty(live):
    app, vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        await param_row(app, pilot, "MIS_TAKEOFF_ALT")
        await pilot.press("enter", "7")  # no pause: the key comes with the dialog
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        # the forwarded key lands once the dialog has mounted: wait for it, not for a time
        assert await until(pilot, lambda: app.screen.query_one(Input).value == "7"), (
            app.screen.query_one(Input).value
        )
        app.screen.query_one(Input).value = ""
        await pilot.press("enter")
        await pilot.pause(0.2)
        assert isinstance(app.screen, PromptScreen)  # refused: still open
        assert "type a value" in text_of(
            app.screen.query_one("#error", Static)
        ) or "enter a number" in text_of(app.screen.query_one("#error", Static))
        assert not vehicle.of_type("PARAM_SET")


def burst(app, *keys: str) -> None:
    """Keys that reach the app in one go, as a terminal read holding several keys delivers
    them (fast typing, a loaded machine): no idle between them, unlike ``pilot.press``."""
    chars = {"enter": None, "colon": ":", "escape": None}
    for key in keys:
        app.post_message(events.Key(key, chars.get(key, key)))


@pytest.mark.asyncio
async def test_keys_typed_in_one_go_after_enter_go_into_the_value_dialog(live):
    """Enter on the table, then 7 and 5 in the same read: the 7 used to reach the app before
    the dialog opened and switch to screen 7 under it, leaving the old value."""
    app, vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        await param_row(app, pilot, "MIS_TAKEOFF_ALT")
        burst(app, "enter", "7", "5")
        assert await until(
            pilot, lambda: isinstance(app.screen, PromptScreen)
            and app.screen.query_one(Input).value == "75",
        )  # fmt: skip
        assert app.current_mode == "params"
        assert sum(isinstance(s, PromptScreen) for s in app.screen_stack) == 1
        burst(app, "enter")
        assert await until(
            pilot, lambda: any(m.param_id == "MIS_TAKEOFF_ALT" and m.param_value == 75.0
                               for m in vehicle.of_type("PARAM_SET")),
        )  # fmt: skip
        assert app.current_mode == "params" and not isinstance(app.screen, PromptScreen)


@pytest.mark.asyncio
async def test_a_takeoff_height_typed_in_one_go_goes_into_the_takeoff_dialog(live):
    """t 1 2 in one read: the 1 and 2 used to switch to screens 1 and 2 under the dialog."""
    app, vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        burst(app, "t", "1", "2")
        assert await until(
            pilot, lambda: isinstance(app.screen, PromptScreen)
            and app.screen.query_one(Input).value == "12",
        )  # fmt: skip
        assert app.current_mode == "dashboard"
        await pilot.press("escape")
        assert await until(pilot, lambda: not isinstance(app.screen, PromptScreen))
        assert not vehicle.of_type("COMMAND_LONG") or all(
            m.command != 22 for m in vehicle.of_type("COMMAND_LONG")
        )  # cancelled: no take-off went out


@pytest.mark.asyncio
async def test_a_command_typed_in_one_go_after_colon_goes_into_the_command_line(live):
    """: m o d e in one read: the m used to open the mode picker, the d and e went nowhere."""
    app, _vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        burst(app, "colon", "m", "o", "d", "e")
        assert await until(
            pilot, lambda: isinstance(app.screen, CommandLineScreen)
            and app.screen.query_one(Input).value == "mode",
        )  # fmt: skip
        assert not any(isinstance(s, ModeScreen) for s in app.screen_stack)
        assert app.current_mode == "dashboard"


# ------------------------------------------------------------------ 6. small terminals
@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_footer_shows_help_and_quit_on_every_screen(live, size):
    app, _ = live
    async with app.run_test(size=size) as pilot:
        for screen in "1234567":
            await pilot.press(screen)

            def keys() -> list[str]:
                footer = app.screen.query_one(Footer)
                return [k.key for k in footer.query("FooterKey") if visible(app, k)]

            assert await until(pilot, lambda: "question_mark" in keys() and "q" in keys()), (
                screen,
                keys(),
            )


@pytest.mark.asyncio
async def test_mission_table_keeps_every_parameter_at_80_columns(live):
    app, _vehicle = live
    async with app.run_test(size=(80, 24)) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("4")
        app.screen.upload_file(PLAN)
        table = app.screen.query_one(DataTable)
        assert await until(pilot, lambda: table.row_count == 4)
        width = sum(c.get_render_width(table) for c in table.columns.values())
        assert width <= 80, width  # every column fits: none cut off at the right
        assert "p1 p2 p3 p4" in [str(c.label) for c in table.columns.values()]


@pytest.mark.asyncio
async def test_help_fits_an_80x24_terminal(live):
    app, _ = live
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("question_mark")
        await pilot.pause(0.3)
        dialog = app.screen.query_one("#dialog")
        assert visible(app, dialog) and dialog.region.width <= 80


# ------------------------------------------------------------------ 7. modes, takeoff prompt
@pytest.mark.asyncio
async def test_mode_menu_lists_the_vehicles_available_modes_and_a_refusal_is_logged_once(live):
    app, vehicle = live
    vehicle.modes = [("Position", 3 << 16, 0), ("Hold", (4 << 16) | (3 << 24), 0),
                     ("Acro", 5 << 16, 0), ("Internal", 9 << 16, 2)]  # fmt: skip
    vehicle.deny_modes = {5: "Acro: not available on this vehicle"}
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        app.client.commands.request_available_modes()  # the first ask may precede the list
        assert await until(pilot, lambda: len(app.store.view(app.clock()).available_modes) == 4)
        await pilot.press("m")
        assert await until(pilot, lambda: bool(app.screen.query(OptionList)))
        menu = app.screen.query_one(OptionList)
        names = [menu.get_option_at_index(i).id for i in range(menu.option_count)]
        assert names == ["Position", "Hold", "Acro"]  # not the fixed PX4 list; no hidden mode
        assert menu.highlighted == 0  # the current mode (POSCTL = "Position")
        await pilot.press("down", "down", "enter")
        assert await until(pilot, lambda: any("Acro" in ln.text and "refused" in ln.text
                                              for ln in app.store.messages_after(0)))  # fmt: skip
        await pilot.pause(0.5)
        lines = [ln.text for ln in app.store.messages_after(0)]
        about = [t for t in lines if "Acro" in t or "SET MODE" in t]
        assert len(about) == 1, about
        assert "not available on this vehicle" in about[0]


@pytest.mark.asyncio
async def test_takeoff_prompt_typing_replaces_the_default(live):
    app, _vehicle = live
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("t", "1", "2")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        await pilot.pause(0.1)
        assert app.screen.query_one(Input).value == "12"


# ------------------------------------------------------------------ 8. mission screen
@pytest.mark.asyncio
async def test_mission_screen_shows_vehicle_state_and_distance_to_the_next_item(live):
    app, vehicle = live
    vehicle.position = (473977420, 85455940, 5000)
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("4")
        app.screen.upload_file(PLAN)
        assert await until(pilot, lambda: app.ctx.plan(0) is not None)
        vehicle.current = 1  # the fake sends MISSION_CURRENT with its heartbeat
        status = app.screen.query_one("#mstatus", Static)
        assert await until(pilot, lambda: "next: item 1 in" in text_of(status))
        assert "POSCTL" in text_of(status) and "alt 5.0 m" in text_of(status)


@pytest.mark.asyncio
async def test_a_refused_upload_names_the_item(live):
    app, vehicle = live
    vehicle.reject_item = 2
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: connected(app))
        await pilot.press("4")
        app.screen.upload_file(PLAN)
        status = app.screen.query_one("#mstatus", Static)
        assert await until(pilot, lambda: "refused at item 2" in text_of(status))
        assert "WAYPOINT" in text_of(status) and "INVALID_PARAM5_X" in text_of(status)


def test_file_paths_complete(tmp_path):
    from gcs_tui.screens.modals import complete_path

    (tmp_path / "survey.plan").write_text("{}")
    (tmp_path / "sub").mkdir()
    assert complete_path(str(tmp_path / "su"), (".plan",)) == str(tmp_path / "survey.plan")
    assert complete_path(str(tmp_path / "sub")) == str(tmp_path / "sub") + "/"
    assert complete_path(str(tmp_path / "nothing")) is None


@pytest.mark.asyncio
async def test_upload_prompt_completes_the_path(live, tmp_path):
    app, _ = live
    (tmp_path / "survey.plan").write_text("{}")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("4", "u")
        assert await until(pilot, lambda: isinstance(app.screen, PromptScreen))
        inp = app.screen.query_one(Input)
        # typed, as a pilot does: a value set from here could come before the input's Focus
        # event, which clears the suggestion (seen at load 7); typed keys queue behind it
        inp.value = ""
        await pilot.press(*str(tmp_path / "sur"))
        assert await until(pilot, lambda: inp.value == str(tmp_path / "sur"))
        # the suggester runs in a worker: wait for its suggestion, then accept it with →
        assert await until(pilot, lambda: inp._suggestion.endswith("survey.plan"))
        await pilot.press("right")
        assert await until(pilot, lambda: inp.value == str(tmp_path / "survey.plan"))


# ------------------------------------------------------------------ 9. no vehicle, cosmetics
@pytest.mark.asyncio
async def test_no_vehicle_hint_says_where_it_listens_and_what_to_check():
    port = free_port()
    store = TelemetryStore()
    client = MavClient(parse_connection(f"udpin:127.0.0.1:{port}"), store)
    client.start()
    now = [0.0]
    app = GcsApp(store, client, f"udpin:127.0.0.1:{port}", clock=lambda: now[0])
    try:
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause(0.3)
            banner = app.screen.query_one(LinkBanner)
            assert "waiting" in text_of(banner)
            now[0] = 6.0
            assert await until(pilot, lambda: "trirotor-sitl" in text_of(banner))
            assert f"127.0.0.1:{port}" in text_of(banner)
            assert visible(app, banner)
    finally:
        client.close()


def test_heading_never_reads_360():
    from gcs_tui.widgets.panels import heading

    assert heading(-0.0) == "0°" and heading(359.7) == "0°" and heading(-0.4) == "0°"
    tape = "".join(t for t, _ in heading_tape(-0.2, 40))
    assert "[000]" in tape and "360" not in tape


@pytest.mark.asyncio
async def test_longitude_is_not_drawn_in_the_setpoint_colour(live):
    app, vehicle = live
    vehicle.position = (473977420, 85455940, 0)
    async with app.run_test(size=(120, 40)) as pilot:
        assert await until(pilot, lambda: app.store.view(app.clock()).lon_deg is not None)
        await pilot.pause(0.3)
        rendered = app.screen.query_one(AttitudePanel).render()
        plain = str(rendered)
        i = plain.index("8.545594")
        styles = [str(s.style) for s in rendered.spans if s.start <= i < s.end]
        assert not any("magenta" in s for s in styles), styles
