"""Errors of the link's transactions, shared by the client and the offboard streamer."""


class TransactionError(RuntimeError):
    """A command, parameter or mission exchange that failed; the message says how."""


class NoVehicleError(TransactionError):
    """No vehicle heartbeat has been received yet (or the link is lost)."""
