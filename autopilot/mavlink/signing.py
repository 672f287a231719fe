"""MAVLink 2 message signing (``--signing-key FILE``).

With a key every outgoing frame is signed and every incoming frame must carry a valid signature
with a fresh timestamp; unsigned, wrongly signed and replayed frames are dropped and counted
(``RxCounters.bad_signature``). MAVSDK cannot sign: do not give a key when it is a client.

Key file: 32 raw bytes, or 64 hex characters, or any other text used as a passphrase and hashed
with SHA-256 (what MAVProxy's ``signing setup PASSPHRASE`` does).
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Callable
from pathlib import Path

from autopilot.mavlink.codec import Decoder
from autopilot.mavlink.router import Router

EPOCH_2015_S = 1420070400  # MAVLink signing timestamps count 10 us ticks since 2015-01-01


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
    return max(0, (unix_us - EPOCH_2015_S * 1_000_000) // 10)


def setup_signing(router: Router, key: bytes, clock_us: Callable[[], int]) -> None:
    """Sign everything the router sends and require signatures on what it receives."""
    if len(key) != 32:
        raise SigningError("signing key must be 32 bytes")
    ts = signing_timestamp(clock_us())
    for link_id, enc in enumerate(router.encoders.values()):
        sig = enc.mav.signing
        sig.secret_key = key
        sig.sign_outgoing = True
        sig.link_id = link_id & 0xFF
        sig.timestamp = ts

    def install(dec: Decoder) -> None:
        sig = dec.mav.signing
        sig.secret_key = key
        sig.sign_outgoing = False
        sig.allow_unsigned_callback = None
        sig.timestamp = ts

    router.decoder_setup = install
    for peer in router.peers.values():
        install(peer.decoder)
