import math
import struct
import threading

from autopilot.mavlink import params as params_mod
from autopilot.mavlink.codec import M
from autopilot.mavlink.params import ParamService, decode_wire_value
from autopilot.parameters import DurableWriter, ParamStore, atomic_write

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


class _GatedWriter(DurableWriter):
    """A DurableWriter whose disk takes as long as the test says (``gate.set()``)."""

    gate = threading.Event()

    def __init__(self, path):
        super().__init__(path, write=self._slow_write)

    def _slow_write(self, path, data):
        assert _GatedWriter.gate.wait(10)
        atomic_write(path, data)


def test_set_is_echoed_to_everyone_only_once_the_value_is_on_disk(
    router, peer, tmp_path, monkeypatch
):
    # Acknowledged means durable: the echo used to go out at once and the file was written at
    # the next tick, so a kill -9 in between lost a value the client had seen acknowledged.
    monkeypatch.setattr(params_mod, "DurableWriter", _GatedWriter)
    _GatedWriter.gate.clear()
    store, svc = _svc(router, tmp_path)
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 2.5, 9)), peer)
    assert store["SIM_WIND_E"] == 2.5  # in force at once
    assert router.sent("PARAM_VALUE") == []  # but not acknowledged: nothing on disk yet
    for i in range(5):
        svc.tick(0.01 * i)
    assert router.sent("PARAM_VALUE") == [] and not store.path.exists()
    _GatedWriter.gate.set()
    svc.writer.flush()
    svc.tick(0.1)
    (echo,) = router.sent("PARAM_VALUE")
    assert echo.param_id == "SIM_WIND_E" and echo.param_value == 2.5
    assert router.out[-1][1] is None  # broadcast: other clients learn the change too
    assert "SIM_WIND_E = 2.5" in store.path.read_text()
    svc.close()


def test_a_burst_of_sets_costs_one_write_and_each_echo_carries_its_stored_value(
    router, peer, tmp_path, monkeypatch
):
    monkeypatch.setattr(params_mod, "DurableWriter", _GatedWriter)
    _GatedWriter.gate.clear()
    store, svc = _svc(router, tmp_path)
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 1.0, 9)), peer)
    svc.tick(0.0)  # snapshot 1 (E = 1) goes to the writer, which is stuck
    for v in (2.0, 3.0, 4.0):
        svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", v, 9)), peer)
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 99.0, 9)), peer)
    svc.tick(0.01)  # snapshot 2 (E = 4) waits; the refusal's echo (4) waits for it too
    assert router.sent("PARAM_VALUE") == []
    _GatedWriter.gate.set()
    svc.flush()
    echoes = [e.param_value for e in router.sent("PARAM_VALUE")]
    assert echoes == [1.0, 2.0, 3.0, 4.0, 4.0]
    assert svc.writer.writes <= 2  # the writer skips snapshots that a newer one replaces
    assert "SIM_WIND_E = 4.0" in store.path.read_text()
    svc.close()


def test_stale_temporary_files_are_removed_when_the_file_is_loaded(tmp_path):
    path = tmp_path / "params.toml"
    path.write_text("[params]\nSIM_WIND_E = 1.0\n")
    stale = [tmp_path / ".params.toml.abc123.tmp", tmp_path / ".params.toml.zz.tmp"]
    for s in stale:
        s.write_text("half a file")
    other = tmp_path / ".other.toml.x.tmp"
    other.write_text("not ours")
    warnings = ParamStore().load(path)
    assert not any(s.exists() for s in stale) and other.exists()
    assert len(warnings) == 2 and all("interrupted write" in w for w in warnings)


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


def test_integer_bytes_that_spell_a_float_nan_are_read_as_the_integer(router, peer):
    # INT32 2143289344 has the bit pattern of a float NaN: it used to be refused as "nan is
    # not finite", which names a value the client never sent.
    nan_bits = struct.unpack("<f", struct.pack("<i", 0x7FC00000))[0]
    assert math.isnan(nan_bits)
    assert decode_wire_value(nan_bits, M.MAV_PARAM_TYPE_INT32) == float(0x7FC00000)
    _, svc = _svc(router)
    msg = M.MAVLink_param_set_message(1, 1, b"SIM_NOISE", nan_bits, M.MAV_PARAM_TYPE_INT32)
    svc.handle(client_msg(msg), peer)
    (text,) = [t.text for t in router.sent("STATUSTEXT")]
    assert "2.14329e+09" in text and "nan" not in text


def test_a_failed_save_is_reported_and_the_change_undone(router, peer, tmp_path):
    # Nothing acknowledged may be lost at a restart: a change that cannot be stored is put
    # back (and the old value echoed) instead of staying in force unsaved.
    store, svc = _svc(router)
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the directory should be")
    store.path = blocker / "params.toml"
    svc.handle(client_msg(M.MAVLink_param_set_message(1, 1, b"SIM_WIND_E", 1.5, 9)), peer)
    svc.flush()
    assert svc.save_errors == 1 and store["SIM_WIND_E"] == 0.0
    assert [e.param_value for e in router.sent("PARAM_VALUE")] == [0.0]
    said = "".join(t.text for t in router.sent("STATUSTEXT"))
    assert "not saved, undone: SIM_WIND_E" in said
    svc.close()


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
