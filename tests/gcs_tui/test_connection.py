"""Connection strings and link opening errors."""

import socket

import pytest

from gcs_tui.connection import (
    ConnectionSpec,
    ConnectionStringError,
    LinkOpenError,
    open_link,
    parse_connection,
)
from tests.gcs_tui.conftest import free_port


def test_udp_forms():
    assert parse_connection("udpin:0.0.0.0:14550") == ConnectionSpec("udpin", "0.0.0.0", 14550)
    assert parse_connection("udpout:127.0.0.1:14555") == ConnectionSpec(
        "udpout", "127.0.0.1", 14555
    )
    assert parse_connection("udp:127.0.0.1:14550").kind == "udpin"  # MAVProxy's meaning
    assert str(parse_connection(" UDPIN:localhost:9000 ")) == "udpin:localhost:9000"


def test_serial_forms():
    assert parse_connection("/dev/ttyUSB0:921600") == ConnectionSpec(
        "serial", device="/dev/ttyUSB0", baud=921600
    )
    s = parse_connection("serial:/dev/ttyACM0")
    assert (s.device, s.baud) == ("/dev/ttyACM0", 57600)


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "empty"),
        ("tcp:127.0.0.1:5760", "unknown connection string"),
        ("udpin:14550", "missing HOST:PORT"),
        ("udpin:127.0.0.1:port", "not a number"),
        ("udpin:127.0.0.1:70000", "outside 1-65535"),
        ("udpout:no-such-host.invalid:14550", "unknown host"),
        ("/dev/ttyUSB0:12", "implausible"),
        ("serial:", "missing serial device"),
    ],
)
def test_bad_connection_strings_say_what_is_wrong(text, words):
    with pytest.raises(ConnectionStringError, match=words):
        parse_connection(text)


def test_a_port_already_in_use_is_reported_not_shared():
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as pymavlink binds
    holder.bind(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    try:
        with pytest.raises(LinkOpenError, match="already in use"):
            open_link(parse_connection(f"udpin:127.0.0.1:{port}"))
    finally:
        holder.close()


def test_missing_serial_device_is_a_clear_error():
    with pytest.raises(LinkOpenError, match="cannot open serial:/dev/does-not-exist"):
        open_link(parse_connection("/dev/does-not-exist:57600"))


def test_udpin_opens_on_a_free_port():
    port = free_port()
    conn = open_link(parse_connection(f"udpin:127.0.0.1:{port}"))
    try:
        assert conn.port.getsockname() == ("127.0.0.1", port)
    finally:
        conn.close()
