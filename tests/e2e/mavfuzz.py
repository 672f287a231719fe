"""A seeded MAVLink fuzzer: every common-dialect message with extreme fields, mangled frames.

``datagrams(seed, n)`` yields ``n`` datagrams, reproducibly from ``seed``:

- every message of the common dialect (``pymavlink.dialects.v20.common``), its fields filled
  with extremes for their type (NaN, +-inf, +-FLT_MAX, -0.0, 0, 1, the integer type's limits,
  random values; char arrays of random bytes), addressed to the vehicle (system 1 or 0), packed
  as MAVLink 2 and, for ids below 256, as MAVLink 1;
- and, from those frames: single bit flips, truncation, a wrong CRC, a wrong length byte, the
  signed flag without a signature, frames glued into one datagram, and plain noise.

Used by ``tests/e2e/test_fuzz.py`` (bounded, in CI) and ``benchmarks/fuzz_campaign.py``
(longer). Commands that end the process on purpose (reboot/shutdown) are not generated as
valid frames; a mutation may still produce one, as any client could.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Iterator

from pymavlink.dialects.v20 import common as C

FLT_MAX = 3.4028234663852886e38
FLOATS = (math.nan, math.inf, -math.inf, FLT_MAX, -FLT_MAX, -0.0, 0.0, 1.0, -1.0, 1e-45, 1e12)
INT_LIMITS = {
    "int8_t": (-128, 127),
    "uint8_t": (0, 255),
    "int16_t": (-32768, 32767),
    "uint16_t": (0, 65535),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN = 246
TARGETS = ("target_system",)
MUTATIONS = ("flip", "truncate", "crc", "length", "signed_flag", "glue", "noise")


def message_classes() -> list[type]:
    """Every message class of the common dialect, in id order."""
    return [C.mavlink_map[k] for k in sorted(C.mavlink_map)]


def _value(rng: random.Random, ftype: str):
    base = ftype.split("[")[0]
    if base in ("float", "double"):
        if rng.random() < 0.7:
            return rng.choice(FLOATS)
        return rng.uniform(-1e6, 1e6)
    if base == "char":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 20)))
    lo, hi = INT_LIMITS.get(base, (0, 255))
    r = rng.random()
    if r < 0.3:
        return rng.choice((lo, hi))
    if r < 0.5:
        return rng.choice((0, 1, 2, max(lo, -1)))
    return rng.randint(lo, hi)


def random_message(rng: random.Random, cls: type):
    """An instance of ``cls`` with extreme fields, addressed to system 1 (or broadcast)."""
    args = []
    for name, ftype, alen in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths, strict=True):
        if name == "target_system":
            args.append(rng.choice((1, 1, 1, 0)))
        elif name == "target_component":
            args.append(rng.choice((1, 1, 0)))
        elif alen and ftype != "char":
            args.append([_value(rng, ftype) for _ in range(alen)])
        else:
            args.append(_value(rng, ftype))
    msg = cls(*args)
    if getattr(msg, "command", None) == MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
        msg.command = 0
    return msg


def pack(rng: random.Random, msg, mav_v2, mav_v1) -> bytes | None:
    """``msg`` as a frame (v1 for some ids below 256), or None if pymavlink cannot pack it."""
    try:
        if msg.id < 256 and rng.random() < 0.3:
            return msg.pack(mav_v1, force_mavlink1=True)
        return msg.pack(mav_v2)
    except (struct.error, OverflowError, TypeError, ValueError, AttributeError, IndexError):
        return None


def mutate(rng: random.Random, frame: bytes, pool: list[bytes]) -> bytes:
    kind = rng.choice(MUTATIONS)
    b = bytearray(frame)
    if kind == "flip":
        i = rng.randrange(len(b) * 8)
        b[i // 8] ^= 1 << (i % 8)
    elif kind == "truncate":
        b = b[: rng.randrange(1, len(b))]
    elif kind == "crc":
        b[-1] ^= rng.randrange(1, 256)
    elif kind == "length":
        b[1] = rng.randrange(256)
    elif kind == "signed_flag":
        if b[0] == 0xFD:
            b[2] |= 0x01
        else:
            b[0] = 0xFD
    elif kind == "glue":
        parts = [frame, *(rng.choice(pool) for _ in range(rng.randrange(1, 4)))]
        b = bytearray(b"".join(parts))
    else:
        b = bytearray(rng.randbytes(rng.randrange(1, 300)))
    return bytes(b)


def datagrams(seed: int, n: int, valid_share: float = 0.5) -> Iterator[bytes]:
    """``n`` datagrams from ``seed``: about ``valid_share`` well-formed frames, the rest
    mangled (each kind of mutation equally often)."""
    rng = random.Random(seed)
    classes = message_classes()
    mav2 = C.MAVLink(None, srcSystem=200, srcComponent=190)
    mav1 = C.MAVLink(None, srcSystem=201, srcComponent=190)
    pool: list[bytes] = []
    i = 0
    while len(pool) < 8 * len(classes):  # every message several times, in id order first
        cls = classes[i % len(classes)] if i < len(classes) else rng.choice(classes)
        i += 1
        frame = pack(rng, random_message(rng, cls), mav2, mav1)
        if frame is not None:
            pool.append(frame)
    for k in range(n):
        if k < len(classes):
            yield pool[k]  # each message class once, well formed, at the start
        elif rng.random() < valid_share:
            if rng.random() < 0.05:  # fresh extremes now and then; mostly the pool (cheap)
                frame = pack(rng, random_message(rng, rng.choice(classes)), mav2, mav1)
                yield frame if frame is not None else rng.choice(pool)
            else:
                yield rng.choice(pool)
        else:
            yield mutate(rng, rng.choice(pool), pool)
