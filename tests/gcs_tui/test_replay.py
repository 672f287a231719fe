"""Replaying telemetry logs (.tlog) into the ground station."""

from __future__ import annotations

import struct
import time

import pytest

from gcs_tui.__main__ import main
from gcs_tui.app import GcsApp
from gcs_tui.replay import ReplayError, TlogReplay, read_tlog
from gcs_tui.store import TelemetryStore
from tests.gcs_tui.flight_data import Radio, flight

EPOCH = 1_765_000_000.0  # a fixed recording date [s since 1970]


def write_tlog(path, messages) -> None:
    """A .tlog as trirotor-sitl --log, QGC and MAVProxy write it."""
    radio = Radio()
    with open(path, "wb") as f:
        for t, msg in messages:
            f.write(struct.pack(">Q", int((EPOCH + t) * 1e6)))
            f.write(radio.wire(msg))


def test_a_tlog_reads_back_every_message_with_its_time(tmp_path):
    msgs = flight(4.0)
    write_tlog(tmp_path / "f.tlog", msgs)
    got = read_tlog(tmp_path / "f.tlog")
    assert len(got) == len(msgs)
    assert [m.get_type() for _, m in got] == [m.get_type() for _, m in msgs]
    assert got[-1][0] - got[0][0] == pytest.approx(4.0, abs=1e-5)


def test_replay_feeds_the_store_and_then_freezes_its_clock(tmp_path):
    write_tlog(tmp_path / "f.tlog", flight(10.0))
    store = TelemetryStore()
    replay = TlogReplay(read_tlog(tmp_path / "f.tlog"), store, speed=100.0)
    replay.start()
    assert replay.done.wait(5.0)
    end = replay.clock()
    v = store.view(end)
    assert v.mode == "POSCTL" and v.roll_deg == pytest.approx(5.0, abs=1e-3) and v.connected
    time.sleep(0.05)
    assert replay.clock() == end  # frozen: the state stays as it was at the last message
    assert store.messages_after(0)[-1].text == "replay finished (10.0 s of log)"


def test_bad_logs_and_options_are_refused_with_a_reason(tmp_path, capsys):
    with pytest.raises(ReplayError, match="no such file"):
        read_tlog(tmp_path / "none.tlog")
    (tmp_path / "text.tlog").write_bytes(b"\x00" * 8 + b"hello world, not mavlink")
    with pytest.raises(ReplayError, match="not the start of a MAVLink frame"):
        read_tlog(tmp_path / "text.tlog")
    (tmp_path / "empty.tlog").write_bytes(b"")
    with pytest.raises(ReplayError, match="no MAVLink messages"):
        read_tlog(tmp_path / "empty.tlog")
    with pytest.raises(ReplayError, match="speed"):
        TlogReplay([(0.0, object())], TelemetryStore(), speed=0.0)
    assert main(["--replay", str(tmp_path / "none.tlog")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["udpin:127.0.0.1:14999", "--replay", "x.tlog"]) == 2
    assert "not both" in capsys.readouterr().err


@pytest.mark.asyncio
async def test_the_app_shows_a_replayed_flight_and_refuses_commands(tmp_path):
    write_tlog(tmp_path / "f.tlog", flight(6.0))
    store = TelemetryStore()
    replay = TlogReplay(read_tlog(tmp_path / "f.tlog"), store, speed=50.0)
    app = GcsApp(store, None, "replay f.tlog", clock=replay.clock, offline_reason="replaying a log")
    replay.start()
    async with app.run_test(size=(120, 40)) as pilot:
        assert replay.done.wait(5.0)
        await pilot.pause(0.3)
        await pilot.press("a")
        await pilot.pause(0.1)
        assert app.is_running
        assert any(n.message == "replaying a log" for n in app._notifications)
    replay.stop()
