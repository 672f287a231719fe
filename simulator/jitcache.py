"""Where numba keeps the compiled kernels: one directory per version of their source.

numba's ``cache=True`` checks only the source file of the function it loads. A compiled caller
keeps the machine code it inlined from a callee in another file, even after that file changed:
``autopilot/control/flight.py``'s fused sample calls ``kernels.fhybrid_step``, and an edited
``kernels.py`` ran stale code there until the cache was deleted by hand. So the whole cache
directory is keyed by a digest of every source file of the packages that hold kernels. Any
change compiles everything once (about 7 s, or ahead of time with ``python -m
simulator.warmup``); stale machine code is never loaded.

``configure()`` runs when ``simulator`` or ``autopilot`` is imported, before any kernel is
defined. It honours a ``NUMBA_CACHE_DIR`` the user set, and it needs only the standard
library, so it costs the emulator's fast first heartbeat nothing measurable (~2 ms).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
from pathlib import Path

PACKAGES = ("simulator", "autopilot")
"""The packages whose sources define or call numba kernels (all files: a kernel also freezes
the module constants it reads at compile time)."""

KEEP = 32
"""Versions kept side by side (about 3 MB each); the least recently used ones are removed when
a new one starts. Several checkouts share the cache (worktrees, CI jobs): with 8, each edit in
any of them evicted a version another was still running, whose next start then recompiled for
7-35 s and overran the test harness's start timeout (issue 11, suite flakes)."""
IN_USE_S = 3600.0
"""A version used within this many seconds is never removed, whatever KEEP says."""


def cache_root() -> Path:
    """``$TRIROTOR_CACHE_DIR`` if set, else ``~/.cache/trirotor-sitl`` (shared with the fuzzy
    surface cache)."""
    env = os.environ.get("TRIROTOR_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "trirotor-sitl"


def source_digest() -> str:
    """A digest of every ``.py`` file (path and content) of :data:`PACKAGES`."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> Path | None:
    """Point numba's cache at ``cache_root()/numba/<digest>``; returns that directory, or None
    when the user chose ``NUMBA_CACHE_DIR`` themselves."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    directory = cache_root() / "numba" / source_digest()
    if not directory.exists():
        _prune(directory.parent)
    else:
        with contextlib.suppress(OSError):
            os.utime(directory)  # mark it used: pruning removes the least recently used
    os.environ["NUMBA_CACHE_DIR"] = str(directory)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        # numba was imported first: its config read the environment already. The cache
        # locator reads config.CACHE_DIR when a kernel is decorated, which is still ahead.
        config.CACHE_DIR = str(directory)
    return directory


def _prune(parent: Path) -> None:
    """Best effort: keep the KEEP - 1 most recently used versions, making room for a new one;
    never one used in the last IN_USE_S seconds."""
    import time

    with contextlib.suppress(OSError):
        versions = sorted(
            (p for p in parent.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime
        )
        now = time.time()
        for old in versions[: max(0, len(versions) - (KEEP - 1))]:
            if now - old.stat().st_mtime > IN_USE_S:
                shutil.rmtree(old, ignore_errors=True)
