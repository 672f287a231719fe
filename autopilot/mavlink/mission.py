"""The MAVLink mission protocol (upload, download, clear, set current), one transaction per peer.

:class:`MissionProtocol` is the whole protocol as a pure state machine: it takes decoded
pymavlink messages, the peer they came from and the current time, and returns the messages to
send (each with the peer to send it to, ``None`` = every peer). No sockets, no clock of its own,
so the unit tests drive it message by message. :class:`MissionService` adapts it to the
router's service shape (``handle(msg, peer) -> bool``, ``tick(now_s)``).

Behaviour, following https://mavlink.io/en/services/mission.html and PX4's implementation:

- Only the _INT forms are sent for mission_type MISSION (MISSION_REQUEST_INT, MISSION_ITEM_INT);
  a legacy MISSION_REQUEST is answered with a MISSION_ITEM in degrees, and an upload accepts
  either item form.
- Upload: MISSION_COUNT -> MISSION_REQUEST_INT 0..n-1, re-requested every ``retry_s`` of
  silence; after ``timeout_s`` without progress the upload is cancelled
  (MISSION_ACK OPERATION_CANCELLED). Every item is validated on arrival
  (:func:`autopilot.navigation.mission_items.validate_item`): an item we would not execute ends the
  upload with MAV_MISSION_UNSUPPORTED (or the specific error) and nothing is stored. The new
  mission replaces the old one only when the last item arrived and the whole mission checked
  out: a broken upload leaves the old mission untouched.
- Fence and rally (MAV_MISSION_TYPE_FENCE / _RALLY) use the same transactions when the runtime
  gives a ``geo`` hook (``autopilot/geofence.py`` validates each item; ``geo.accept(type,
  items)`` may refuse the whole upload, e.g. a fence that leaves home outside); without it a
  download gets MISSION_COUNT 0 and an upload MAV_MISSION_UNSUPPORTED.
- Duplicates, reordering and lost frames: a duplicate item is ignored, an early item is answered
  with a re-request of the expected one, a repeated last item after completion (our ACK was lost)
  gets the ACK again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import all as mavlink

from autopilot.navigation import mission_items as mi
from autopilot.navigation.mission_items import MissionItem, MissionStore

Peer = Hashable
Outgoing = tuple[Any, Peer | None]  # (pymavlink message, peer or None = every peer)

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL

#: The float frames' _INT twins (a legacy MISSION_ITEM download names the float frame).
_FLOAT_TO_INT_FRAME = {
    mi.FRAME_GLOBAL: mi.FRAME_GLOBAL_INT,
    mi.FRAME_GLOBAL_RELATIVE_ALT: mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
}
_INT_TO_FLOAT_FRAME = {v: k for k, v in _FLOAT_TO_INT_FRAME.items()}

_KIND = {MISSION: "Mission", FENCE: "Fence", RALLY: "Rally points"}

_HANDLED = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "MISSION_ITEM",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_ACK",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
    }
)


@dataclass
class _Upload:
    count: int
    started_s: float
    items: list[MissionItem] = field(default_factory=list)
    last_progress_s: float = 0.0
    last_request_s: float = 0.0
    mtype: int = MISSION

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _Completed:
    """Remembered after an upload finished, to re-ACK a client whose ACK was lost."""

    count: int
    result: int
    at_s: float
    last_seq: int  # the item whose arrival ended the upload (the last, or the refused one)
    mtype: int = MISSION


class MissionProtocol:
    """Mission protocol state machine for one vehicle (see the module docstring).

    ``store`` is the vehicle's mission (shared with the navigator). ``now_s`` is any monotonic
    clock in seconds; the runtime passes wall-clock time, because the peers' own retries run on
    the wall clock whatever the simulation speed-up. ``on_change(reason)`` is called after the
    stored mission was replaced ("uploaded"), cleared ("cleared") or its current item set
    ("current").
    """

    def __init__(
        self,
        store: MissionStore,
        sysid: int,
        compid: int = 1,
        *,
        retry_s: float = 0.25,
        timeout_s: float = 5.0,
        current_interval_s: float = 1.0,
        on_change: Callable[[str], None] | None = None,
        statustext: Callable[[int, str], None] | None = None,
        geo: Any = None,
    ) -> None:
        if not (retry_s > 0 and timeout_s > retry_s):
            raise ValueError("need 0 < retry_s < timeout_s")
        self.store = store
        self.sysid = sysid
        self.compid = compid
        self.retry_s = retry_s
        self.timeout_s = timeout_s
        self.current_interval_s = current_interval_s
        self._on_change = on_change or (lambda reason: None)
        self._statustext = statustext or (lambda severity, text: None)
        self._uploads: dict[Peer, _Upload] = {}
        self._completed: dict[Peer, _Completed] = {}
        self._downloads: dict[Peer, tuple[MissionItem, ...]] = {}
        self._last_current: tuple[int, int, int, int] | None = None
        self._last_current_s = -math.inf
        self._peer_src: dict[Peer, tuple[int, int]] = {}
        # fence and rally: ``geo.items[type]`` (tuples), ``geo.validate_item(item, type)``,
        # ``geo.accept(type, items) -> (result, seq, text)``, ``geo.store(type, items)``
        self.geo = geo

    def forget(self, peer: Peer) -> None:
        """Drop everything kept for ``peer`` (the router expired it after its silence): an
        upload it left half done, its last transaction's answer, its download snapshot and
        its ids. A peer that comes back starts a new transaction, as after a timeout."""
        self._uploads.pop(peer, None)
        self._completed.pop(peer, None)
        self._downloads.pop(peer, None)
        self._peer_src.pop(peer, None)

    def peers_kept(self) -> int:
        """How many peers the protocol holds any state for (bounded by the router's peers)."""
        return len(
            set(self._uploads) | set(self._completed) | set(self._downloads) | set(self._peer_src)
        )

    # ----------------------------------------------------------------------------- inbound
    def handle(self, msg: Any, peer: Peer, now_s: float) -> list[Outgoing] | None:
        """Process one decoded message; ``None`` if it is not a mission message for us."""
        mtype = msg.get_type()
        if mtype not in _HANDLED:
            return None
        if not self._for_us(msg):
            return []  # a mission message for another system: ours to drop, not to answer
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        handler = getattr(self, "_on_" + mtype.lower())
        return handler(msg, peer, src, now_s)

    def tick(self, now_s: float) -> list[Outgoing]:
        """Re-request, time out, and report progress (MISSION_CURRENT, MISSION_ITEM_REACHED)."""
        out: list[Outgoing] = []
        for peer, up in list(self._uploads.items()):
            if now_s - up.last_progress_s >= self.timeout_s:
                del self._uploads[peer]
                self._statustext(4, f"Mission upload timed out at item {up.next_seq}/{up.count}")
                out.append((self._ack(peer, mi.MISSION_OPERATION_CANCELLED, up.mtype), peer))
            elif now_s - up.last_request_s >= self.retry_s:
                up.last_request_s = now_s
                out.append((self._request(peer, up.next_seq, up.mtype), peer))
        for peer in [p for p, c in self._completed.items() if now_s - c.at_s > self.timeout_s]:
            del self._completed[peer]
        while self.store.reached:
            out.append((mavlink.MAVLink_mission_item_reached_message(self.store.reached[0]), None))
            self.store.reached.popleft()
        key = self._current_key()
        if key != self._last_current or now_s - self._last_current_s >= self.current_interval_s:
            self._last_current = key
            self._last_current_s = now_s
            out.append((self.mission_current(), None))
        return out

    # ----------------------------------------------------------------------------- helpers
    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.sysid) and tc in (0, self.compid)

    def _remember(self, peer: Peer, src: tuple[int, int]) -> None:
        """Answers go back to the (system, component) that spoke from this peer address."""
        self._peer_src[peer] = src

    def _target(self, peer: Peer) -> tuple[int, int]:
        return self._peer_src.get(peer, (0, 0))

    def _ack(self, peer: Peer, result: int, mission_type: int) -> Any:
        ts, tc = self._target(peer)
        return mavlink.MAVLink_mission_ack_message(ts, tc, result, mission_type)

    def _request(self, peer: Peer, seq: int, mtype: int = MISSION) -> Any:
        ts, tc = self._target(peer)
        return mavlink.MAVLink_mission_request_int_message(ts, tc, seq, mtype)

    def _current_key(self) -> tuple[int, int, int, int]:
        s = self.store
        return (s.current, len(s.items), s.state, s.mission_mode)

    def mission_current(self) -> Any:
        """MISSION_CURRENT for the stored mission (seq, total, mission_state, mission_mode)."""
        s = self.store
        seq = s.current if s.items else 0
        return mavlink.MAVLink_mission_current_message(seq, len(s.items), s.state, s.mission_mode)

    def _item_message(self, peer: Peer, item: MissionItem, as_int: bool, mtype: int = MISSION):
        ts, tc = self._target(peer)
        current = 1 if item.seq == self.store.current and mtype == MISSION else 0
        if as_int:
            return mavlink.MAVLink_mission_item_int_message(
                ts,
                tc,
                item.seq,
                item.frame,
                item.command,
                current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x,
                item.y,
                item.z,
                mtype,
            )
        frame = _INT_TO_FLOAT_FRAME.get(item.frame, item.frame)  # a float message: float frame
        return mavlink.MAVLink_mission_item_message(
            ts,
            tc,
            item.seq,
            frame,
            item.command,
            current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.lat_deg,
            item.lon_deg,
            item.z,
            mtype,
        )

    @staticmethod
    def _decode_item(msg: Any) -> MissionItem | int:
        """A MissionItem from MISSION_ITEM_INT or MISSION_ITEM, or a MAV_MISSION_RESULT error."""
        frame = int(msg.frame)
        if msg.get_type() == "MISSION_ITEM":
            # Legacy float form: degrees; NaN or out-of-range coordinates are refused here.
            if frame in mi.POSITION_FRAMES:
                if not (math.isfinite(msg.x) and abs(msg.x) <= 90.0):
                    return mi.MISSION_INVALID_PARAM5_X
                if not (math.isfinite(msg.y) and abs(msg.y) <= 180.0):
                    return mi.MISSION_INVALID_PARAM6_Y
                x, y = round(msg.x * 1e7), round(msg.y * 1e7)
            else:
                x = y = 0
        else:
            # MISSION_ITEM_INT carries degE7 whatever its frame says (GLOBAL or GLOBAL_INT);
            # the frame is kept as sent, so a download gives back exactly what was uploaded.
            x, y = int(msg.x), int(msg.y)
        return MissionItem(
            seq=int(msg.seq),
            frame=frame,
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=x,
            y=y,
            z=float(msg.z),
        )

    # ----------------------------------------------------------------------------- upload
    def _on_mission_count(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._remember(peer, src)
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (FENCE, RALLY) and self.geo is None:
            return [(self._ack(peer, mi.MISSION_UNSUPPORTED, mtype), peer)]
        if mtype not in (MISSION, FENCE, RALLY):
            return [(self._ack(peer, mi.MISSION_INVALID, mtype), peer)]
        count = int(msg.count)
        up = self._uploads.get(peer)
        if up is not None and up.count == count and up.mtype == mtype:
            # The same MISSION_COUNT again (a client retry or a duplicated frame): keep going.
            up.last_request_s = now_s
            return [(self._request(peer, up.next_seq, mtype), peer)]
        if count > mi.MAX_ITEMS:
            self._uploads.pop(peer, None)
            return [(self._ack(peer, mi.MISSION_NO_SPACE, mtype), peer)]
        if count == 0:
            self._uploads.pop(peer, None)
            if mtype == MISSION:
                self.store.clear()
                self._on_change("cleared")
            else:
                self.geo.store(mtype, ())
            self._completed[peer] = _Completed(0, mi.MISSION_ACCEPTED, now_s, -1, mtype)
            return [(self._ack(peer, mi.MISSION_ACCEPTED, mtype), peer)]
        self._uploads[peer] = _Upload(
            count, now_s, last_progress_s=now_s, last_request_s=now_s, mtype=mtype
        )
        self._completed.pop(peer, None)
        return [(self._request(peer, 0, mtype), peer)]

    def _on_mission_item_int(self, msg, peer, src, now_s) -> list[Outgoing]:
        return self._on_item(msg, peer, src, now_s)

    def _on_mission_item(self, msg, peer, src, now_s) -> list[Outgoing]:
        return self._on_item(msg, peer, src, now_s)

    def _on_item(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._remember(peer, src)
        mtype = getattr(msg, "mission_type", MISSION)
        up = self._uploads.get(peer)
        if up is None or mtype != up.mtype:
            done = self._completed.get(peer)
            if up is None and done is not None and int(msg.seq) == done.last_seq:
                # The client repeats the item that ended its upload: our ACK (accepted or
                # refused) was lost, so it gets the same answer again.
                return [(self._ack(peer, done.result, done.mtype), peer)]
            return []  # an item nobody asked for: drop it
        seq = int(msg.seq)
        if seq < up.next_seq:
            return []  # duplicate of an item we already have
        if seq > up.next_seq:
            up.last_request_s = now_s
            # early: ask for the missing one
            return [(self._request(peer, up.next_seq, mtype), peer)]
        item = self._decode_item(msg)
        if isinstance(item, int):
            result = item
        elif mtype == MISSION:
            result = mi.validate_item(item, up.count)
        else:
            result = self.geo.validate_item(item, mtype)
        if result != mi.MISSION_ACCEPTED:
            return self._fail(peer, up, result, seq, now_s)
        up.items.append(item)  # type: ignore[arg-type]
        up.last_progress_s = up.last_request_s = now_s
        if up.next_seq < up.count:
            return [(self._request(peer, up.next_seq, mtype), peer)]
        if mtype != MISSION:
            result, bad, why = self.geo.accept(mtype, up.items)
            if result != mi.MISSION_ACCEPTED:
                self._statustext(4, f"{_KIND[mtype]} refused: {why}"[:150])
                return self._fail(peer, up, result, max(bad, 0), now_s, last_seq=up.count - 1)
            del self._uploads[peer]
            self.geo.store(mtype, tuple(up.items))
            self._completed[peer] = _Completed(
                up.count, mi.MISSION_ACCEPTED, now_s, up.count - 1, mtype
            )
            self._downloads.clear()
            self._statustext(6, f"{_KIND[mtype]} accepted: {up.count} items")
            return [(self._ack(peer, mi.MISSION_ACCEPTED, mtype), peer)]
        result, bad = mi.validate_mission(up.items)
        if result != mi.MISSION_ACCEPTED:
            return self._fail(peer, up, result, bad, now_s, last_seq=up.count - 1)
        del self._uploads[peer]
        self.store.replace(up.items)
        self._completed[peer] = _Completed(up.count, mi.MISSION_ACCEPTED, now_s, up.count - 1)
        self._downloads.clear()  # snapshots of the old mission are stale now
        self._on_change("uploaded")
        self._statustext(6, f"Mission accepted: {up.count} items")
        return [(self._ack(peer, mi.MISSION_ACCEPTED, MISSION), peer)]

    def _fail(
        self, peer, up: _Upload, result: int, seq: int, now_s: float, last_seq: int | None = None
    ) -> list[Outgoing]:
        """End the upload with ``result`` (item ``seq`` is at fault; ``last_seq`` arrived last)."""
        del self._uploads[peer]
        last = seq if last_seq is None else last_seq
        self._completed[peer] = _Completed(up.count, result, now_s, last, up.mtype)
        name = mavlink.enums["MAV_MISSION_RESULT"][result].name
        kind = _KIND[up.mtype]
        self._statustext(4, f"{kind} item {seq} rejected: {name}; old {kind.lower()} kept")
        return [(self._ack(peer, result, up.mtype), peer)]

    # ----------------------------------------------------------------------------- download
    def _on_mission_request_list(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._remember(peer, src)
        mtype = getattr(msg, "mission_type", MISSION)
        ts, tc = src
        if mtype in (FENCE, RALLY):
            items = self.geo.items[mtype] if self.geo is not None else ()
            self._downloads[peer] = (mtype, tuple(items))  # type: ignore[assignment]
            return [(mavlink.MAVLink_mission_count_message(ts, tc, len(items), mtype), peer)]
        if mtype != MISSION:
            return [(self._ack(peer, mi.MISSION_INVALID, mtype), peer)]
        if self._uploads.pop(peer, None) is not None:
            # A peer that asks for the list has abandoned its upload (or the upload was
            # started by a stale duplicate MISSION_COUNT): serve the download instead.
            self._statustext(4, "Mission upload abandoned by the ground station; old mission kept")
        self._downloads[peer] = self.store.items
        n = len(self.store.items)
        return [(mavlink.MAVLink_mission_count_message(ts, tc, n, MISSION), peer)]

    def _on_mission_request_int(self, msg, peer, src, now_s) -> list[Outgoing]:
        return self._on_request(msg, peer, src, as_int=True)

    def _on_mission_request(self, msg, peer, src, now_s) -> list[Outgoing]:
        return self._on_request(msg, peer, src, as_int=False)

    def _on_request(self, msg, peer, src, as_int: bool) -> list[Outgoing]:
        self._remember(peer, src)
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (FENCE, RALLY) and self.geo is not None:
            snap = self._downloads.get(peer)
            if isinstance(snap, tuple) and len(snap) == 2 and snap[0] == mtype:
                items = snap[1]
            else:
                items = tuple(self.geo.items[mtype])
            seq = int(msg.seq)
            if not 0 <= seq < len(items):
                return [(self._ack(peer, mi.MISSION_INVALID_SEQUENCE, mtype), peer)]
            return [(self._item_message(peer, items[seq], as_int, mtype), peer)]
        if mtype != MISSION:
            return [(self._ack(peer, mi.MISSION_INVALID_SEQUENCE, mtype), peer)]
        items = self._downloads.get(peer, self.store.items)
        if len(items) == 2 and isinstance(items[0], int):
            items = self.store.items  # a fence/rally snapshot: not this download
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return [(self._ack(peer, mi.MISSION_INVALID_SEQUENCE, MISSION), peer)]
        return [(self._item_message(peer, items[seq], as_int), peer)]

    def _on_mission_ack(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._downloads.pop(peer, None)
        up = self._uploads.get(peer)
        if up is not None and int(msg.type) != mi.MISSION_ACCEPTED:
            # The client cancelled its own upload (e.g. MAVSDK's cancel_mission_upload).
            del self._uploads[peer]
            self._statustext(4, "Mission upload cancelled by the ground station; old mission kept")
        return []

    # ----------------------------------------------------------------------------- clear, current
    def _on_mission_clear_all(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._remember(peer, src)
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (MISSION, ALL):
            self.store.clear()
            self._downloads.clear()
            self._on_change("cleared")
            if mtype == ALL and self.geo is not None:
                self.geo.store(FENCE, ())
                self.geo.store(RALLY, ())
            return [(self._ack(peer, mi.MISSION_ACCEPTED, mtype), peer)]
        if mtype in (FENCE, RALLY):
            if self.geo is not None:
                self.geo.store(mtype, ())
            return [(self._ack(peer, mi.MISSION_ACCEPTED, mtype), peer)]
        return [(self._ack(peer, mi.MISSION_INVALID, mtype), peer)]

    def _on_mission_set_current(self, msg, peer, src, now_s) -> list[Outgoing]:
        self._remember(peer, src)
        return self.set_current(int(msg.seq))

    def set_current(self, seq: int) -> list[Outgoing]:
        """Make ``seq`` the current item (also used by MAV_CMD_DO_SET_MISSION_CURRENT)."""
        if not self.store.set_current(seq):
            self._statustext(4, f"Mission item {seq} does not exist ({len(self.store.items)})")
            return [(self.mission_current(), None)]
        self._on_change("current")
        self._last_current = self._current_key()
        return [(self.mission_current(), None)]
