"""Small protocol duties: TIMESYNC answers, PING replies, and a NAK for MAVLink FTP.

MAVProxy asks for ``@PARAM/param.pck`` over MAVLink FTP first; an immediate NAK makes it fall
back to PARAM_REQUEST_LIST in about 1.7 s instead of waiting ~12 s (CLIENTS.md).
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router

FTP_OPCODE_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
_FTP_HEADER = struct.Struct(
    "<HBBBBBBI"
)  # seq, session, opcode, size, req_opcode, burst, pad, offset


def ftp_nak(request_payload: bytes | list[int], error: int = FTP_ERR_UNKNOWN_COMMAND) -> list[int]:
    """The FTP payload (251 bytes) that refuses ``request_payload``."""
    raw = bytes(request_payload)[: _FTP_HEADER.size].ljust(_FTP_HEADER.size, b"\0")
    seq, session, opcode, _size, _req, _burst, _pad, _offset = _FTP_HEADER.unpack(raw)
    head = _FTP_HEADER.pack((seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0)
    return list((head + bytes([error])).ljust(251, b"\0"))


class HousekeepingService:
    def __init__(self, router: Router, clock_ns: Callable[[], int]) -> None:
        """``clock_ns()`` is the vehicle's time in ns (from the scheduler) for TIMESYNC."""
        self.router = router
        self.clock_ns = clock_ns

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_TIMESYNC:
            if msg.tc1 == 0:  # a request; tc1 != 0 is someone's answer
                self.router.send(
                    M.MAVLink_timesync_message(self.clock_ns(), msg.ts1),
                    peer,
                )
            return True
        if mid == M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            self.router.send(
                M.MAVLink_file_transfer_protocol_message(
                    0, peer.sysid, peer.compid, ftp_nak(msg.payload)
                ),
                peer,
            )
            return True
        if mid == M.MAVLINK_MSG_ID_PING:
            if msg.target_system == 0:
                self.router.send(
                    M.MAVLink_ping_message(msg.time_usec, msg.seq, peer.sysid, peer.compid), peer
                )
            return True
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return True  # the router already noted it (GCS link-loss clock)
        if mid == M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM:
            return True  # legacy (MAVProxy): our streams run at their configured rates
        return False

    def tick(self, now_s: float) -> None:
        return None
