"""A scripted MAVLink vehicle on a real UDP socket, for testing the client's transactions.

It answers the way the protocol says a vehicle must (COMMAND_ACK per COMMAND_LONG, the echoed
PARAM_VALUE per PARAM_SET, the mission handshakes) and can be told to misbehave: drop the
first acks, refuse parameters outside a limit, stop sending heartbeats.
"""

from __future__ import annotations

import socket
import threading
import time

from pymavlink.dialects.v20 import all as mavlink2  # AVAILABLE_MODES is in development


class FakeVehicle:
    def __init__(self, gcs_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.gcs = ("127.0.0.1", gcs_port)
        self.mav = mavlink2.MAVLink(self, srcSystem=1, srcComponent=1)
        self.rx = mavlink2.MAVLink(None)
        self.params = {"MPC_THR_HOVER": 0.5, "MIS_TAKEOFF_ALT": 2.5, "SYS_AUTOSTART": 4001.0}
        self.limits = {"MPC_THR_HOVER": (0.1, 0.9)}
        self.ack_result = 0
        self.drop_acks = 0
        self.drop_command: int | None = None  # drop only this command's acks (None: any)
        self.heartbeats = True
        self.armed = False
        self.landed_state = 1  # EXTENDED_SYS_STATE: on ground
        self.send_home = True  # HOME_POSITION with the heartbeat (else only GLOBAL_POSITION_INT)
        self.mission: list = []
        self.current = 0
        self.received: list = []
        # time_boot_ms counts from here (reboot() resets it). Up for a minute already: a restart
        # then steps time_boot_ms back by far more than the ground station's 2 s threshold,
        # however late the first sample after reboot() is sent on a loaded machine.
        self.boot_t0 = time.monotonic() - 60.0
        self.position: tuple[int, int, int] | None = None  # lat, lon [1e-7 deg], rel alt [mm]
        self.modes: list[tuple[str, int, int]] = []  # AVAILABLE_MODES: name, custom, properties
        self.deny_modes: dict[int, str] = {}  # PX4 main mode -> STATUSTEXT of its refusal
        self.reject_item: int | None = None  # refuse the upload at this item (INVALID_PARAM5_X)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def write(self, buf: bytes) -> None:  # pymavlink's file-like interface
        self.sock.sendto(buf, self.gcs)

    def __enter__(self) -> FakeVehicle:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()

    def of_type(self, name: str) -> list:
        return [m for m in list(self.received) if m.get_type() == name]

    def _run(self) -> None:
        next_hb = 0.0
        upload: dict = {}
        while not self._stop.is_set():
            now = time.monotonic()
            if self.heartbeats and now >= next_hb:
                next_hb = now + 0.2
                base = 1 | (128 if self.armed else 0)
                self.mav.heartbeat_send(15, 12, base, 3 << 16, 4)
                self.mav.extended_sys_state_send(0, self.landed_state)
                if self.mission:
                    self.mav.mission_current_send(self.current)
                boot_ms = int((now - self.boot_t0) * 1000)
                self.mav.attitude_send(boot_ms, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0)
                if self.position is not None:
                    lat, lon, rel = self.position
                    self.mav.global_position_int_send(
                        boot_ms, lat, lon, 488000 + rel, rel, 0, 0, 300, 9000
                    )
                if self.send_home:
                    self.mav.home_position_send(
                        473977420, 85455940, 488000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
                    )
                else:  # 2 m above a home at 488 m AMSL
                    self.mav.global_position_int_send(
                        0, 473977420, 85455940, 490000, 2000, 0, 0, 0, 0
                    )
            try:
                data, _ = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            for m in self.rx.parse_buffer(data) or []:
                self.received.append(m)
                self._answer(m, upload)

    def reboot(self) -> None:
        """A restart: time_boot_ms from 0, disarmed on the ground, no mission."""
        self.boot_t0 = time.monotonic()
        self.armed = False
        self.landed_state = 1
        self.mission = []
        self.current = 0

    def _answer(self, m, upload: dict) -> None:
        t = m.get_type()
        if t == "COMMAND_LONG":
            if self.drop_acks > 0 and self.drop_command in (None, m.command):
                self.drop_acks -= 1
                return
            if m.command == 512 and int(m.param1) == 435:  # REQUEST_MESSAGE(AVAILABLE_MODES)
                if not self.modes:
                    self.mav.command_ack_send(m.command, 3)  # UNSUPPORTED
                    return
                self.mav.command_ack_send(m.command, 0)
                for i, (name, custom, props) in enumerate(self.modes, start=1):
                    self.mav.available_modes_send(
                        len(self.modes), i, 0, custom, props, name.encode()
                    )
                return
            if m.command == 176 and int(m.param2) in self.deny_modes:
                self.mav.statustext_send(4, self.deny_modes[int(m.param2)].encode())
                self.mav.command_ack_send(m.command, 2)  # DENIED
                return
            if m.command == 400 and self.ack_result == 0:
                self.armed = m.param1 == 1.0
            self.mav.command_ack_send(m.command, self.ack_result)
        elif t == "PARAM_SET":
            name = m.param_id.rstrip("\x00")
            lo, hi = self.limits.get(name, (-1e9, 1e9))
            if name in self.params and lo <= m.param_value <= hi:
                self.params[name] = m.param_value
            elif name in self.params:
                text = f"{name}: {m.param_value:g} outside [{lo:g}, {hi:g}]"
                self.mav.statustext_send(4, text.encode())
            self._param(name)
        elif t == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._param(name)
        elif t == "MISSION_COUNT":
            upload["count"] = m.count
            upload["items"] = []
            self.mav.mission_request_int_send(255, 190, 0, 0)
        elif t == "MISSION_ITEM_INT" and "count" in upload:
            if m.seq == self.reject_item:
                upload.clear()
                self.mav.mission_ack_send(255, 190, 10, 0)  # INVALID_PARAM5_X
                return
            upload["items"].append(m)
            if len(upload["items"]) < upload["count"]:
                self.mav.mission_request_int_send(255, 190, len(upload["items"]), 0)
            else:
                self.mission = upload.pop("items")
                upload.pop("count")
                self.mav.mission_ack_send(255, 190, 0, 0)
        elif t == "MISSION_REQUEST_LIST":
            self.mav.mission_count_send(255, 190, len(self.mission), 0)
        elif t == "MISSION_REQUEST_INT":
            it = self.mission[m.seq]
            self.mav.mission_item_int_send(
                255, 190, it.seq, it.frame, it.command, it.current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0,
            )  # fmt: skip
        elif t == "MISSION_SET_CURRENT":
            if 0 <= m.seq < len(self.mission):
                self.current = m.seq
            self.mav.mission_current_send(self.current)
        elif t == "MISSION_CLEAR_ALL":
            self.mission = []
            self.mav.mission_ack_send(255, 190, 0, 0)

    def _param(self, name: str) -> None:
        names = list(self.params)
        self.mav.param_value_send(
            name.encode(), self.params[name], 9, len(names), names.index(name)
        )
