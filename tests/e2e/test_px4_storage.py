"""PREFLIGHT_STORAGE with a real client (pymavlink, as QGC and MAVProxy send it): write, reset
to defaults, read back the --params file; refusals say why."""

from __future__ import annotations

import time
import tomllib

import pytest

from .conftest import gcs_connection

pytestmark = pytest.mark.e2e

PREFLIGHT_STORAGE = 245


def ack_and_texts(conn, cmd, *p, timeout=10.0):
    conn.mav.command_long_send(1, 1, cmd, 0, *(list(p) + [float("nan")] * (7 - len(p))))
    texts = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.2)
        if m is None:
            continue
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        elif m.command == cmd:
            return m.result, " ".join(texts)
    raise TimeoutError(f"no COMMAND_ACK for {cmd}")


def param(conn, name, timeout=5.0):
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None and m.param_id == name:
            return m.param_value
    raise TimeoutError(name)


def set_param(conn, name, value):
    conn.mav.param_set_send(1, 1, name.encode(), value, 9)
    end = time.monotonic() + 5
    while time.monotonic() < end:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None and m.param_id == name and m.param_value == pytest.approx(value):
            return
    raise TimeoutError(name)


def test_preflight_storage_write_reset_read(sitl_factory, tmp_path):
    sitl = sitl_factory()
    conn = gcs_connection(sitl)
    path = sitl.workdir / "params.toml"
    set_param(conn, "MPC_XY_CRUISE", 3.5)
    assert ack_and_texts(conn, PREFLIGHT_STORAGE, 1, 0)[0] == 0  # write
    assert tomllib.loads(path.read_text())["params"]["MPC_XY_CRUISE"] == 3.5

    res, text = ack_and_texts(conn, PREFLIGHT_STORAGE, 2, 0)  # reset to defaults
    assert res == 0 and "reset to defaults" in text
    assert param(conn, "MPC_XY_CRUISE") == pytest.approx(5.0)
    assert "MPC_XY_CRUISE" not in tomllib.loads(path.read_text()).get("params", {})

    # an edited file is read back on request (PX4's "load parameters from storage")
    path.write_text("[params]\nMPC_XY_CRUISE = 4.25\nRTL_RETURN_ALT = 40\n")
    res, text = ack_and_texts(conn, PREFLIGHT_STORAGE, 0, 0)
    assert res == 0 and "2 changed" in text, text
    assert param(conn, "MPC_XY_CRUISE") == pytest.approx(4.25)
    assert param(conn, "RTL_RETURN_ALT") == pytest.approx(40.0)

    path.write_text("[params]\nMPC_XY_CRUISE = 400\n")  # out of range: nothing changes
    res, text = ack_and_texts(conn, PREFLIGHT_STORAGE, 0, 0)
    assert res == 4 and "MPC_XY_CRUISE" in text, text
    assert param(conn, "MPC_XY_CRUISE") == pytest.approx(4.25)

    res, text = ack_and_texts(conn, PREFLIGHT_STORAGE, 3, 0)
    assert res == 3 and "sensor calibration" in text
    res, text = ack_and_texts(conn, PREFLIGHT_STORAGE, 7, 0)
    assert res == 2 and "param1" in text
