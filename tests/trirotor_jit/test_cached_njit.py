"""The kernel cache is keyed by the sources a kernel is built from: a changed callee in another
file never runs stale machine code, and an edit that no kernel reads recompiles nothing."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import trirotor_jit as jit

REPO = Path(__file__).resolve().parents[2]


def _copy(tmp_path: Path, *packages: str) -> Path:
    for pkg in packages:
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _digest(root: Path, module: str) -> str:
    path = root.joinpath(*module.split(".")).with_suffix(".py")
    return jit.source_digest(module, path)


def _touch(path: Path) -> None:
    path.write_text(path.read_text() + "\n# edited\n")


def test_a_callee_in_another_file_changes_the_callers_directory(tmp_path):
    root = _copy(tmp_path, "autopilot", "simulator")
    flight, estimator, sim = (
        _digest(root, m)
        for m in ("autopilot.control.flight", "autopilot.estimator", "simulator.simulation")
    )
    assert _digest(root, "autopilot.control.flight") == flight  # deterministic
    _touch(root / "autopilot" / "control" / "kernels.py")  # inlined into flight's fused sample
    assert _digest(root, "autopilot.control.flight") != flight
    assert _digest(root, "autopilot.estimator") == estimator  # it calls nothing of control
    assert _digest(root, "simulator.simulation") == sim
    _touch(root / "simulator" / "layout.py")  # constants the physics kernels freeze
    assert _digest(root, "simulator.simulation") != sim


def test_an_edit_no_kernel_reads_recompiles_nothing(tmp_path):
    """Before: any file under autopilot/ (the runtime, a MAVLink service) keyed every kernel."""
    root = _copy(tmp_path, "autopilot", "simulator")
    kernels = ("autopilot.control.flight", "autopilot.estimator", "simulator.simulation")
    before = [_digest(root, m) for m in kernels]
    for rel in ("autopilot/runtime.py", "autopilot/mavlink/telemetry.py", "simulator/demo.py"):
        _touch(root / rel)
    assert [_digest(root, m) for m in kernels] == before
    sources = jit.kernel_sources("autopilot.control.flight", root / "autopilot/control/flight.py")
    names = {p.relative_to(root).as_posix() for p in sources}
    assert "autopilot/control/kernels.py" in names and "autopilot/runtime.py" not in names


def test_relative_and_parenthesised_imports_are_followed(tmp_path):
    pkg = tmp_path / "pk"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("X = 1\n")
    (pkg / "b.py").write_text("Y = 2\n")
    (pkg / "c.py").write_text("Z = 3\n")
    (pkg / "unused.py").write_text("")
    (pkg / "sub" / "k.py").write_text(
        "import os\nfrom . import a\nfrom .. import (\n    b,  # comment\n)\n"
        "def f():\n    import pk.c as c\n"
    )
    files = jit.kernel_sources("pk.sub.k", pkg / "sub" / "k.py")
    names = sorted(p.relative_to(tmp_path).as_posix() for p in files)
    assert names == [
        "pk/__init__.py",
        "pk/b.py",
        "pk/c.py",
        "pk/sub/__init__.py",
        "pk/sub/a.py",
        "pk/sub/k.py",
    ]


def _run(code: str, cwd: Path, env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_an_edited_inlined_callee_is_never_stale(tmp_path):
    """numba's own cache=True would run the old callee here (it checks only the caller's file)."""
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    callee = pkg / "callee.py"
    callee.write_text(
        textwrap.dedent(
            """
            from trirotor_jit import cached_njit

            @cached_njit(inline="always")
            def f():
                return 1
            """
        )
    )
    (pkg / "caller.py").write_text(
        textwrap.dedent(
            """
            from kpkg.callee import f
            from trirotor_jit import cached_njit

            @cached_njit
            def g():
                return f() + 10
            """
        )
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["TRIROTOR_CACHE_DIR"] = str(tmp_path / "cache")
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(REPO)])
    code = "from kpkg.caller import g; print(g())"
    assert _run(code, tmp_path, env) == "11"
    assert _run(code, tmp_path, env) == "11"  # loaded from the cache
    versions = list((tmp_path / "cache" / "numba" / "kpkg.caller").iterdir())
    assert len(versions) == 1 and any(versions[0].rglob("*.nbi"))
    callee.write_text(callee.read_text().replace("return 1", "return 2"))
    assert _run(code, tmp_path, env) == "12"
    assert len(list((tmp_path / "cache" / "numba" / "kpkg.caller").iterdir())) == 2
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")  # the user's choice is honoured as is
    assert _run(code, tmp_path, env) == "12"
    assert any((tmp_path / "mine").rglob("*.nbi"))


def test_prune_keeps_the_most_recently_used_versions(tmp_path):
    parent = tmp_path / "numba" / "m"
    parent.mkdir(parents=True)
    old = 1_000_000.0
    for i in range(jit.KEEP + 3):
        (parent / f"v{i:02d}").mkdir()
        os.utime(parent / f"v{i:02d}", (old + i, old + i))
    jit._prune(parent)
    left = sorted(p.name for p in parent.iterdir())
    assert left == [f"v{i:02d}" for i in range(4, jit.KEEP + 3)]  # KEEP - 1 newest


def test_prune_never_removes_a_version_in_use(tmp_path):
    parent = tmp_path / "numba" / "m"
    parent.mkdir(parents=True)
    for i in range(jit.KEEP + 3):
        (parent / f"v{i:02d}").mkdir()
    jit._prune(parent)
    assert len(list(parent.iterdir())) == jit.KEEP + 3


def test_the_old_whole_cache_versions_are_removed_once_unused(tmp_path):
    numba_dir = tmp_path / "numba"
    (numba_dir / "0123456789abcdef").mkdir(parents=True)
    (numba_dir / "fedcba9876543210").mkdir()
    (numba_dir / "autopilot.estimator").mkdir()
    os.utime(numba_dir / "0123456789abcdef", (1_000_000.0, 1_000_000.0))
    os.utime(numba_dir / "autopilot.estimator", (1_000_000.0, 1_000_000.0))
    jit._prune_legacy(numba_dir)
    assert sorted(p.name for p in numba_dir.iterdir()) == [
        "autopilot.estimator",
        "fedcba9876543210",
    ]
