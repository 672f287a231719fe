"""Errors of the link's transactions, typed so callers decide on codes, never on message text."""

from __future__ import annotations

from gcs_tui.mav import MavResult, mission_result_name, result_name


class TransactionError(RuntimeError):
    """A command, parameter or mission exchange that failed; the message says how."""


class NoVehicleError(TransactionError):
    """No vehicle heartbeat has been received yet (or the link is lost)."""


class NoAnswerError(TransactionError):
    """The vehicle did not answer (no COMMAND_ACK, PARAM_VALUE or MISSION_ACK) after retries."""


class CommandRefused(TransactionError):
    """A COMMAND_ACK with a result other than ACCEPTED. ``result`` is the MAV_RESULT number;
    ``reason`` the vehicle's STATUSTEXT that came with it (or '')."""

    def __init__(self, command: int, command_label: str, result: int, reason: str = "") -> None:
        self.command = command
        self.result = int(result)
        self.reason = reason
        text = f"{command_label} refused: {result_name(result)}"
        super().__init__(f"{text} ({reason})" if reason else text)

    @property
    def may_force(self) -> bool:
        """DENIED or TEMPORARILY_REJECTED: the vehicle's state says no (it may be flying)."""
        return self.result in (MavResult.DENIED, MavResult.TEMPORARILY_REJECTED)


class MissionRefused(TransactionError):
    """A MISSION_ACK with an error. ``seq`` is the item the vehicle refused (None when the
    refusal came before any item, e.g. NO_SPACE)."""

    def __init__(
        self, what: str, result: int, seq: int | None = None, item_label: str = ""
    ) -> None:
        self.result = int(result)
        self.seq = seq
        where = ""
        if seq is not None:
            where = f" at item {seq}" + (f" ({item_label})" if item_label else "")
        super().__init__(f"{what} refused{where}: {mission_result_name(result)}")
