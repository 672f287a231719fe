"""The parameter protocol from the ground station's side: list download, set with its echo.

PARAM_SET has no acknowledgement but the echoed PARAM_VALUE; a vehicle that refuses a value
echoes the one it kept and (trirotor-sitl, PX4) says why in a STATUSTEXT naming the parameter.
That text is returned with the result so the pilot reads the reason, not just "refused".
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gcs_tui.errors import NoAnswerError, TransactionError
from gcs_tui.mav import MAV_PARAM_TYPE_REAL32
from gcs_tui.params import same_value

if TYPE_CHECKING:
    from gcs_tui.transport import Transport

REASON_WAIT_S = 0.3  # after a refused echo, how long the explaining STATUSTEXT may still come


@dataclass(frozen=True)
class ParamSetResult:
    """Outcome of PARAM_SET: the value the vehicle echoed, whether it took ours, and why not."""

    name: str
    requested: float
    echoed: float
    accepted: bool
    reason: str = ""


class ParamClient:
    def __init__(self, link: Transport) -> None:
        self.link = link

    def request_list(self) -> None:
        """Ask for the whole list; PARAM_VALUEs fill the store as they arrive."""
        sysid, compid = self.link.target()
        self.link.store.clear_params()
        self.link.send("param_request_list_send", sysid, compid)

    def fetch(self, timeout_s: float = 20.0) -> int:
        """Download every parameter, re-asking missing indices after 1 s of silence."""
        link, store = self.link, self.link.store
        sysid, compid = link.target()
        w = link.waiter("PARAM_VALUE")
        try:
            self.request_list()
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                got = w.get(1.0)
                if got is not None:
                    v = store.view(link.clock())
                    if v.param_count is not None and v.params_received >= v.param_count:
                        return v.param_count
                    continue
                missing = store.missing_param_indices()
                if store.view(link.clock()).param_count is None:
                    link.send("param_request_list_send", sysid, compid)
                    continue
                if not missing:
                    return store.view(link.clock()).param_count or 0
                for i in missing[:20]:
                    link.send("param_request_read_send", sysid, compid, b"", i)
        finally:
            link.drop(w)
        v = store.view(link.clock())
        raise NoAnswerError(
            f"parameters incomplete: {v.params_received} of {v.param_count or '?'} received"
        )

    def set(
        self, name: str, value: float, timeout_s: float = 1.0, retries: int = 3
    ) -> ParamSetResult:
        """PARAM_SET, then wait for the echoed PARAM_VALUE (the only acknowledgement)."""
        if not name or len(name) > 16:
            raise TransactionError(f"{name!r} is not a parameter name (1-16 characters)")
        link = self.link
        sysid, compid = link.target()
        entry = link.store.param(name)
        ptype = entry.type if entry is not None else MAV_PARAM_TYPE_REAL32
        w = link.waiter("PARAM_VALUE", "STATUSTEXT")
        texts: list[str] = []
        try:
            for _ in range(retries):
                link.send("param_set_send", sysid, compid, name.encode(), float(value), ptype)
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    msg = w.get(left)
                    if msg is None:
                        break
                    if msg.get_type() == "STATUSTEXT":
                        texts.append(_text(msg))
                        continue
                    if param_name(msg) != name:
                        continue
                    got = float(msg.param_value)
                    ok = same_value(got, value)
                    reason = ""
                    if not ok:
                        reason = _reason(name, texts)
                        end = time.monotonic() + REASON_WAIT_S
                        while not reason and (left := end - time.monotonic()) > 0:
                            late = w.get(left, lambda m: m.get_type() == "STATUSTEXT")
                            if late is None:
                                break
                            texts.append(_text(late))
                            reason = _reason(name, texts)
                    return ParamSetResult(name, value, got, ok, reason)
        finally:
            link.drop(w)
        raise NoAnswerError(f"{name}: the vehicle did not echo PARAM_VALUE after {retries} tries")

    def fetch_metadata(self, timeout_s: float = 1.5) -> int:
        """Parameter metadata the PX4 / QGC way: REQUEST_MESSAGE(COMPONENT_METADATA), the
        general metadata file over MAVLink FTP, then the parameter file it names. Fills the
        store; returns how many parameters are described. TransactionError when the vehicle
        publishes none."""
        from gcs_tui.ftp_client import FtpClient, uri_path
        from gcs_tui.mav import MSG_ID_COMPONENT_METADATA
        from gcs_tui.param_meta import MetadataError, parameter_uri, parse_parameter_metadata

        link = self.link
        w = link.waiter("COMPONENT_METADATA")
        try:
            from gcs_tui.commands import MAV_CMD_REQUEST_MESSAGE

            link.commands.checked(MAV_CMD_REQUEST_MESSAGE, (float(MSG_ID_COMPONENT_METADATA),),
                                  "COMPONENT_METADATA request")  # fmt: skip
            msg = w.get(timeout_s)
        finally:
            link.drop(w)
        if msg is None:
            raise NoAnswerError("the vehicle accepted but sent no COMPONENT_METADATA")
        ftp = FtpClient(link)
        try:
            uri = parameter_uri(ftp.read(uri_path(msg.uri)))
            if uri is None:
                raise TransactionError("the vehicle's component metadata lists no parameters")
            meta = parse_parameter_metadata(ftp.read(uri_path(uri)))
        except MetadataError as exc:
            raise TransactionError(str(exc)) from None
        link.store.set_param_meta(meta)
        return len(meta)


def _reason(name: str, texts: list[str]) -> str:
    for t in reversed(texts):
        if name in t:
            return t
    return ""


def param_name(msg: Any) -> str:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    return name.rstrip("\x00")


def _text(msg: Any) -> str:
    t = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
    return t.rstrip("\x00")
