"""numba's kernel cache is keyed by the kernels' sources, so stale machine code never loads."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from simulator import jitcache

REPO = Path(__file__).resolve().parents[2]


def test_digest_changes_with_any_source_file(tmp_path):
    """A callee edited in one file must change the cache directory of every caller."""
    for pkg in jitcache.PACKAGES:
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "simulator" / "jitcache.py", tmp_path / "simulator" / "jitcache.py")
    code = "import simulator.jitcache as j; print(j.source_digest())"
    env = dict(os.environ, TRIROTOR_CACHE_DIR=str(tmp_path / "cache"))  # not the user's cache

    def digest() -> str:
        out = subprocess.run(
            [sys.executable, "-c", code],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()

    first = digest()
    assert digest() == first  # deterministic
    kernels = tmp_path / "autopilot" / "control" / "kernels.py"
    kernels.write_text(kernels.read_text() + "\n# edited\n")
    assert digest() != first


def test_cache_directory_follows_the_digest_and_honours_the_user(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["TRIROTOR_CACHE_DIR"] = str(tmp_path)
    code = "import os, simulator; print(os.environ['NUMBA_CACHE_DIR'])"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, check=True
    )
    assert Path(out.stdout.strip()) == tmp_path / "numba" / jitcache.source_digest()
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == str(tmp_path / "mine")


def test_old_versions_are_pruned(tmp_path):
    parent = tmp_path / "numba"
    for i in range(jitcache.KEEP + 3):
        d = parent / f"v{i:02d}"
        d.mkdir(parents=True)
        os.utime(d, (1000 + i, 1000 + i))
    jitcache._prune(parent)
    left = sorted(p.name for p in parent.iterdir())
    assert left == [f"v{i:02d}" for i in range(4, jitcache.KEEP + 3)]  # KEEP - 1 newest


def test_a_version_in_use_by_another_checkout_is_not_pruned(tmp_path):
    # Six worktrees shared ~/.cache: every edit anywhere evicted the oldest of 8 versions,
    # often one a running test suite still used (it recompiled and its starts timed out).
    parent = tmp_path / "numba"
    for i in range(jitcache.KEEP + 3):
        (parent / f"v{i:02d}").mkdir(parents=True)  # all used just now
    jitcache._prune(parent)
    assert len(list(parent.iterdir())) == jitcache.KEEP + 3
