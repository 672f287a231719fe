"""SVG snapshots of the main screens, drawn from a fixed recorded flight (no live telemetry).

The clock is frozen at the end of the recording, so ages, rates and plots are the same on
every run. Update after an intended change with ``pytest tests/gcs_tui --snapshot-update``
and look at the SVGs in tests/gcs_tui/__snapshots__/.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from textual.widgets import Static

from gcs_tui.app import GcsApp
from gcs_tui.connection import parse_connection
from gcs_tui.link import MavClient
from gcs_tui.missions import load_mission_file
from gcs_tui.store import TelemetryStore
from tests.gcs_tui.conftest import free_port
from tests.gcs_tui.flight_data import feed, flight
from tests.gcs_tui.waits import until

SIZE = (120, 40)
END_S = 20.0
DATA = Path(__file__).parent / "data"
PARAMS = [("MPC_THR_HOVER", 0.52), ("MIS_TAKEOFF_ALT", 2.5), ("CTL_FUZZY", 1.0),
          ("CTL_POLE_SLOW", 6.0), ("CTL_POLE_FAST", 25.0), ("COM_DL_LOSS_T", 10.0),
          ("COM_OF_LOSS_T", 0.5), ("BAT_LOW_THR", 0.15)]  # fmt: skip


def recorded_store() -> TelemetryStore:
    store = TelemetryStore()
    msgs = flight(END_S)
    msgs += [(END_S, mavlink2.MAVLink_param_value_message(n.encode(), v, 9, len(PARAMS), i))
             for i, (n, v) in enumerate(PARAMS)]  # fmt: skip
    msgs += [(15.0, mavlink2.MAVLink_mission_item_reached_message(0)),
             (17.0, mavlink2.MAVLink_mission_item_reached_message(1)),
             (17.0, mavlink2.MAVLink_mission_current_message(2))]  # fmt: skip
    feed(store, msgs)
    return store


def recorded_app(client: MavClient | None = None, store: TelemetryStore | None = None) -> GcsApp:
    return GcsApp(
        store or recorded_store(),
        client,
        "udpin:0.0.0.0:14550",
        clock=lambda: END_S,
        t_ref=0.0,
    )


async def settle(pilot) -> None:
    await pilot.pause(0.3)


def test_dashboard(snap_compare):
    assert snap_compare(recorded_app(), terminal_size=SIZE, run_before=settle)


def test_internals(snap_compare):
    assert snap_compare(recorded_app(), press=["2"], terminal_size=SIZE, run_before=settle)


def test_parameters(snap_compare):
    assert snap_compare(recorded_app(), press=["3"], terminal_size=SIZE, run_before=settle)


def test_mission_progress(snap_compare):
    app = recorded_app()

    async def show(pilot) -> None:
        await pilot.press("4")
        await pilot.pause(0.1)
        # the screen's auto-download runs in a worker: let it end (the idle vehicle has no
        # mission) before drawing, or the picture depends on how fast the machine is
        await app.workers.wait_for_complete()
        await pilot.pause(0.1)
        app.screen.show_items(load_mission_file(DATA / "square.plan"))
        status = app.screen.query_one("#mstatus", Static)  # drawn by the redraw timer
        assert await until(pilot, lambda: "items on vehicle: 4" in str(status.render()))
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=SIZE, run_before=show)


def test_help(snap_compare):
    assert snap_compare(
        recorded_app(), press=["question_mark"], terminal_size=SIZE, run_before=settle
    )


@pytest.fixture
def idle_client():
    """A real client on a free port where no vehicle talks: the store holds the recording."""
    store = recorded_store()
    client = MavClient(
        parse_connection(f"udpin:127.0.0.1:{free_port()}"), store, clock=lambda: END_S
    )
    yield client
    client.close()


def test_offboard_with_nudged_target(snap_compare, idle_client):
    app = recorded_app(idle_client, idle_client.store)

    async def nudge(pilot) -> None:
        await pilot.press("5")
        await pilot.pause(0.2)  # the offboard screen is active before the nudges
        await pilot.press("right", "right", "right", "up")
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=SIZE, run_before=nudge)


def test_dashboard_in_an_80x24_terminal(snap_compare):
    """Narrow and short: one-line link bar, no horizon column, roll and pitch plots only."""
    assert snap_compare(recorded_app(), terminal_size=(80, 24), run_before=settle)


# The confirm dialogs: both buttons drawn, Cancel focused (issue 12: only the red button was
# drawn, and Enter answered yes). Checked at the two sizes a pilot uses.
@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_confirm_quit_while_armed(snap_compare, size):
    assert snap_compare(recorded_app(), press=["q"], terminal_size=size, run_before=settle)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_confirm_force_disarm_in_the_air(snap_compare, idle_client, size):
    app = recorded_app(idle_client, idle_client.store)
    idle_client.store.ingest(mavlink2.MAVLink_extended_sys_state_message(0, 2), END_S)
    assert snap_compare(app, press=["D"], terminal_size=size, run_before=settle)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_confirm_clear_mission(snap_compare, idle_client, size):
    app = recorded_app(idle_client, idle_client.store)

    async def ask(pilot) -> None:
        await pilot.press("4")
        # The screen starts its auto-download at its first redraw with the link up (a timer:
        # on a loaded machine later than any fixed pause). Wait for that start, then for the
        # download's end (no vehicle: it fails), so its note cannot land after ours.
        assert await until(pilot, lambda: getattr(app.screen, "_auto", False))
        await app.workers.wait_for_complete()
        await pilot.pause(0.1)
        app.screen.show_items(load_mission_file(DATA / "square.plan"))
        app.screen.note("4 items")  # fixed text: the auto-download's progress note varies
        # The status line and the item marks are drawn by the screen's redraw timer; under the
        # dialog they stay as last drawn. Wait until a redraw shows them before opening it
        # (a draw pending at the key press was what made this snapshot depend on timing).
        status = app.screen.query_one("#mstatus", Static)
        assert await until(pilot, lambda: "4 items" in str(status.render()))
        app.clear_notifications()  # the failed download's toast: its colour depends on its age
        await pilot.press("c")
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=size, run_before=ask)
