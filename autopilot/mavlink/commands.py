"""COMMAND_LONG / COMMAND_INT: one COMMAND_ACK per command, no repeated side effects.

Handlers are registered per MAV_CMD id by whoever implements the command (the vehicle,
telemetry, the missions navigator). A command nobody registered is answered
MAV_RESULT_UNSUPPORTED at once. Unused parameters arrive as NaN from MAVSDK: handlers treat NaN
as "not given".

Parameters that are infinite are refused for every command (DENIED, naming the parameter):
MAVLink marks an unused parameter with NaN, never with infinity, so an infinite value is a
client bug and is never read as "not given".

Rate limit: each peer may run ``rate_hz`` commands per second (bursts up to ``burst``). A
command beyond that is dropped without an ACK (the client's retry is the back-pressure; an ACK
would cost the vehicle as much as running it), counted in ``rate_limited``, and the peer is
told once per second by a STATUSTEXT.

Resends: clients retry when an ACK is lost (MAVSDK every 0.5 s, 3 times; QGC 3 times) and
count the retry in COMMAND_LONG.confirmation. A retry (confirmation > 0, or an identical
COMMAND_INT) equal to the last command from the same peer within ``dedupe_window_s`` gets the
same result again without running the handler a second time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.mavlink.codec import M
from autopilot.mavlink.router import Peer, RateLimiter, Router

ACCEPTED = M.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = M.MAV_RESULT_DENIED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
FAILED = M.MAV_RESULT_FAILED
IN_PROGRESS = M.MAV_RESULT_IN_PROGRESS


@dataclass(frozen=True, slots=True)
class Command:
    """A command as the handler sees it, whichever message carried it.

    ``params`` are p1..p7 as floats. For COMMAND_INT, p5/p6 are ``x``/``y`` as given (lat/lon
    in degE7 for global frames) and ``frame`` is set; for COMMAND_LONG ``frame`` is None.
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None = None
    x: int = 0
    y: int = 0
    confirmation: int = 0

    def p(self, i: int) -> float:
        """Parameter ``i`` (1-based)."""
        return self.params[i - 1]

    def given(self, i: int) -> bool:
        """True if parameter ``i`` is a real value (not NaN, as MAVSDK sends unused ones)."""
        return math.isfinite(self.params[i - 1])

    def whole(self, i: int, lo: int, hi: int) -> int | None:
        """Parameter ``i`` as an integer in ``lo..hi``, or None when it is not given, not a
        whole number or out of range. Every float that becomes a wire integer (a message id,
        a mode number) passes through here: ``int(1e12)`` would only fail later, when the
        reply is packed into its int32/uint16 field, after the command already ran."""
        v = self.params[i - 1]
        if not math.isfinite(v) or v != int(v) or not lo <= v <= hi:
            return None
        return int(v)

    @property
    def is_int(self) -> bool:
        return self.frame is not None


@dataclass(frozen=True, slots=True)
class Result:
    """A handler's answer; ``result_param2`` is COMMAND_ACK.result_param2 (e.g. the message id)."""

    result: int
    progress: int = 0
    result_param2: int = 0
    text: str = ""  # if set, sent as a STATUSTEXT to the requesting peer
    followups: tuple = ()  # messages sent to the peer right after the ACK (as PX4 orders them)


Handler = Callable[[Command, Peer], "int | Result"]


COMMAND_RATE_HZ = 100.0  # per peer; QGC's connect sequence peaks near 30 commands in 1 s
COMMAND_BURST = 200


class CommandService:
    def __init__(
        self,
        router: Router,
        dedupe_window_s: float = 3.0,
        rate_hz: float = COMMAND_RATE_HZ,
        burst: int = COMMAND_BURST,
    ) -> None:
        self.router = router
        self.handlers: dict[int, Handler] = {}
        self.dedupe_window_s = dedupe_window_s
        self._last: dict[Peer, tuple[tuple, float, Result]] = {}
        self._now_s = 0.0
        self.executed = 0
        self.deduplicated = 0
        self.rate_limited = 0
        # duck-typed routers (tests, tools) may have no wall clock or expiry hooks
        self.limiter = RateLimiter(rate_hz, burst, getattr(router, "clock", time.perf_counter))
        if hasattr(router, "on_peer_expired"):
            router.on_peer_expired.append(self.forget)

    def forget(self, peer: Peer) -> None:
        """``peer`` expired: drop its de-duplication entry and its rate-limit bucket."""
        self._last.pop(peer, None)
        self.limiter.forget(peer)

    def register(self, command: int, handler: Handler) -> None:
        """Make ``handler`` answer ``command`` (replaces a previous one: missions hook in here)."""
        self.handlers[int(command)] = handler

    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_COMMAND_LONG:
            cmd = Command(
                int(msg.command),
                (
                    msg.param1,
                    msg.param2,
                    msg.param3,
                    msg.param4,
                    msg.param5,
                    msg.param6,
                    msg.param7,
                ),
                confirmation=int(msg.confirmation),
            )
        elif mid == M.MAVLINK_MSG_ID_COMMAND_INT:
            cmd = Command(
                int(msg.command),
                (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z),
                frame=int(msg.frame),
                x=int(msg.x),
                y=int(msg.y),
            )
        else:
            return False
        if not self.limiter.allow(peer):
            self.rate_limited += 1
            if self.limiter.should_warn(peer):
                self.router.statustext(
                    M.MAV_SEVERITY_WARNING,
                    f"command rate above {self.limiter.rate_hz:g}/s: commands dropped",
                    peer,
                )
            return True
        self.execute(cmd, peer)
        return True

    def execute(self, cmd: Command, peer: Peer) -> Result:
        """Run (or de-duplicate) ``cmd`` and send its COMMAND_ACK to ``peer``."""
        key = (cmd.command, tuple(_nan_key(v) for v in cmd.params), cmd.frame, cmd.x, cmd.y)
        last = self._last.get(peer)
        # A retry: COMMAND_LONG resends carry confirmation > 0; COMMAND_INT has no such field,
        # so an identical one inside the window counts as a resend.
        resend = cmd.confirmation > 0 or cmd.is_int
        if (
            resend
            and last is not None
            and last[0] == key
            and self._now_s - last[1] <= self.dedupe_window_s
        ):
            res = last[2]
            self.deduplicated += 1
        else:
            handler = self.handlers.get(cmd.command)
            infinite = [i for i in range(1, 8) if math.isinf(cmd.params[i - 1])]
            if handler is None:
                res = Result(UNSUPPORTED)
            elif infinite:
                res = Result(DENIED, text=f"command {cmd.command}: param{infinite[0]} is infinite")
            else:
                try:
                    out = handler(cmd, peer)
                except Exception as exc:
                    out = Result(FAILED, text=f"command {cmd.command} failed: {exc}")
                res = out if isinstance(out, Result) else Result(int(out))
            self.executed += 1
            if res.result != IN_PROGRESS:
                self._last[peer] = (key, self._now_s, res)
            if res.text:
                sev = M.MAV_SEVERITY_INFO if res.result == ACCEPTED else M.MAV_SEVERITY_WARNING
                self.router.statustext(sev, res.text, peer)
        self.router.send(
            M.MAVLink_command_ack_message(
                cmd.command, res.result, res.progress, res.result_param2, peer.sysid, peer.compid
            ),
            peer,
        )
        for m in res.followups:
            self.router.send(m, peer)
        return res

    def tick(self, now_s: float) -> None:
        self._now_s = now_s


def _nan_key(v: float) -> float | str:
    return "nan" if v != v else v


def install_vehicle_commands(commands: CommandService, vehicle) -> None:
    """Arming, mode changes and flight termination, answered by ``vehicle``
    (an :class:`autopilot.vehicle.Vehicle`)."""
    from autopilot.mavlink.modes import mode_from_px4
    from autopilot.mavlink.vocabulary import MAV_RESULT

    def arm_disarm(cmd: Command, peer: Peer) -> Result:
        if not cmd.given(1) or cmd.p(1) not in (0.0, 1.0):
            return Result(DENIED, text="ARM_DISARM: param1 must be 1 (arm) or 0 (disarm)")
        force = cmd.given(2) and cmd.p(2) in (21196.0, 2989.0)
        res = vehicle.arm(force) if cmd.p(1) == 1.0 else vehicle.disarm(force)
        return Result(MAV_RESULT[res.code], text=res.text)

    def do_set_mode(cmd: Command, peer: Peer) -> Result:
        if not cmd.given(1) or not cmd.given(2):
            return Result(DENIED, text="DO_SET_MODE: base mode and custom main mode needed")
        base = cmd.whole(1, 0, 255)  # MAV_MODE_FLAG bits: a uint8
        if base is None:
            return Result(DENIED, text=f"DO_SET_MODE: base mode {cmd.p(1):g} is not 0..255")
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Result(DENIED, text="DO_SET_MODE: only PX4 custom modes are supported")
        main = cmd.p(2)
        sub = cmd.p(3) if cmd.given(3) else 0.0
        if main != int(main) or sub != int(sub):
            return Result(DENIED, text="DO_SET_MODE: mode numbers must be whole")
        mode = mode_from_px4(int(main), int(sub))
        if mode is None:
            return Result(DENIED, text=f"DO_SET_MODE: unknown PX4 mode {int(main)}/{int(sub)}")
        res = vehicle.set_mode(mode)
        return Result(MAV_RESULT[res.code], text=res.text)

    def terminate(cmd: Command, peer: Peer) -> Result:
        if not cmd.given(1) or cmd.p(1) <= 0.5:
            return Result(ACCEPTED)
        res = vehicle.disarm(force=True)
        return Result(MAV_RESULT[res.code], text="flight termination: motors stopped")

    commands.register(M.MAV_CMD_COMPONENT_ARM_DISARM, arm_disarm)
    commands.register(M.MAV_CMD_DO_SET_MODE, do_set_mode)
    commands.register(M.MAV_CMD_DO_FLIGHTTERMINATION, terminate)
