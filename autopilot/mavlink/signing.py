"""MAVLink 2 message signing, as the signing spec (mavlink.io guide/message_signing) says.

With a key (``--signing-key FILE``, or one set by SETUP_SIGNING over a serial link) every frame
the vehicle sends is signed, and a received frame is accepted only if:

- its signature (SHA-256 over key + frame up to the timestamp, first 48 bits) is right;
- its timestamp is newer than the last accepted one of the same *stream*, the tuple
  (system id, component id, link id) carried by the frame, whatever address or link it came
  from: a captured frame replayed from another port is refused;
- for a stream not seen before, its timestamp is at most one minute behind the vehicle's
  current timestamp, which is max(wall clock now, the newest accepted timestamp): not the time
  the vehicle started.

The checks run in that order, on a copy of nothing: a frame that fails any of them changes no
state (pymavlink's own check records a new stream's timestamp before it checks the signature,
so one forged frame stamped 2^47 locked the real client out for good; it is not used).

Unsigned frames are refused, except (the spec's "accepting unsigned packets" rules, as
ArduPilot and PX4 apply them): RADIO_STATUS from anywhere (telemetry radios cannot sign), and
everything on a serial link, the secure channel (PX4's MAV_SIGN_CFG = 1, ArduPilot's USB
channel). A refused frame is counted (``RxCounters.bad_signature`` and the reasons in
:class:`SigningStats`) and never makes its sender a peer, so it gets no telemetry.

SETUP_SIGNING is accepted on a serial link only (MAVProxy's ``signing setup`` sends it); on a
UDP link it is refused with a STATUSTEXT. The key is stored atomically (mode 0600) in the
``--signing-key`` file when there is one. A zero key with a zero timestamp (MAVProxy's
``signing remove``) switches signing off. SETUP_SIGNING frames are never written to the tlog.

The vehicle's timestamp is persisted, as the spec asks of a system that may lack a reliable
clock: with a ``--signing-key`` file, the newest timestamp is written to ``KEYFILE.timestamp``
(fsync'd atomic replace, in a background thread) at most once a minute of wall time and at
shutdown, and read back at start. The vehicle's time never starts behind it, so after a restart
with a clock set back (no RTC, a VM snapshot) a frame captured before the last save is still
stale, not fresh. An unreadable or corrupt timestamp file is reported and ignored (the wall
clock still bounds freshness).

Key file: 32 raw bytes, or 64 hex characters, or any other text used as a passphrase and hashed
with SHA-256 (what MAVProxy's ``signing setup PASSPHRASE`` does). MAVSDK cannot sign: do not
give a key when it is a client.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot.mavlink.codec import M
from autopilot.mavlink.link import Link
from autopilot.mavlink.router import Peer, Router
from autopilot.parameters import DurableWriter, atomic_write

EPOCH_2015_S = 1420070400  # MAVLink signing timestamps count 10 us ticks since 2015-01-01
FRESH_TICKS = 6_000_000  # one minute in 10 us ticks
SAVE_EVERY_US = 60_000_000  # persist the vehicle's timestamp once a minute (the spec's figure)
SIGNATURE_LEN = 13  # link id (1) + timestamp (6) + signature (6)
MAVLINK_IFLAG_SIGNED = 0x01
UNSIGNED_ANYWHERE = frozenset({M.MAVLINK_MSG_ID_RADIO_STATUS})


class SigningError(ValueError):
    """A signing key that cannot be read or used (the message says which file and why)."""


def load_key(path: Path) -> bytes:
    """The 32-byte secret key from ``path``; SigningError if missing or empty."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise SigningError(f"cannot read signing key {path}: {exc.strerror or exc}") from None
    if len(raw) == 32:
        return raw
    text = raw.decode("utf-8", "replace").strip()
    if not text:
        raise SigningError(f"signing key file {path} is empty")
    if len(text) == 64:
        with contextlib.suppress(ValueError):  # 64 characters that are not hex: a passphrase
            return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def signing_timestamp(unix_us: int) -> int:
    """Unix time in us -> MAVLink signing ticks (10 us since 2015-01-01)."""
    return max(0, (unix_us - EPOCH_2015_S * 1_000_000) // 10)


@dataclass
class SigningStats:
    accepted: int = 0
    unsigned: int = 0  # refused: no signature where one is needed
    bad_signature: int = 0  # refused: wrong key or altered frame
    replayed: int = 0  # refused: timestamp not newer than its stream's last one
    stale: int = 0  # refused: a new stream more than a minute behind the vehicle's time
    unsigned_allowed: int = 0  # accepted without a signature (serial link, RADIO_STATUS)


class Signing:
    """The vehicle's signing state: the key, one timestamp table for every link and address,
    and the vehicle's current timestamp. A router service (SETUP_SIGNING) and the router's
    ``accept`` hook."""

    def __init__(
        self,
        router: Router,
        key: bytes | None,
        clock_us: Callable[[], int],
        key_path: Path | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        """``clock_us()`` is the wall clock in Unix microseconds (the runtime's)."""
        self.router = router
        self.clock_us = clock_us
        self.key_path = key_path
        self.log = log or (lambda text: None)
        self.stats = SigningStats()
        self.streams: dict[tuple[int, int, int], int] = {}
        self._saved_ts = self._load_timestamp()  # what is on disk (0: nothing usable)
        self.timestamp = max(signing_timestamp(clock_us()), self._saved_ts)
        self._saved_at_us = clock_us()
        self._writer: DurableWriter | None = None
        self.key: bytes | None = None
        self.set_key(key)
        router.accept = self.accept

    # -- state ---------------------------------------------------------------------------------
    @property
    def timestamp_path(self) -> Path | None:
        """Where the vehicle's timestamp is kept: beside the key file (None without one)."""
        if self.key_path is None:
            return None
        return self.key_path.with_name(self.key_path.name + ".timestamp")

    def _load_timestamp(self) -> int:
        path = self.timestamp_path
        if path is None:
            return 0
        try:
            text = path.read_text(encoding="ascii").strip()
        except FileNotFoundError:
            return 0
        except (OSError, UnicodeDecodeError) as exc:
            self.log(f"warning: signing timestamp {path} not read ({exc}); using the clock")
            return 0
        if not text.isdigit() or int(text) >= 2**48:
            self.log(f"warning: signing timestamp {path} is corrupt ({text[:20]!r}); ignored")
            return 0
        return int(text)

    def save_timestamp(self, wait: bool = False) -> None:
        """Hand the vehicle's timestamp to the background writer (``wait``: until on disk)."""
        path = self.timestamp_path
        if path is None or self.key is None:
            return
        ts = self.now()
        if ts != self._saved_ts:
            if self._writer is None:
                self._writer = DurableWriter(path, name="signing-timestamp")
            self._writer.submit(ts, f"{ts}\n".encode("ascii"))
            self._saved_ts = ts
        if wait and self._writer is not None:
            self._writer.flush()
            _, failures = self._writer.poll()
            for _gen, exc in failures:
                self.log(f"error: signing timestamp not stored in {path}: {exc}")

    def close(self) -> None:
        """At shutdown: the timestamp on disk, the writer stopped."""
        self.save_timestamp(wait=True)
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def now(self) -> int:
        """The vehicle's timestamp: the wall clock, or the newest accepted one if later."""
        self.timestamp = max(self.timestamp, signing_timestamp(self.clock_us()))
        return self.timestamp

    def set_key(self, key: bytes | None) -> None:
        """Start signing with ``key`` (None: stop). Outgoing frames of every link carry that
        link's id and a timestamp no older than :meth:`now`."""
        if key is not None and len(key) != 32:
            raise SigningError("signing key must be 32 bytes")
        self.key = key
        self.streams.clear()  # timestamps seen under another key prove nothing now
        for lk in self.router.links:
            sig = self.router.encoders[id(lk)].mav.signing
            sig.secret_key = key
            sig.sign_outgoing = key is not None
            sig.link_id = self.router.link_ids[id(lk)]
            sig.timestamp = self.now()

    @property
    def enabled(self) -> bool:
        return self.key is not None

    # -- receive -------------------------------------------------------------------------------
    def accept(self, msg: M.MAVLink_message, link: Link) -> bool | None:
        """The verdict on one decoded frame: True (accepted), False (refused), None (accepted
        unsigned, RADIO_STATUS on a UDP link: handled, but its sender does not become a peer).
        State changes only for an accepted signed frame."""
        if self.key is None:
            return True
        buf = bytes(msg.get_msgbuf())
        st = self.stats
        signed = buf[:1] == b"\xfd" and len(buf) > SIGNATURE_LEN and buf[2] & MAVLINK_IFLAG_SIGNED
        if not signed:
            if not link.datagram:
                st.unsigned_allowed += 1
                return True  # the secure channel
            if msg.get_msgId() in UNSIGNED_ANYWHERE:
                st.unsigned_allowed += 1
                return None
            st.unsigned += 1
            return False
        expect = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(expect, buf[-6:]):
            st.bad_signature += 1
            return False
        link_id = buf[-13]
        ts = int.from_bytes(buf[-12:-6], "little")
        stream = (msg.get_srcSystem(), msg.get_srcComponent(), link_id)
        last = self.streams.get(stream)
        if last is not None:
            if ts <= last:
                st.replayed += 1
                return False
        elif ts + FRESH_TICKS < self.now():
            st.stale += 1
            return False
        self.streams[stream] = ts
        if ts > self.timestamp:
            self.timestamp = ts
        st.accepted += 1
        return True

    # -- service -------------------------------------------------------------------------------
    def handle(self, msg: M.MAVLink_message, peer: Peer) -> bool:
        if msg.get_msgId() != M.MAVLINK_MSG_ID_SETUP_SIGNING:
            return False
        if peer.link.datagram:
            self.router.statustext(
                M.MAV_SEVERITY_WARNING,
                "SETUP_SIGNING refused: keys are set over a serial link only",
                peer,
            )
            return True
        key = bytes(msg.secret_key)
        if key == b"\0" * 32 and msg.initial_timestamp == 0:
            self.set_key(None)
            self._store(None)
            self.router.statustext(M.MAV_SEVERITY_NOTICE, "signing off (SETUP_SIGNING)", peer)
            return True
        self.timestamp = max(self.timestamp, int(msg.initial_timestamp))
        self.set_key(key)
        where = self._store(key)
        self.save_timestamp()
        self.router.statustext(M.MAV_SEVERITY_NOTICE, f"signing key set{where}", peer)
        return True

    def _store(self, key: bytes | None) -> str:
        if self.key_path is None:
            return " (not stored: no --signing-key file)"
        try:
            if key is None:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.key_path)
            else:
                atomic_write(self.key_path, key.hex().encode() + b"\n", mode=0o600)
        except OSError as exc:
            self.log(f"error: signing key not stored in {self.key_path}: {exc}")
            return f" (NOT stored: {exc.strerror or exc})"
        return f", stored in {self.key_path.name}"

    def tick(self, now_s: float) -> None:
        """Keep the outgoing timestamps at the vehicle's time (a client that connects an hour
        after start refuses a new stream stamped an hour ago)."""
        if self.key is None:
            return
        t = self.now()
        for enc in self.router.encoders.values():
            sig = enc.mav.signing
            if sig.timestamp < t:
                sig.timestamp = t
        wall = self.clock_us()
        if wall - self._saved_at_us >= SAVE_EVERY_US:
            self._saved_at_us = wall
            self.save_timestamp()
            if self._writer is not None:
                for _gen, exc in self._writer.poll()[1]:
                    self.log(f"error: signing timestamp not stored: {exc}")


def setup_signing(
    router: Router,
    key: bytes | None,
    clock_us: Callable[[], int],
    key_path: Path | None = None,
    log: Callable[[str], None] | None = None,
) -> Signing:
    """Sign everything the router sends and require signatures on what it receives; returns
    the :class:`Signing` service (append it to ``router.services`` for SETUP_SIGNING)."""
    return Signing(router, key, clock_us, key_path, log)


__all__ = ["Signing", "SigningError", "load_key", "setup_signing"]
