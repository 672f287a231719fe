import math
import struct

from autopilot.mavlink.codec import M
from autopilot.mavlink.params import ParamService, decode_wire_value
from autopilot.parameters import ParamStore

from .conftest import client_msg, make_peer


def _svc(router, tmp_path=None):
    store = ParamStore()
    if tmp_path is not None:
        store.path = tmp_path / "params.toml"
    return store, ParamService(router, store, burst=10)


def test_list_streams_every_parameter_once_with_constant_count(router, peer):
    store, svc = _svc(router)
    assert svc.handle(client_msg(M.MAVLink_param_request_list_message(1, 1)), peer)
    ticks = 0
    while svc.streaming:
        svc.tick(ticks * 0.01)
        ticks += 1
    values = router.sent("PARAM_VALUE")
    assert len(values) == len(store)
    assert ticks == math.ceil(len(store) / 10)  # bounded burst per tick
    assert sorted(v.param_index for v in values) == list(range(len(store)))
    assert {v.param_count for v in values} == {len(store)}
    assert {v.param_type for v in values} == {M.MAV_PARAM_TYPE_REAL32}


def test_two_clients_listing_at_once_each_get_the_whole_list(router):
    store, svc = _svc(router)
    a, b = make_peer(255, 190, ("h", 1)), make_peer(245, 190, ("h", 2))
    svc.handle(client_msg(M.MAVLink_param_request_list_message(1, 0)), a)
    svc.tick(0.0)
    svc.handle(client_msg(M.MAVLink_param_request_list_message(1, 0)), b)
    for i in range(20):
        svc.tick(0.01 * i)
    to_a = [m for m, p in router.out if p is a]
    to_b = [m for m, p in router.out if p is b]
    assert len(to_a) == len(to_b) == len(store)


def test_read_by_index_name_and_hash_check(router, peer):
    store, svc = _svc(router)
    svc.handle(client_msg(M.MAVLink_param_request_read_message(1, 1, b"", 3)), peer)
    svc.handle(client_msg(M.MAVLink_param_request_read_message(1, 1, b"SIM_WIND_N", -1)), peer)
    svc.handle(client_msg(M.MAVLink_param_request_read_message(1, 1, b"_HASH_CHECK", -1)), peer)
    by_index, by_name, hashed = router.sent("PARAM_VALUE")
    assert by_index.param_id == store.defs[3].name and by_index.param_index == 3
    assert by_name.param_id == "SIM_WIND_N" and by_name.param_index == store.index_of("SIM_WIND_N")
    assert hashed.param_id == "_HASH_CHECK" and hashed.param_type == M.MAV_PARAM_TYPE_UINT32
    assert struct.unpack("<I", struct.pack("<f", hashed.param_value))[0] == store.hash_check()


def test_unknown_name_or_index_gets_param_error_at_once(router, peer):
    _, svc = _svc(router)
    svc.handle(client_msg(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1)), peer)
    svc.handle(client_msg(M.MAVLink_param_request_read_message(1, 1, b"", 9999)), peer)
    errs = router.sent("PARAM_ERROR")
    assert [e.error for e in errs] == [1, 1] and errs[0].param_id == "NOPE"
    assert router.sent("PARAM_VALUE") == []


def test_set_is_echoed_to_everyone_and_persisted_at_the_next_tick(router, peer, tmp_path):
    store, svc = _svc(router, tmp_path)
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 2.5, 9)), peer)
    (echo,) = router.sent("PARAM_VALUE")
    assert echo.param_id == "SIM_WIND_E" and echo.param_value == 2.5
    assert router.out[0][1] is None  # broadcast: other clients learn the change too
    assert not store.path.exists()
    svc.tick(0.01)
    assert "SIM_WIND_E = 2.5" in store.path.read_text()


def test_refused_set_echoes_the_unchanged_value_and_says_why(router, peer):
    store, svc = _svc(router)
    for bad in (math.nan, math.inf, 1e6):
        svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", bad, 9)), peer)
    echoes = router.sent("PARAM_VALUE")
    assert [e.param_value for e in echoes] == [0.0, 0.0, 0.0]
    texts = [t.text for t in router.sent("STATUSTEXT")]
    assert len(texts) == 3 and all("refused" in t for t in texts)
    assert store["SIM_WIND_E"] == 0.0


def test_integer_typed_sets_are_read_bytewise_like_px4_and_mavsdk():
    bytewise_one = struct.unpack("<f", struct.pack("<i", 1))[0]
    assert decode_wire_value(bytewise_one, M.MAV_PARAM_TYPE_INT32) == 1.0
    assert decode_wire_value(1.0, M.MAV_PARAM_TYPE_INT32) == 1.0  # ArduPilot-style plain float
    assert decode_wire_value(2.5, M.MAV_PARAM_TYPE_REAL32) == 2.5


def test_a_failed_save_is_reported_and_the_value_stays_in_force(router, peer, tmp_path):
    store, svc = _svc(router)
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the directory should be")
    store.path = blocker / "params.toml"
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 1.5, 9)), peer)
    svc.tick(0.01)
    assert svc.save_errors == 1 and store["SIM_WIND_E"] == 1.5
    assert any("not saved" in t.text for t in router.sent("STATUSTEXT"))


def test_without_a_params_file_a_set_is_kept_in_memory_with_no_error(
    router, peer, tmp_path, monkeypatch
):
    # No --params: the store has no path. Saving must be a no-op, not an attempt to replace
    # the current directory (it used to broadcast "params not saved: [Errno 16] ... -> '.'").
    monkeypatch.chdir(tmp_path)
    store, svc = _svc(router)
    assert store.path is None
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 1.5, 9)), peer)
    svc.tick(0.01)
    svc.flush()
    assert svc.save_errors == 0 and store["SIM_WIND_E"] == 1.5
    assert not router.sent("STATUSTEXT")
    assert list(tmp_path.iterdir()) == []  # no stray temporary files either
