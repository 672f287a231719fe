"""The MAVLink parameter protocol over a :class:`~autopilot.parameters.ParamStore`.

- PARAM_REQUEST_LIST: every PARAM_VALUE, constant ``param_count``, 0-based ``param_index``,
  streamed per peer (``burst`` per tick) so a list never stalls the control loop and two
  clients listing at once each get the whole list.
- PARAM_REQUEST_READ by index, or by name (index -1). ``_HASH_CHECK`` (QGC's cache check for
  PX4) is answered at once with the PX4 hash (type UINT32, raw bits in the float field).
  An unknown name or index gets PARAM_ERROR right away instead of a client timeout.
- PARAM_SET: validated by the store; acknowledged by the echoed PARAM_VALUE to every peer (the
  new value, or the unchanged one when refused, plus a STATUSTEXT saying why).
- Changes are persisted (atomically) at the next tick, so a burst of sets writes once.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from collections.abc import Callable

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router
from autopilot.parameters import ParamsError, ParamStore

REAL32 = M.MAV_PARAM_TYPE_REAL32
_INT_TYPES = {
    M.MAV_PARAM_TYPE_UINT8: "<B",
    M.MAV_PARAM_TYPE_INT8: "<b",
    M.MAV_PARAM_TYPE_UINT16: "<H",
    M.MAV_PARAM_TYPE_INT16: "<h",
    M.MAV_PARAM_TYPE_UINT32: "<I",
    M.MAV_PARAM_TYPE_INT32: "<i",
}
HASH_CHECK = "_HASH_CHECK"
# PARAM_ERROR codes (development.xml MAV_PARAM_ERROR)
_ERR_DOES_NOT_EXIST = 1
_ERR_VALUE_OUT_OF_RANGE = 2


def decode_wire_value(value: float, param_type: int) -> float:
    """The number a client meant: REAL32 as is; integer types bytewise (PX4/MAVSDK style),
    falling back to the plain float when the bytes give nonsense (ArduPilot-style clients)."""
    fmt = _INT_TYPES.get(param_type)
    if fmt is None or not math.isfinite(value):
        return value
    raw = struct.pack("<f", value)
    as_int = struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]
    if value == round(value) and abs(as_int) > 2**24:
        return value  # a plain number in the float field (ArduPilot-style client)
    return float(as_int)


class ParamService:
    """Parameter protocol service (router shape: ``handle(msg, peer)``, ``tick(now_s)``)."""

    def __init__(
        self,
        router: Router,
        store: ParamStore,
        burst: int = 25,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.router = router
        self.store = store
        self.burst = burst
        self._queues: dict[Peer, deque[int]] = {}
        self._dirty = False
        self._on_error = on_error or (lambda text: None)
        self.save_errors = 0

    # -- messages ------------------------------------------------------------------------------
    def _value_msg(self, index: int) -> M.MAVLink_param_value_message:
        d = self.store.defs[index]
        return M.MAVLink_param_value_message(
            d.name.encode("ascii"), self.store.values[d.name], REAL32, len(self.store), index
        )

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            self._queues[peer] = deque(range(len(self.store)))
            return True
        if mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            self._read(msg, peer)
            return True
        if mid == M.MAVLINK_MSG_ID_PARAM_SET:
            self._set(msg, peer)
            return True
        return False

    def _read(self, msg: M.MAVLink_message, peer: Peer) -> None:
        index = int(msg.param_index)
        name = msg.param_id
        if index < 0 or index == 0xFFFF:
            if name == HASH_CHECK:
                raw = struct.unpack("<f", struct.pack("<I", self.store.hash_check()))[0]
                self.router.send(
                    M.MAVLink_param_value_message(
                        HASH_CHECK.encode(), raw, M.MAV_PARAM_TYPE_UINT32, len(self.store), 65535
                    ),
                    peer,
                )
                return
            index = self.store.index_of(name)
        if not 0 <= index < len(self.store):
            self._error(peer, name, int(msg.param_index), _ERR_DOES_NOT_EXIST)
            return
        self.router.send(self._value_msg(index), peer)

    def _set(self, msg: M.MAVLink_message, peer: Peer) -> None:
        name = msg.param_id
        index = self.store.index_of(name)
        if index < 0:
            self._error(peer, name, -1, _ERR_DOES_NOT_EXIST)
            self.router.statustext(M.MAV_SEVERITY_WARNING, f"param set: no parameter {name}", peer)
            return
        value = decode_wire_value(float(msg.param_value), int(msg.param_type))
        reason = self.store.set(name, value)
        if reason is not None:
            self.router.statustext(M.MAV_SEVERITY_WARNING, f"refused {reason}", peer)
        else:
            self._dirty = True
        self.router.send(self._value_msg(index))  # the echo is the acknowledgement, to everyone

    def _error(self, peer: Peer, name: str, index: int, code: int) -> None:
        self.router.send(
            M.MAVLink_param_error_message(
                peer.sysid,
                peer.compid,
                name.encode("ascii", "replace")[:16],
                index if -1 <= index <= 32767 else -1,
                code,
            ),
            peer,
        )

    # -- time ----------------------------------------------------------------------------------
    def tick(self, now_s: float) -> None:
        if self._queues:
            for peer in list(self._queues):
                q = self._queues[peer]
                for _ in range(min(self.burst, len(q))):
                    self.router.send(self._value_msg(q.popleft()), peer)
                if not q:
                    del self._queues[peer]
        if self._dirty:
            self.flush()

    def flush(self) -> None:
        """Persist pending changes now (also called at shutdown)."""
        if not self._dirty:
            return
        self._dirty = False
        try:
            self.store.save()
        except (OSError, ParamsError) as exc:
            self.save_errors += 1
            text = f"params not saved: {exc}"
            self.router.statustext(M.MAV_SEVERITY_ERROR, text[:150])
            self._on_error(text)

    @property
    def streaming(self) -> bool:
        return bool(self._queues)
