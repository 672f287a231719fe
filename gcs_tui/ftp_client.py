"""A small MAVLink FTP client: read one file (OpenFileRO, ReadFile, TerminateSession).

Used for the vehicle's component metadata (``mftp://`` URIs). Each request is retried on
silence; a NAK ends the read with its error (FileNotFound, EOF before the size ...).
"""

from __future__ import annotations

import lzma
import struct
from typing import TYPE_CHECKING

from gcs_tui.errors import NoAnswerError, TransactionError

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst, pad, offset
DATA_MAX = 251 - _HEADER.size
OP_TERMINATE, OP_OPEN_RO, OP_READ = 1, 4, 5
OP_ACK, OP_NAK = 128, 129
ERRORS = {1: "failed", 2: "failed (errno)", 3: "invalid data size", 4: "invalid session",
          5: "no sessions available", 6: "end of file", 7: "unknown command",
          8: "file exists", 9: "file protected", 10: "file not found"}  # fmt: skip
MAX_FILE = 4 * 1024 * 1024


class FtpError(TransactionError):
    """A file the vehicle would not (or could not) send."""


def uri_path(uri: str) -> str:
    """'mftp://[;comp=1]/etc/x.json' or 'mftp://etc/x.json' -> '/etc/x.json'."""
    if not uri.startswith("mftp://"):
        raise FtpError(f"{uri!r} is not a MAVLink FTP URI")
    rest = uri[len("mftp://") :]
    if rest.startswith("[") and "]" in rest:
        rest = rest[rest.index("]") + 1 :]
    return "/" + rest.lstrip("/")


class FtpClient:
    def __init__(self, link: Transport) -> None:
        self.link = link
        self._seq = 0

    def _request(
        self, session: int, op: int, data: bytes = b"", offset: int = 0,
        size: int | None = None, timeout_s: float = 1.0, retries: int = 3,
    ):  # fmt: skip
        link = self.link
        sysid, compid = link.target()
        w = link.waiter("FILE_TRANSFER_PROTOCOL")
        try:
            for _ in range(retries):
                self._seq = (self._seq + 1) & 0xFFFF
                seq = self._seq
                n = len(data) if size is None else size
                head = _HEADER.pack(seq, session, op, n, 0, 0, 0, offset)
                payload = list((head + data).ljust(251, b"\0"))
                link.send("file_transfer_protocol_send", 0, sysid, compid, payload)
                while True:
                    m = w.get(timeout_s)
                    if m is None:
                        break
                    raw = bytes(m.payload)
                    rseq, rsess, rop, rsize, rreq, _b, _p, roff = _HEADER.unpack_from(raw)
                    if rreq != op or rseq != (seq + 1) & 0xFFFF:
                        continue  # an answer to something else (or an old retry)
                    body = raw[_HEADER.size : _HEADER.size + rsize]
                    if rop == OP_NAK:
                        code = body[0] if body else 1
                        raise FtpError(f"MAVLink FTP: {ERRORS.get(code, f'error {code}')}")
                    return rsess, roff, body
        finally:
            link.drop(w)
        raise NoAnswerError("MAVLink FTP: the vehicle did not answer")

    def read(self, path: str) -> bytes:
        """The whole file at ``path`` (an ``.xz`` file is decompressed)."""
        session, _, body = self._request(0, OP_OPEN_RO, path.encode() + b"\0")
        if len(body) < 4:
            raise FtpError("MAVLink FTP: OpenFileRO answer without a file size")
        size = struct.unpack("<I", body[:4])[0]
        if size > MAX_FILE:
            raise FtpError(f"MAVLink FTP: {path} is {size} bytes, more than this client reads")
        out = bytearray()
        try:
            while len(out) < size:
                _, off, chunk = self._request(session, OP_READ, b"", len(out), DATA_MAX)
                if off != len(out) or not chunk:
                    raise FtpError(f"MAVLink FTP: {path}: read at {len(out)} answered {off}")
                out += chunk
        finally:
            try:
                self._request(session, OP_TERMINATE, retries=1)
            except TransactionError:
                pass  # the vehicle times sessions out itself
        data = bytes(out[:size])
        if path.endswith(".xz"):
            try:
                data = lzma.decompress(data)
            except lzma.LZMAError as exc:
                raise FtpError(f"{path}: not valid xz ({exc})") from None
        return data
