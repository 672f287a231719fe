"""The ULog writer against PX4's own parser (pyulog)."""

from __future__ import annotations

import math

import pytest

from autopilot.ulog import UlogError, UlogWriter

pyulog = pytest.importorskip("pyulog")


def test_written_file_reads_back_in_pyulog(tmp_path):
    path = tmp_path / "f.ulg"
    w = UlogWriter(path, 1_000_000)
    w.add_info("sys_name", "trirotor-sitl")
    w.add_info("time_ref_utc", 0)
    w.add_parameter("MPC_XY_CRUISE", 5.0)
    att = w.add_topic("vehicle_attitude", [("float[4]", "q")])
    st = w.add_topic("vehicle_status", [("uint8_t", "nav_state"), ("bool", "failsafe")])
    pos = w.add_topic("vehicle_global_position", [("double", "lat"), ("float", "alt")])
    for i in range(5000):  # several writer-thread buffers
        t = 1_000_000 + i * 20_000
        w.write(att, t, 1.0, 0.0, 0.0, math.sin(i * 1e-3))
        w.write(pos, t, 47.398 + i * 1e-9, 500.0 + i)
        if i % 10 == 0:
            w.write(st, t, 14, i % 20 == 0)
    w.log(4, 1_500_000, "failsafe: something")
    w.add_parameter("MPC_XY_CRUISE", 3.0)  # a change in flight
    size = w.close()
    assert size == path.stat().st_size

    u = pyulog.ULog(str(path))
    assert u.start_timestamp == 1_000_000
    assert u.msg_info_dict["sys_name"] == "trirotor-sitl"
    assert u.initial_parameters["MPC_XY_CRUISE"] == 5.0
    assert [(n, v) for _, n, v in u.changed_parameters] == [("MPC_XY_CRUISE", 3.0)]
    a = u.get_dataset("vehicle_attitude").data
    assert len(a["timestamp"]) == 5000
    assert a["q[3]"][1000] == pytest.approx(math.sin(1.0), rel=1e-6)
    g = u.get_dataset("vehicle_global_position").data
    assert g["lat"][4999] == 47.398 + 4999 * 1e-9  # doubles stay doubles
    s = u.get_dataset("vehicle_status").data
    assert list(s["nav_state"][:2]) == [14, 14] and list(s["failsafe"][:2]) == [1, 0]
    assert [m.message for m in u.logged_messages] == ["failsafe: something"]
    assert u.logged_messages[0].log_level == 4 + ord("0")


def test_definitions_after_data_are_refused(tmp_path):
    w = UlogWriter(tmp_path / "g.ulg", 0)
    t = w.add_topic("a", [("float", "x")])
    w.write(t, 1, 2.0)
    with pytest.raises(UlogError, match="before the first data"):
        w.add_topic("b", [("float", "y")])
    with pytest.raises(UlogError, match="unknown type"):
        UlogWriter(tmp_path / "h.ulg", 0).add_topic("c", [("float16", "y")])
    w.close()


def test_write_error_is_reported_at_close(tmp_path):
    w = UlogWriter(tmp_path / "e.ulg", 0)
    t = w.add_topic("a", [("float", "x")])
    real = w._f

    class FullDisk:
        def write(self, chunk):
            raise OSError(28, "No space left on device")

        def flush(self):
            pass

        def close(self):
            real.close()

    w._f = FullDisk()
    for i in range(20000):
        w.write(t, i, 1.0)  # never raises in the loop
    with pytest.raises(OSError, match="No space"):
        w.close()
