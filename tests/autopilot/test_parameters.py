import math
import os
import struct
import zlib
from pathlib import Path

import pytest

from autopilot.parameters import DEFAULT_DEFS, ParamsError, ParamStore, atomic_write


def test_table_is_valid_real32_sized_and_documented():
    store = ParamStore()
    assert len(store) == len(DEFAULT_DEFS) > 40
    for d in DEFAULT_DEFS:
        assert 0 < len(d.name) <= 16 and d.description
        assert d.min <= d.default <= d.max
        # REAL32 on the wire: the default survives a float32 round trip within its range
        f32 = struct.unpack("<f", struct.pack("<f", d.default))[0]
        assert d.check(f32) is None or d.integer is False
    for needed in (
        "CTL_TYPE",
        "CTL_RATE_HZ",
        "CTL_POLE_SLOW",
        "CTL_ADAPT_G0",
        "CTL_FUZZY",
        "COM_OF_LOSS_T",
        "COM_DL_LOSS_T",
        "NAV_DLL_ACT",
        "TEL_ATT_HZ",
        "SIM_WIND_N",
        "SIM_NOISE",
        "SIM_MOT1_EFF",
        "SIM_SRV_STUCK",
    ):
        assert needed in store


@pytest.mark.parametrize(
    "name,value,why",
    [
        ("SIM_WIND_N", math.nan, "not finite"),
        ("SIM_WIND_N", math.inf, "not finite"),
        ("SIM_WIND_N", 31.0, "outside"),
        ("CTL_TYPE", 0.5, "whole number"),
        ("CTL_RATE_HZ", 200.0, "not one of"),
        ("NO_SUCH", 1.0, "unknown"),
    ],
)
def test_invalid_values_are_refused_and_leave_the_value_unchanged(name, value, why):
    store = ParamStore()
    before = dict(store.values)
    reason = store.set(name, value)
    assert reason is not None and why in reason
    assert store.values == before


def test_listeners_and_validators_run_on_change_only():
    store = ParamStore()
    seen = []
    store.on_change("SIM_", lambda n, v: seen.append((n, v)))
    store.add_validator("SIM_WIND_E", lambda n, v: "no east wind today" if v > 5 else None)
    assert store.set("SIM_WIND_N", 3.0) is None
    assert store.set("SIM_WIND_N", 3.0) is None  # same value: no second notification
    assert "no east wind" in store.set("SIM_WIND_E", 6.0)
    assert seen == [("SIM_WIND_N", 3.0)]


def test_persistence_round_trip_keeps_only_changes(tmp_path: Path):
    path = tmp_path / "p.toml"
    a = ParamStore()
    a.path = path
    a.set("SIM_WIND_N", 4.5)
    a.set("TEL_ATT_HZ", 100)
    a.save()
    text = path.read_text()
    assert "SIM_WIND_N = 4.5" in text and "SIM_WIND_E" not in text
    b = ParamStore()
    assert b.load(path) == []
    assert b["SIM_WIND_N"] == 4.5 and b["TEL_ATT_HZ"] == 100.0 and b["SIM_WIND_E"] == 0.0
    assert list(tmp_path.iterdir()) == [path]  # no temporary files left behind


def test_corrupt_or_invalid_file_is_an_error_not_a_silent_reset(tmp_path: Path):
    path = tmp_path / "p.toml"
    path.write_text("[params]\nSIM_WIND_N = 4.5\nthis is not toml")
    with pytest.raises(ParamsError, match="corrupt"):
        ParamStore().load(path)
    path.write_text("[params]\nSIM_WIND_N = 4.5\nSIM_WIND_E = 99.0\n")
    s = ParamStore()
    with pytest.raises(ParamsError, match="SIM_WIND_E"):
        s.load(path)
    assert s["SIM_WIND_N"] == 0.0  # all or nothing
    path.write_text('[params]\nSIM_WIND_N = "fast"\n')
    with pytest.raises(ParamsError, match="not a number"):
        ParamStore().load(path)


def test_unknown_names_in_the_file_are_kept_on_save(tmp_path: Path):
    path = tmp_path / "p.toml"
    path.write_text("[params]\nFUTURE_PARAM = 3.0\nSIM_WIND_N = 1.0\n")
    s = ParamStore()
    warnings = s.load(path)
    assert any("FUTURE_PARAM" in w for w in warnings)
    s.set("SIM_WIND_E", 2.0)
    s.save()
    again = path.read_text()
    assert "FUTURE_PARAM = 3.0" in again and "SIM_WIND_E = 2.0" in again


def test_atomic_write_never_leaves_a_half_file(tmp_path: Path, monkeypatch):
    path = tmp_path / "p.toml"
    path.write_bytes(b"old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        atomic_write(path, b"new contents")
    assert path.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [path]


def test_hash_check_is_px4_crc32_over_names_and_float_bytes():
    s = ParamStore()
    crc = 0
    for d in s.defs:
        crc = zlib.crc32(d.name.encode(), crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF
        crc = zlib.crc32(struct.pack("<f", s[d.name]), crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF
    assert s.hash_check() == crc
    h0 = s.hash_check()
    s.set("SIM_WIND_N", 1.0)
    assert s.hash_check() != h0
