"""The mission protocol from the ground station's side: download, upload, clear, set current.

Works for the three plan types a vehicle keeps (mission, geofence, rally: ``mission_type``),
and a refused upload names the item the vehicle refused (the last one it was sent).
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

from gcs_tui.errors import MissionRefused, NoAnswerError, TransactionError
from gcs_tui.mav import MAV_MISSION_ACCEPTED, MAV_MISSION_TYPE_MISSION, mission_result_name
from gcs_tui.missions import MissionItem

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

PLAN_NAMES = {0: "mission", 1: "geofence", 2: "rally points"}


class MissionClient:
    def __init__(self, link: Transport) -> None:
        self.link = link
        self._lock = threading.Lock()  # one plan transaction at a time

    def download(
        self, mission_type: int = MAV_MISSION_TYPE_MISSION, timeout_s: float = 1.5, retries: int = 3
    ) -> list[MissionItem]:
        """MISSION_REQUEST_LIST -> COUNT -> REQUEST_INT/ITEM_INT each -> ACK."""
        what = PLAN_NAMES.get(mission_type, "plan")
        link = self.link
        with self._lock:
            sysid, compid = link.target()
            w = link.waiter("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK")
            try:
                count_msg = None
                for _ in range(retries):
                    link.send("mission_request_list_send", sysid, compid, mission_type)
                    count_msg = w.get(
                        timeout_s,
                        lambda m: (
                            _is(m, "MISSION_COUNT", mission_type)
                            or _is(m, "MISSION_ACK", mission_type)
                        ),
                    )
                    if count_msg is not None and count_msg.get_type() == "MISSION_ACK":
                        if count_msg.type != MAV_MISSION_ACCEPTED:
                            raise MissionRefused(f"{what} download", count_msg.type)
                        count_msg = None
                        continue
                    if count_msg is not None:
                        break
                if count_msg is None:
                    raise NoAnswerError(f"{what} download: no MISSION_COUNT from the vehicle")
                items: list[MissionItem] = []
                for seq in range(count_msg.count):
                    item = None
                    for _ in range(retries):
                        link.send("mission_request_int_send", sysid, compid, seq, mission_type)
                        item = w.get(
                            timeout_s,
                            lambda m, s=seq: (
                                _is(m, "MISSION_ITEM_INT", mission_type) and m.seq == s
                            ),
                        )
                        if item is not None:
                            break
                    if item is None:
                        raise NoAnswerError(f"{what} download: item {seq} never arrived")
                    items.append(_item_from_msg(item))
                link.send("mission_ack_send", sysid, compid, MAV_MISSION_ACCEPTED, mission_type)
                if mission_type == MAV_MISSION_TYPE_MISSION:
                    link.store.set_mission_progress_reset()
                return items
            finally:
                link.drop(w)

    def upload(self, items: list[MissionItem], timeout_s: float = 2.0, retries: int = 3) -> None:
        """MISSION_COUNT, answer each MISSION_REQUEST(_INT) with MISSION_ITEM_INT, wait the ACK."""
        if not items:
            raise TransactionError("nothing to upload: the mission is empty (use clear)")
        link = self.link
        mt = MAV_MISSION_TYPE_MISSION
        with self._lock:
            sysid, compid = link.target()
            w = link.waiter("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
            try:
                last_sent: int | None = None
                tries = 0
                link.send("mission_count_send", sysid, compid, len(items), mt)
                while True:
                    msg = w.get(timeout_s)
                    if msg is None:
                        tries += 1
                        if tries >= retries:
                            raise NoAnswerError(
                                "mission upload: the vehicle stopped asking for items"
                                if last_sent is not None
                                else "mission upload: no MISSION_REQUEST after MISSION_COUNT"
                            )
                        if last_sent is None:
                            link.send("mission_count_send", sysid, compid, len(items), mt)
                        continue
                    if getattr(msg, "mission_type", 0) != mt:
                        continue
                    if msg.get_type() == "MISSION_ACK":
                        if msg.type != MAV_MISSION_ACCEPTED:
                            label = items[last_sent].name if last_sent is not None else ""
                            raise MissionRefused("mission upload", msg.type, last_sent, label)
                        link.store.set_mission_progress_reset()
                        return
                    seq = msg.seq
                    if not 0 <= seq < len(items):
                        raise TransactionError(
                            f"mission upload: vehicle asked for item {seq} of {len(items)}"
                        )
                    tries = 0
                    last_sent = seq
                    it = items[seq]
                    link.send("mission_item_int_send", sysid, compid, seq, it.frame, it.command,
                              1 if seq == 0 else 0, it.autocontinue, it.param1, it.param2,
                              it.param3, it.param4, it.x, it.y, it.z, mt)  # fmt: skip
            finally:
                link.drop(w)

    def clear(self, timeout_s: float = 1.5, retries: int = 3) -> None:
        link = self.link
        mt = MAV_MISSION_TYPE_MISSION
        with self._lock:
            sysid, compid = link.target()
            w = link.waiter("MISSION_ACK")
            try:
                for _ in range(retries):
                    link.send("mission_clear_all_send", sysid, compid, mt)
                    ack = w.get(timeout_s, lambda m: getattr(m, "mission_type", 0) == mt)
                    if ack is not None:
                        if ack.type != MAV_MISSION_ACCEPTED:
                            raise TransactionError(
                                f"mission clear refused: {mission_result_name(ack.type)}"
                            )
                        link.store.set_mission_progress_reset()
                        return
            finally:
                link.drop(w)
            raise NoAnswerError("mission clear: no MISSION_ACK from the vehicle")

    def set_current(self, seq: int, timeout_s: float = 1.5, retries: int = 3) -> None:
        """MISSION_SET_CURRENT, confirmed by the vehicle's MISSION_CURRENT showing ``seq``."""
        if seq < 0:
            raise TransactionError("mission item numbers start at 0")
        link = self.link
        sysid, compid = link.target()
        w = link.waiter("MISSION_CURRENT")
        try:
            for _ in range(retries):
                link.send("mission_set_current_send", sysid, compid, seq)
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    cur = w.get(left)
                    if cur is None:
                        break
                    if cur.seq == seq:
                        return
        finally:
            link.drop(w)
        raise NoAnswerError(f"the vehicle did not make item {seq} current")


def _is(m: Any, mtype: str, mission_type: int) -> bool:
    return m.get_type() == mtype and getattr(m, "mission_type", 0) == mission_type


def _item_from_msg(m: Any) -> MissionItem:
    return MissionItem(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4,
                       m.x, m.y, m.z, m.current, m.autocontinue)  # fmt: skip
