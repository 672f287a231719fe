"""The MAVLink parameter protocol over a :class:`~autopilot.parameters.ParamStore`.

- PARAM_REQUEST_LIST: every PARAM_VALUE, constant ``param_count``, 0-based ``param_index``,
  streamed per peer (``burst`` per tick) so a list never stalls the control loop and two
  clients listing at once each get the whole list.
- PARAM_REQUEST_READ by index, or by name (index -1). ``_HASH_CHECK`` (QGC's cache check for
  PX4) is answered at once with the PX4 hash (type UINT32, raw bits in the float field).
  An unknown name or index gets PARAM_ERROR right away instead of a client timeout.
- PARAM_SET: validated by the store; acknowledged by the echoed PARAM_VALUE to every peer (the
  new value, or the unchanged one when refused, plus a STATUSTEXT saying why).
- Acknowledged means durable: with a parameter file, the echo goes out only once the value is
  on disk. A set takes effect at once; at the next 100 Hz tick the store's snapshot goes to a
  :class:`~autopilot.parameters.DurableWriter` (its own thread: fsync never stalls the control
  loop; one write covers a whole burst), and each echo waits for the snapshot that holds its
  value. A refusal's echo (the value in force) waits the same way if that value is still on its
  way to the disk. If the write fails, the changes it held are undone (the last stored values
  are put back and echoed) and an ERROR STATUSTEXT says why: the client never sees a value
  acknowledged that a restart would lose. Without a file the echo goes out at once.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from collections.abc import Callable

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, Router
from autopilot.parameters import DurableWriter, ParamStore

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
    if fmt is None:
        return value
    raw = struct.pack("<f", value)
    as_int = struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]
    if not math.isfinite(value):
        return float(as_int)  # integer bytes that happen to spell NaN/inf as a float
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
        # durability: snapshot numbers; echoes wait until their snapshot is on disk
        self.writer: DurableWriter | None = None  # started with the first change to store
        self._submitted = 0  # newest snapshot handed to the writer
        self._durable = 0  # newest snapshot known to be on disk
        self._echoes: deque[tuple[int, int, float]] = deque()  # (snapshot, index, value)
        self._changed: dict[str, float] = {}  # name -> value before, since the last snapshot
        self._in_flight: dict[int, dict[str, float]] = {}  # snapshot -> {name: value before}
        self._stored = dict(store.values)  # values of the newest durable snapshot
        if hasattr(router, "on_peer_expired"):
            router.on_peer_expired.append(self._forget)

    def _forget(self, peer: Peer) -> None:
        self._queues.pop(peer, None)

    # -- messages ------------------------------------------------------------------------------
    def _value_msg(self, index: int, value: float | None = None) -> M.MAVLink_param_value_message:
        d = self.store.defs[index]
        v = self.store.values[d.name] if value is None else value
        return M.MAVLink_param_value_message(
            d.name.encode("ascii"), v, REAL32, len(self.store), index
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
        before = self.store.values[name]
        reason = self.store.set(name, value)
        if reason is not None:
            self.router.statustext(M.MAV_SEVERITY_WARNING, f"refused {reason}", peer)
        elif self.store.path is not None:
            self._changed.setdefault(name, before)
            self._dirty = True
        self._echo(index)

    def _echo(self, index: int) -> None:
        """Acknowledge the value of ``index`` now in force, to everyone, once it is durable."""
        value = self.store.values[self.store.defs[index].name]
        if self.store.path is None:
            self.router.send(self._value_msg(index, value))
            return
        name = self.store.defs[index].name
        pending = self._dirty and name in self._changed
        if not pending and any(name in ch for ch in self._in_flight.values()):
            need = max(g for g, ch in self._in_flight.items() if name in ch)
        else:
            need = self._submitted + 1 if pending else self._durable
        if need <= self._durable:
            self.router.send(self._value_msg(index, value))
        else:
            self._echoes.append((need, index, value))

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
            self._submit()
        if self.writer is not None:
            self._collect()

    def _submit(self) -> None:
        if self.writer is None:
            self.writer = DurableWriter(self.store.path)
        self._dirty = False
        self._submitted += 1
        self._in_flight[self._submitted] = self._changed
        self._changed = {}
        self.writer.submit(self._submitted, self.store.serialize())

    def _collect(self) -> None:
        """Release the echoes whose snapshot is on disk; undo what a failed write held."""
        durable, failures = self.writer.poll()
        for gen, exc in failures:
            self._failed(gen, exc)
        if durable > self._durable:
            for gen in [g for g in self._in_flight if g <= durable]:
                for name in self._in_flight.pop(gen):
                    self._stored[name] = self.store.values[name]
            self._durable = durable
        send = self.router.send
        while self._echoes and self._echoes[0][0] <= self._durable:
            _, index, value = self._echoes.popleft()
            send(self._value_msg(index, value))

    def _failed(self, gen: int, exc: Exception) -> None:
        """Snapshot ``gen`` did not reach the disk: put back the stored values of what it
        changed (unless a later snapshot changes them again), echo them, say why."""
        self.save_errors += 1
        changed = self._in_flight.pop(gen, {})
        later = set().union(*self._in_flight.values(), self._changed)
        undone = []
        for name in changed:
            if name in later:
                continue
            self.store.restore(name, self._stored.get(name, self.store.values[name]))
            undone.append(name)
        self._echoes = deque(e for e in self._echoes if e[0] != gen)
        for name in undone:
            self.router.send(self._value_msg(self.store.index_of(name)))
        text = f"params not saved, undone: {', '.join(undone) or 'nothing'} ({exc})"
        self.router.statustext(M.MAV_SEVERITY_ERROR, text[:150])
        self._on_error(text)

    def flush(self, timeout_s: float = 10.0) -> None:
        """Write pending changes and wait until they are on disk (at shutdown)."""
        if self._dirty:
            self._submit()
        if self.writer is None:
            return
        self.writer.flush(timeout_s)
        self._collect()

    def close(self) -> None:
        self.flush()
        if self.writer is not None:
            self.writer.close()

    @property
    def streaming(self) -> bool:
        return bool(self._queues)
