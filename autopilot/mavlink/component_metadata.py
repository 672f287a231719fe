"""Parameter metadata the PX4 / QGroundControl way: COMPONENT_METADATA + MAVLink FTP.

A ground station asks ``REQUEST_MESSAGE(COMPONENT_METADATA)``; the answer carries the MAVLink
FTP URI and CRC32 of the *general* metadata file. That JSON lists the other metadata files; here
one: the parameter metadata (``COMP_METADATA_TYPE_PARAMETER``), generated from the vehicle's
:class:`~autopilot.parameters.ParamDef` table (units, range, default, description, named values)
in PX4's ``parameters.json`` schema, which QGroundControl reads for PX4 vehicles.

Both files are served read-only over MAVLink FTP (OpenFileRO, ReadFile, BurstReadFile,
CalcFileCRC32, TerminateSession, ResetSessions). Every other FTP request is left to the
housekeeping service, which NAKs it (MAVProxy then falls back to the parameter protocol fast).
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable, Iterable

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router
from autopilot.parameters import ParamDef

MSG_ID_COMPONENT_METADATA = 397
COMPONENT_METADATA_CRC_EXTRA = (
    182  # common.xml COMPONENT_METADATA (mavlink_msg_component_metadata.h)
)
COMP_METADATA_TYPE_PARAMETER = 1
GENERAL_PATH = "/etc/extras/component_general.json"
PARAMETER_PATH = "/etc/extras/parameters.json"

# MAVLink FTP (https://mavlink.io/en/services/ftp.html)
OP_TERMINATE, OP_RESET, OP_OPEN_RO, OP_READ, OP_CRC32, OP_BURST = 1, 2, 4, 5, 14, 15
OP_ACK, OP_NAK = 128, 129
ERR_FAIL, ERR_INVALID_SESSION, ERR_NO_SESSIONS, ERR_EOF, ERR_NOT_FOUND = 1, 4, 5, 6, 10
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst, pad, offset
DATA_MAX = 251 - _HEADER.size  # 239 bytes of data per FILE_TRANSFER_PROTOCOL
BURST_CHUNKS = 32  # packets per BurstReadFile answer (the client asks again for the rest)
MAX_SESSIONS = 4


class ComponentMetadataMessage(M.MAVLink_message):
    """COMPONENT_METADATA (397): the pinned pymavlink has no class for it, so this one message
    is defined here with the common.xml wire layout (uint32, uint32, char[100])."""

    id = MSG_ID_COMPONENT_METADATA
    msgname = "COMPONENT_METADATA"
    fieldnames = ("time_boot_ms", "file_crc", "uri")
    crc_extra = COMPONENT_METADATA_CRC_EXTRA
    _packer = struct.Struct("<II100s")

    def __init__(self, time_boot_ms: int, file_crc: int, uri: str) -> None:
        M.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = list(self.fieldnames)
        self.time_boot_ms = time_boot_ms
        self.file_crc = file_crc
        self.uri = uri

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self._packer.pack(
            self.time_boot_ms & 0xFFFFFFFF, self.file_crc & 0xFFFFFFFF, self.uri.encode("ascii")
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def parameter_metadata(defs: Iterable[ParamDef]) -> dict:
    """PX4's parameters.json document for ``defs``."""
    out = []
    for d in defs:
        entry: dict = {
            "name": d.name,
            "type": "Int32" if d.integer else "Float",
            "default": int(d.default) if d.integer else d.default,
            "min": int(d.min) if d.integer else d.min,
            "max": int(d.max) if d.integer else d.max,
            "shortDesc": d.description,
            "group": d.group or d.name.split("_", 1)[0],
        }
        if d.units:
            entry["units"] = d.units
        if d.choices:
            entry["values"] = [{"value": v, "description": n} for v, n in d.choices]
        out.append(entry)
    return {"version": 1, "parameters": out}


def _crc32(data: bytes) -> int:
    return zlib.crc32(data) & 0xFFFFFFFF


class ComponentMetadataService:
    """Router service: serves the metadata files over MAVLink FTP; ``component_metadata()``
    builds the COMPONENT_METADATA answer (registered as a REQUEST_MESSAGE builder)."""

    def __init__(
        self, router: Router, defs: Iterable[ParamDef] | Callable[[], Iterable[ParamDef]],
        boot_ms: Callable[[], int],
        vendor: str = "trirotor-sitl", model: str = "tri-rotor (emulated)",
    ) -> None:  # fmt: skip
        self.router = router
        self.boot_ms = boot_ms
        self._defs = defs
        self._vendor, self._model = vendor, model
        self._files: dict[str, bytes] | None = None
        self._sessions: dict[int, str] = {}

    @property
    def files(self) -> dict[str, bytes]:
        """path -> content, built at the first request (every ParamDef is registered by then)."""
        if self._files is None:
            self._files = self._build()
        return self._files

    def _build(self) -> dict[str, bytes]:
        defs = self._defs() if callable(self._defs) else self._defs
        vendor, model = self._vendor, self._model
        params = json.dumps(parameter_metadata(defs), separators=(",", ":")).encode()
        general = {
            "version": 1,
            "vendorName": vendor,
            "modelName": model,
            "metadataTypes": [
                {
                    "type": COMP_METADATA_TYPE_PARAMETER,
                    "uri": f"mftp://{PARAMETER_PATH.lstrip('/')}",
                    "fileCrc": _crc32(params),
                }
            ],
        }
        general_bytes = json.dumps(general, separators=(",", ":")).encode()
        return {GENERAL_PATH: general_bytes, PARAMETER_PATH: params}

    def component_metadata(self) -> list:
        data = self.files[GENERAL_PATH]
        uri = f"mftp://{GENERAL_PATH.lstrip('/')}"
        return [ComponentMetadataMessage(self.boot_ms(), _crc32(data), uri)]

    # -- FTP --------------------------------------------------------------------------------
    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        if msg.get_msgId() != M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            return False
        if msg.target_system not in (0, self.router.sysid):
            return False
        raw = bytes(msg.payload)[:251].ljust(251, b"\0")
        seq, session, op, size, _req, _burst, _pad, offset = _HEADER.unpack_from(raw)
        data = raw[_HEADER.size : _HEADER.size + min(size, DATA_MAX)]
        if op == OP_OPEN_RO:
            path = _path(data)
            if path not in self.files:
                return False  # not ours: housekeeping NAKs it (FileNotFound / unknown)
            if len(self._sessions) >= MAX_SESSIONS:
                self._reply(peer, seq, session, OP_NAK, op, bytes([ERR_NO_SESSIONS]))
                return True
            sid = next(i for i in range(MAX_SESSIONS) if i not in self._sessions)
            self._sessions[sid] = path
            self._reply(peer, seq, sid, OP_ACK, op, struct.pack("<I", len(self.files[path])))
            return True
        if op == OP_CRC32:
            path = _path(data)
            if path not in self.files:
                return False
            self._reply(peer, seq, session, OP_ACK, op, struct.pack("<I", _crc32(self.files[path])))
            return True
        if op in (OP_READ, OP_BURST, OP_TERMINATE):
            if session not in self._sessions:
                return False  # someone else's session (housekeeping NAKs it)
            if op == OP_TERMINATE:
                del self._sessions[session]
                self._reply(peer, seq, session, OP_ACK, op, b"")
                return True
            content = self.files[self._sessions[session]]
            if offset >= len(content):
                self._reply(peer, seq, session, OP_NAK, op, bytes([ERR_EOF]), offset)
                return True
            if op == OP_READ:
                n = min(size or DATA_MAX, DATA_MAX)
                self._reply(peer, seq, session, OP_ACK, op, content[offset : offset + n], offset)
                return True
            for k in range(BURST_CHUNKS):
                start = offset + k * DATA_MAX
                chunk = content[start : start + DATA_MAX]
                last = k == BURST_CHUNKS - 1 or start + DATA_MAX >= len(content)
                self._reply(peer, seq + k, session, OP_ACK, op, chunk, start, burst=int(last))
                if last:
                    break
            return True
        if op == OP_RESET:
            self._sessions.clear()
            return False  # answered (NAK) by housekeeping, as before: MAVProxy's fallback path
        return False

    def _reply(
        self, peer: Peer, seq: int, session: int, op: int, req: int, data: bytes,
        offset: int = 0, burst: int = 0,
    ) -> None:  # fmt: skip
        head = _HEADER.pack((seq + 1) & 0xFFFF, session, op, len(data), req, burst, 0, offset)
        payload = list((head + data).ljust(251, b"\0"))
        self.router.send(
            M.MAVLink_file_transfer_protocol_message(0, peer.sysid, peer.compid, payload), peer
        )

    def tick(self, now_s: float) -> None:
        return None


def _path(data: bytes) -> str:
    """An FTP path as a client sends it ('/etc/…', 'etc/…', '@MAV_COMP/…'), normalised."""
    text = data.split(b"\0", 1)[0].decode("utf-8", "replace").strip()
    if text.startswith("mftp://"):
        text = text[len("mftp://") :]
    if text.startswith("[") and "]" in text:  # mftp://[;comp=1]/etc/…
        text = text[text.index("]") + 1 :]
    return "/" + text.lstrip("/")
