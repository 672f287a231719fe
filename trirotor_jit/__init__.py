"""``cached_njit``: numba's on-disk kernel cache, keyed by the sources a kernel is built from.

This package is neutral ground: ``simulator`` and ``autopilot`` both define numba kernels and
both import this helper, and it imports neither of them (only the standard library, and numba
when the first kernel is decorated). So neither package has to import the other to get a
correct kernel cache (docs/ARCHITECTURE.md).

Why a helper at all: numba's ``cache=True`` checks only the source file of the function it
loads. A compiled caller keeps the machine code it inlined from a callee in another file, even
after that file changed (``autopilot/control/flight.py``'s fused sample inlines
``kernels.fhybrid_step``; an edited ``kernels.py`` once ran stale code there until the cache was
deleted by hand), and a kernel freezes the module constants it reads (``simulator/layout.py``)
at compile time. So every module's kernels are cached in a directory of their own,

    ``cache_root()/numba/<module>/<digest>``

where the digest covers the module's source and every module of the same top-level package it
imports, transitively (at module level, in functions, or for type checking: a superset is only
a recompile, a missed file would be stale code). Editing ``kernels.py`` recompiles its own
kernels and ``flight.py``'s, not the simulator's; editing the runtime, a MAVLink service or a
figure recompiles nothing. A kernel that called a kernel of another top-level package would not
be covered; the import rules forbid such an edge (tests/test_architecture.py).

A ``NUMBA_CACHE_DIR`` the user set is honoured as is (their choice; numba's own semantics).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

KEEP = 32
"""Versions of one module's kernels kept side by side; the least recently used ones are removed
when a new one starts. Several checkouts share the cache (worktrees, CI jobs): with too few,
an edit in one of them evicted a version another was still running, whose next start then
recompiled for 7-35 s and overran the test harness's start timeout (issue 11, suite flakes)."""
IN_USE_S = 3600.0
"""A version used within this many seconds is never removed, whatever KEEP says."""

_LEGACY = re.compile(r"[0-9a-f]{16}")
"""The one-directory-for-everything versions of the old scheme (``numba/<digest>``)."""

_directories: dict[str, Path] = {}  # module -> its cache directory, once per process
_imported: dict[str, list[str]] = {}  # source file -> the names it imports


def cache_root() -> Path:
    """``$TRIROTOR_CACHE_DIR`` if set, else ``~/.cache/trirotor-sitl`` (shared with the fuzzy
    surface cache)."""
    env = os.environ.get("TRIROTOR_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "trirotor-sitl"


def kernel_sources(module: str, path: Path) -> list[Path]:
    """The source of ``module`` (file ``path``) and of every module of its top-level package it
    imports, transitively, sorted."""
    root = str(_root(module, path))
    top = module.split(".")[0]
    files: dict[str, str | None] = {module: os.path.realpath(path)}  # module -> file
    todo = [module]
    while todo:
        name = todo.pop()
        file = files[name]
        if file is None:
            continue
        for imported in _imports(name, file):
            if imported.split(".")[0] != top:
                continue
            for sub in _package_chain(imported):
                if sub not in files:
                    files[sub] = _module_file(root, sub)
                    todo.append(sub)
    return sorted({Path(f) for f in files.values() if f is not None})


def source_digest(module: str, path: Path) -> str:
    """A digest of :func:`kernel_sources` (each file's path relative to the package root's
    parent, and its bytes)."""
    files = kernel_sources(module, path)
    base = _root(module, path)
    h = hashlib.sha256()
    for file in files:
        h.update(file.relative_to(base).as_posix().encode())
        h.update(b"\0")
        h.update(file.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_directory(module: str, path: Path) -> Path:
    """``cache_root()/numba/<module>/<digest>``, created (pruning old versions) or marked used."""
    directory = _directories.get(module)
    if directory is not None:
        return directory
    directory = cache_root() / "numba" / module / source_digest(module, path)
    if directory.exists():
        with contextlib.suppress(OSError):
            os.utime(directory)  # mark it used: pruning removes the least recently used
    else:
        _prune(directory.parent)
        _prune_legacy(directory.parent.parent)
        with contextlib.suppress(OSError):
            directory.mkdir(parents=True, exist_ok=True)
    _directories[module] = directory
    return directory


def cached_njit(func: F | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)``, cached under :func:`cache_directory` of the
    function's module. Use bare (``@cached_njit``) or with numba's options
    (``@cached_njit(error_model="numpy")``, ``@cached_njit(inline="always")``)."""
    if func is None:
        return lambda f: cached_njit(f, **options)
    import numba
    from numba.core import config

    if os.environ.get("NUMBA_CACHE_DIR"):
        return numba.njit(cache=True, **options)(func)
    spec = func.__globals__.get("__spec__")  # its real name also under ``python -m``
    module = spec.name if spec is not None and spec.name else func.__module__
    directory = cache_directory(module, Path(func.__code__.co_filename))
    # numba's locator reads config.CACHE_DIR while decorating, not after (numba sets the
    # config's names from the environment at run time, hence getattr/setattr)
    before = getattr(config, "CACHE_DIR", "")
    setattr(config, "CACHE_DIR", str(directory))  # noqa: B010
    try:
        return numba.njit(cache=True, **options)(func)
    finally:
        setattr(config, "CACHE_DIR", before)  # noqa: B010


def _root(module: str, path: Path) -> Path:
    """The directory that holds ``module``'s top-level package (or the module itself)."""
    depth = len(module.split(".")) - (0 if path.name == "__init__.py" else 1)
    return path.resolve().parents[depth]


_IMPORT = re.compile(
    rb"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+([^\n#]*))",
    re.M,
)
"""An import statement at the start of a line (also in a function, or a docstring: a superset
of the imports is harmless). Read with a pattern, not ``ast``: parsing the sources cost tens of
milliseconds at every start, this costs well under one."""


def _imports(module: str, path: str) -> list[str]:
    """Every module name ``path`` imports (relative names resolved), and for ``from X import
    a`` also ``X.a`` (it may be a module)."""
    key = f"{module}\0{path}"
    if key not in _imported:
        _imported[key] = _read_imports(module, path)
    return _imported[key]


def _read_imports(module: str, path: str) -> list[str]:
    try:
        with open(path, "rb") as f:
            text = f.read()
    except OSError:
        return []
    is_pkg = os.path.basename(path) == "__init__.py"
    out: list[str] = []
    for m in _IMPORT.finditer(text):
        source, names, plain = m.group(1), m.group(2), m.group(3)
        if plain is not None:
            out += [n.split()[0] for n in plain.decode(errors="replace").split(",") if n.split()]
            continue
        target = source.decode()
        level = len(target) - len(target.lstrip("."))
        if level:
            base = module.split(".") if is_pkg else module.split(".")[:-1]
            base = base[: len(base) - (level - 1)]
            rest = target[level:]
            target = ".".join([*base, rest] if rest else base)
        out.append(target)
        for n in names.decode(errors="replace").strip("()").replace("\\", " ").split(","):
            n = n.split("#")[0].split()
            if n and n[0] != "*":
                out.append(f"{target}.{n[0]}")
    return out


def _package_chain(name: str) -> list[str]:
    """``a.b.c`` -> ``a``, ``a.b``, ``a.b.c``: importing a module runs its packages first."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def _module_file(root: str, name: str) -> str | None:
    base = os.path.join(root, *name.split("."))
    for candidate in (os.path.join(base, "__init__.py"), base + ".py"):
        if os.path.isfile(candidate):
            return os.path.realpath(candidate)
    return None


def _prune(parent: Path) -> None:
    """Best effort: keep the KEEP - 1 most recently used versions, making room for a new one;
    never one used in the last IN_USE_S seconds."""
    with contextlib.suppress(OSError):
        versions = sorted(
            (p for p in parent.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime
        )
        now = time.time()
        for old in versions[: max(0, len(versions) - (KEEP - 1))]:
            if now - old.stat().st_mtime > IN_USE_S:
                shutil.rmtree(old, ignore_errors=True)


def _prune_legacy(numba_dir: Path) -> None:
    """Best effort: remove the old scheme's whole-cache versions once unused for IN_USE_S."""
    with contextlib.suppress(OSError):
        now = time.time()
        for p in numba_dir.iterdir():
            if p.is_dir() and _LEGACY.fullmatch(p.name) and now - p.stat().st_mtime > IN_USE_S:
                shutil.rmtree(p, ignore_errors=True)
