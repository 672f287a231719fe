from pathlib import Path

import pytest

from autopilot.config import ConfigError, build_config, load_config_file, parse_speedup
from autopilot.geo import Home
from autopilot.mavlink.codec import Encoder, M
from autopilot.mavlink.tlog import TlogWriter


def test_tlog_is_readable_by_pymavlink_with_timestamps(tmp_path: Path):
    from pymavlink import mavutil

    t = [1_700_000_000_000_000]

    def clock():
        t[0] += 1000
        return t[0]

    w = TlogWriter(tmp_path, 1, clock)
    e = Encoder(1)
    for i in range(5):
        w.write(e.encode(M.MAVLink_attitude_message(i, 0.1 * i, 0, 0, 0, 0, 0)), True)
    w.write(Encoder(255, 190).encode(M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), False)
    w.close()
    log = mavutil.mavlink_connection(str(w.path))
    msgs = []
    while (m := log.recv_match()) is not None:
        msgs.append(m)
    assert [m.get_type() for m in msgs] == ["ATTITUDE"] * 5 + ["HEARTBEAT"]
    assert msgs[4].roll == pytest.approx(0.4)
    assert msgs[0]._timestamp == pytest.approx(1_700_000_000.001)


def test_geodetic_round_trip_and_scale():
    h = Home(47.397742, 8.545594, 488.0)
    lat, lon, alt = h.ned_to_geodetic(100.0, -50.0, -20.0)
    assert alt == pytest.approx(508.0)
    n, e, d = h.geodetic_to_ned(lat, lon, alt)
    assert (n, e, d) == pytest.approx((100.0, -50.0, -20.0), abs=1e-6)
    # one arc-second of latitude is about 30.9 m here
    assert h.geodetic_to_ned(h.lat_deg + 1 / 3600, h.lon_deg, 488.0)[0] == pytest.approx(
        30.9, abs=0.1
    )
    for bad in ("91,0,0", "1,2,x", "1", "nan,1,1"):
        with pytest.raises(ValueError):
            Home.parse(bad)


def test_flags_override_the_config_file(tmp_path: Path):
    f = tmp_path / "sitl.toml"
    f.write_text(
        '[sitl]\nout = ["udp:127.0.0.1:15000"]\nspeedup = "max"\nsysid = 3\nhome = "10,20,30"\n'
        "[params]\nTEL_ATT_HZ = 100\n"
    )
    base = build_config(load_config_file(f))
    assert base.speedup is None and base.sysid == 3 and base.home.alt_amsl_m == 30.0
    assert dict(base.initial_params) == {"TEL_ATT_HZ": 100.0}
    cfg = build_config({"speedup": "4", "instance": 2}, base)
    assert cfg.speedup == 4.0 and cfg.effective_sysid == 5
    assert [s.port for s in cfg.links()] == [15020]  # instance N shifts ports by 10 N


@pytest.mark.parametrize(
    "values,msg",
    [
        ({"speedup": "fast"}, "speedup"),
        ({"duration": -1}, "duration"),
        ({"sysid": 0}, "sysid"),
        ({"preset": "big"}, "preset"),
        ({"controller": "lqr"}, "controller"),  # pid and rst are real controllers now
        ({"out": ["udp:nohost"]}, "udp:HOST:PORT"),
        ({"bogus": 1}, "unknown option"),
    ],
)
def test_bad_options_are_clear_errors(values, msg):
    with pytest.raises(ConfigError, match=msg):
        build_config(values)


def test_config_file_errors(tmp_path: Path):
    with pytest.raises(ConfigError, match="not found"):
        load_config_file(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sitl\n")
    with pytest.raises(ConfigError, match="invalid"):
        load_config_file(bad)
    assert parse_speedup("max") is None and parse_speedup(2) == 2.0
