"""The vehicle's parameter metadata (autopilot/mavlink/component_metadata.py) and the ground
station's reader of it (gcs_tui.param_meta, gcs_tui.ftp_client), without a network.

The end-to-end path (REQUEST_MESSAGE, COMPONENT_METADATA, MAVLink FTP over UDP against the
real emulator) is in test_e2e_tools.py.
"""

from __future__ import annotations

import json
import struct
import zlib

from autopilot.mavlink.codec import M
from autopilot.mavlink.component_metadata import (
    GENERAL_PATH,
    PARAMETER_PATH,
    ComponentMetadataMessage,
    ComponentMetadataService,
    parameter_metadata,
)
from autopilot.parameters import DEFAULT_DEFS
from gcs_tui.mav import MAVLink_component_metadata_message, mavlink2
from gcs_tui.param_meta import parameter_uri, parse_parameter_metadata

HEAD = struct.Struct("<HBBBBBBI")


class _Router:
    sysid = 1

    def __init__(self) -> None:
        self.sent: list = []

    def send(self, msg, peer=None) -> None:
        self.sent.append(msg)


class _Peer:
    sysid, compid = 255, 190


def ftp(op: int, session: int = 0, data: bytes = b"", offset: int = 0, size: int | None = None):
    n = len(data) if size is None else size
    payload = list((HEAD.pack(7, session, op, n, 0, 0, 0, offset) + data).ljust(251, b"\0"))
    return M.MAVLink_file_transfer_protocol_message(0, 1, 1, payload)


def answer(msg) -> tuple:
    raw = bytes(msg.payload)
    _seq, session, op, size, req, burst, _, offset = HEAD.unpack_from(raw)
    return op, req, session, offset, raw[HEAD.size : HEAD.size + size], burst


def read_file(svc, router, path: str) -> bytes:
    assert svc.handle(ftp(4, data=path.encode() + b"\0"), _Peer())
    op, req, session, _, body, _ = answer(router.sent[-1])
    assert (op, req) == (128, 4)
    size = struct.unpack("<I", body[:4])[0]
    out = b""
    while len(out) < size:
        assert svc.handle(ftp(5, session, offset=len(out), size=239), _Peer())
        op, req, _, offset, body, _ = answer(router.sent[-1])
        assert (op, req, offset) == (128, 5, len(out))
        out += body
    assert svc.handle(ftp(1, session), _Peer())
    return out


def test_parameter_metadata_carries_units_range_default_description_and_values():
    doc = parameter_metadata(DEFAULT_DEFS)
    by = {p["name"]: p for p in doc["parameters"]}
    defs = {d.name: d for d in DEFAULT_DEFS}
    ctl, ctl_def = by["CTL_TYPE"], defs["CTL_TYPE"]
    assert ctl["type"] == "Int32" and ctl["default"] == ctl_def.default
    assert ctl["max"] == ctl_def.max and ctl["max"] >= 1
    assert {"value": 1, "description": "arst"} in ctl["values"]
    slow, sd = by["CTL_POLE_SLOW"], defs["CTL_POLE_SLOW"]
    assert (slow["units"], slow["min"], slow["max"], slow["default"]) == (
        "rad/s", sd.min, sd.max, sd.default,
    )  # fmt: skip
    assert slow["shortDesc"] == sd.description
    meta = parse_parameter_metadata(json.dumps(doc))
    assert meta["CTL_POLE_SLOW"].range_text() == f"{sd.min:g}…{sd.max:g}"
    assert (
        meta["CTL_POLE_SLOW"].check(sd.max + 1) == f"CTL_POLE_SLOW must be at most {sd.max:g} rad/s"
    )
    assert meta["CTL_TYPE"].value_label(1.0) == "arst"


def test_the_files_are_served_over_mavlink_ftp_with_matching_crcs():
    router = _Router()
    svc = ComponentMetadataService(router, DEFAULT_DEFS, lambda: 1234)
    (cm,) = svc.component_metadata()
    assert cm.uri == "mftp://etc/extras/component_general.json"
    general = read_file(svc, router, GENERAL_PATH)
    assert zlib.crc32(general) == cm.file_crc
    uri = parameter_uri(general)
    assert uri == "mftp://etc/extras/parameters.json"
    params = read_file(svc, router, PARAMETER_PATH)
    entry = next(e for e in json.loads(general)["metadataTypes"] if e["type"] == 1)
    assert zlib.crc32(params) == entry["fileCrc"]
    assert len(parse_parameter_metadata(params)) == len(DEFAULT_DEFS)


def test_burst_read_sends_the_file_in_order_and_marks_the_last_packet():
    router = _Router()
    svc = ComponentMetadataService(router, DEFAULT_DEFS, lambda: 0)
    svc.handle(ftp(4, data=PARAMETER_PATH.encode()), _Peer())
    _, _, session, _, body, _ = answer(router.sent[-1])
    size = struct.unpack("<I", body[:4])[0]
    out = b""
    while len(out) < size:
        router.sent.clear()
        assert svc.handle(ftp(15, session, offset=len(out)), _Peer())
        for msg in router.sent:
            op, req, _, offset, body, burst = answer(msg)
            assert (op, req, offset) == (128, 15, len(out))
            out += body
        assert burst == 1  # the last packet of each burst says so
    assert out == svc.files[PARAMETER_PATH]


def test_other_ftp_requests_are_left_to_housekeeping_and_bad_reads_are_refused():
    router = _Router()
    svc = ComponentMetadataService(router, DEFAULT_DEFS, lambda: 0)
    assert not svc.handle(ftp(4, data=b"@PARAM/param.pck"), _Peer())  # MAVProxy: NAK'd there
    assert not svc.handle(ftp(5, session=3, size=10), _Peer())  # not a session of ours
    svc.handle(ftp(4, data=GENERAL_PATH.encode()), _Peer())
    _, _, session, _, _, _ = answer(router.sent[-1])
    assert svc.handle(ftp(5, session, offset=10**6, size=10), _Peer())
    op, req, _, _, body, _ = answer(router.sent[-1])
    assert (op, req, body[0]) == (129, 5, 6)  # NAK, end of file


def test_the_ground_station_decodes_component_metadata():
    """The message class the GCS registers reads what the vehicle's class packs (crc 182)."""
    vehicle = M.MAVLink(None, 1, 1)
    frame = ComponentMetadataMessage(42, 0xDEADBEEF, "mftp://etc/extras/component_general.json")
    buf = frame.pack(vehicle)
    parser = mavlink2.MAVLink(None)
    (msg,) = parser.parse_buffer(buf)
    assert isinstance(msg, MAVLink_component_metadata_message)
    assert (msg.time_boot_ms, msg.file_crc) == (42, 0xDEADBEEF)
    assert msg.uri == "mftp://etc/extras/component_general.json"
