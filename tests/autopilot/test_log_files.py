"""The log protocol service (LOG_REQUEST_LIST / _DATA / _END / LOG_ERASE) on a recording
router: what a client that lost chunks gets when it asks for them again."""

from __future__ import annotations

from autopilot.mavlink import log_files
from autopilot.mavlink.codec import M
from autopilot.mavlink.log_files import CHUNK, LogFileService

from .conftest import client_msg

SIZE = 40 * CHUNK + 17  # 41 chunks, the last one short


def _service(router, tmp_path):
    log = tmp_path / "2026-01-01" / "a.ulg"
    log.parent.mkdir()
    raw = bytes(i * 7 % 251 for i in range(SIZE))
    log.write_bytes(raw)
    return LogFileService(router, lambda: [log]), raw


def _request(svc, peer, ofs, count) -> None:
    assert svc.handle(client_msg(M.MAVLink_log_request_data_message(1, 1, 0, ofs, count)), peer)


def _drain(router, svc, ticks: int = 200) -> list:
    for i in range(ticks):
        svc.tick(i * 0.01)
    return router.sent("LOG_DATA")


def test_every_missing_range_asked_for_in_one_go_is_served(router, peer, tmp_path):
    """MAVProxy asks for up to 20 missing ranges at once and waits for all of them; serving
    only the last (PX4's "a new request replaces the old") left it one gap per retry round."""
    svc, raw = _service(router, tmp_path)
    gaps = [(3, 2), (10, 1), (20, 5), (33, 3)]  # (first chunk, chunks)
    for first, n in gaps:
        _request(svc, peer, first * CHUNK, n * CHUNK)
    data = _drain(router, svc)
    got = [(d.ofs, d.count) for d in data]
    want = [(c * CHUNK, CHUNK) for first, n in gaps for c in range(first, first + n)]
    assert got == want  # each range in full, in the order asked, nothing else
    for d in data:
        assert bytes(d.data[: d.count]) == raw[d.ofs : d.ofs + d.count]


def test_a_whole_download_then_the_end_marker_in_its_turn(router, peer, tmp_path):
    svc, raw = _service(router, tmp_path)
    _request(svc, peer, 0, log_files.ALL)
    _request(svc, peer, 5 * CHUNK, CHUNK)  # a re-request while the first is being sent
    _request(svc, peer, SIZE + 73, log_files.ALL)  # past the end: the end marker, after both
    data = _drain(router, svc)
    body = b"".join(bytes(d.data[: d.count]) for d in data[:41])
    assert body == raw
    assert [(d.ofs, d.count) for d in data[41:]] == [(5 * CHUNK, CHUNK), (SIZE + 73, 0)]
    assert data[40].count == 17


def test_the_end_marker_is_sent_each_time_it_is_asked_for(router, peer, tmp_path):
    """MAVProxy asks again past the end when its 'finished' chunk was lost; a marker that
    was already sent must not swallow the same request the next time."""
    svc, _ = _service(router, tmp_path)
    for _ in range(3):
        _request(svc, peer, 41 * CHUNK, log_files.ALL)
        _drain(router, svc, 3)
    assert [(d.ofs, d.count) for d in router.sent("LOG_DATA")] == [(41 * CHUNK, 0)] * 3


def test_a_range_already_waiting_is_not_queued_twice_and_the_queue_is_bounded(
    router, peer, tmp_path
):
    svc, _ = _service(router, tmp_path)
    for _ in range(5):
        _request(svc, peer, 2 * CHUNK, CHUNK)
    for i in range(log_files.MAX_RANGES + 10):
        _request(svc, peer, (i % 40) * CHUNK, 1 + i // 40)  # short ranges, all distinct
    t = svc._transfers[peer]
    assert len(t.waiting) == log_files.MAX_RANGES
    assert _drain(router, svc)  # and it is all served


def test_a_new_download_or_another_log_replaces_what_was_waiting(router, peer, tmp_path):
    svc, _ = _service(router, tmp_path)
    _request(svc, peer, 10 * CHUNK, 3 * CHUNK)
    _request(svc, peer, 20 * CHUNK, 3 * CHUNK)
    _request(svc, peer, 0, log_files.ALL)  # the client starts over
    data = _drain(router, svc)
    assert [d.ofs for d in data] == [c * CHUNK for c in range(41)]


def test_limited_chunks_per_tick_and_end_stops(router, peer, tmp_path):
    svc, _ = _service(router, tmp_path)
    _request(svc, peer, 0, log_files.ALL)
    svc.tick(0.0)
    assert len(router.sent("LOG_DATA")) == min(41, log_files.CHUNKS_PER_TICK)
    assert svc.handle(client_msg(M.MAVLink_log_request_end_message(1, 1)), peer)
    router.clear()
    assert _drain(router, svc) == []


def test_an_expired_peer_leaves_no_transfer_behind(router, peer, tmp_path):
    """A client that went away mid-download (no LOG_REQUEST_END) must not keep the log's
    bytes in memory, nor be sent the rest."""
    svc, _ = _service(router, tmp_path)
    _request(svc, peer, 0, log_files.ALL)
    svc.tick(0.0)
    for fn in router.on_peer_expired:
        fn(peer)
    assert peer not in svc._transfers
    router.clear()
    assert _drain(router, svc) == []
