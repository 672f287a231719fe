"""research.campaign: the same results whatever the workers, chunks or cluster; resume; designs."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from research import campaign as cp
from research.sweep import main as sweep_main

REPO = Path(__file__).resolve().parents[2]
SHORT = ["--n", "6", "--duration", "0.4", "--controller", "fhybrid", "--controller", "arst"]


def _camp(n=6, **kw) -> cp.Campaign:
    d = dict(
        preset="paper",
        n=n,
        seed=3,
        ts_s=0.2,
        duration_s=0.4,
        controllers=("fhybrid",),
    )
    d.update(kw)
    return cp.Campaign(**d)


def test_records_do_not_depend_on_the_chunk_size():
    c = _camp()
    v = cp.draw_vehicles(c)
    one = cp.run(c, v, workers=0, chunk_size=6, progress=False)
    three = cp.run(c, v, workers=0, chunk_size=2, progress=False)
    odd = cp.run(c, v, workers=0, chunk_size=4, progress=False)
    assert json.dumps(one) == json.dumps(three) == json.dumps(odd)
    assert [r["vehicle"] for r in one["fhybrid"]] == list(range(6))


def test_resume_keeps_finished_chunks_and_redoes_broken_ones(tmp_path):
    c = _camp()
    v = cp.draw_vehicles(c)
    full = cp.run(c, v, workers=0, chunk_size=2, out=tmp_path, progress=False)
    files = sorted((tmp_path / "chunks").glob("chunk-*.json"))
    assert len(files) == 3
    files[1].unlink()  # interrupted before this chunk finished
    files[2].write_text(files[2].read_text()[:40])  # cut short while writing
    stamp = files[0].stat().st_mtime_ns
    said = []
    again = cp.run(c, v, workers=0, chunk_size=2, out=tmp_path, progress=False, log=said.append)
    assert json.dumps(again) == json.dumps(full)
    assert files[0].stat().st_mtime_ns == stamp  # kept, not recomputed
    assert any("1 of 3 chunks kept" in s for s in said)
    other = _camp(seed=4)
    with pytest.raises(cp.CampaignError, match="another campaign"):
        cp.run(other, cp.draw_vehicles(other), workers=0, out=tmp_path, progress=False)


def test_designs_latin_hypercube_and_grid():
    lhs = [
        cp.parse_factor("mass_kg=0.8:1.2", "lhs"),
        cp.parse_factor("inertia_kg_m2[2]=0.02:0.03", "lhs"),
    ]
    pts = cp.design_points(lhs, 10, seed=1)
    m = np.array([p["mass_kg"] for p in pts])
    # one point in each of the 10 strata
    assert sorted(np.floor((m - 0.8) / 0.04).astype(int)) == list(range(10))
    assert pts == cp.design_points(lhs, 10, seed=1)
    grid = [
        cp.parse_factor("mass_kg=0.9,1.0", "grid"),
        cp.parse_factor("motor.resistance_ohm=0.08,0.09,0.1", "grid"),
    ]
    gp = cp.design_points(grid, 6, seed=0)
    assert len({(p["mass_kg"], p["motor.resistance_ohm"]) for p in gp}) == 6
    c = _camp(n=6, factors=tuple(grid))
    v = cp.draw_vehicles(c)
    assert [p.mass_kg for p in v.params] == [0.9, 0.9, 0.9, 1.0, 1.0, 1.0]
    assert v.params[1].motor.resistance_ohm == 0.09
    with pytest.raises(cp.CampaignError, match="not a SimParams field"):
        cp.parse_factor("wingspan=1:2", "lhs")
    with pytest.raises(cp.CampaignError, match="LO < HI"):
        cp.parse_factor("mass_kg=2:1", "lhs")
    with pytest.raises(cp.CampaignError, match="grid has 6 points"):
        cp.design_points(grid, 5, seed=0)


def test_cli_writes_the_table_and_refuses_bad_options(tmp_path, capsys):
    out = tmp_path / "o"
    assert sweep_main([*SHORT, "--workers", "0", "--chunk", "4", "--out", str(out)]) == 0
    rows = (out / "vehicles.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 6  # header + every vehicle of both controllers
    assert rows[0].startswith("controller,vehicle,inertia_factor_phi")
    with pytest.raises(SystemExit):
        sweep_main([*SHORT, "--workers", "0", "--lhs", "mass_kg=oops"])
    assert "values must be numbers" in capsys.readouterr().err


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str, log: Path) -> subprocess.Popen:
    exe = Path(sys.executable).parent / "dask"
    return subprocess.Popen(
        [str(exe), *args],
        cwd=REPO,
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
    )


TINY = ["--n", "4", "--duration", "0.4", "--controller", "fhybrid", "--chunk", "2"]


def _sweep(cwd: Path, *extra: str) -> tuple[bytes, str]:
    cwd.mkdir()
    r = subprocess.run(
        [sys.executable, "-m", "research.sweep", *TINY, "--out", "out", *extra],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert r.returncode == 0, r.stderr
    return (cwd / "out" / "sweep.json").read_bytes(), r.stderr


@pytest.mark.slow
@pytest.mark.timeout(900)  # three campaigns, each a process that loads the controllers
def test_same_sweep_json_on_one_worker_two_workers_and_a_cluster(tmp_path):
    one, _ = _sweep(tmp_path / "w1", "--workers", "1")
    two, err2 = _sweep(tmp_path / "w2", "--workers", "2")
    assert "2 local Dask workers, dashboard" in err2
    assert "100%" in err2  # the progress bar ran to the end
    port = _free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = _dask(
        "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0",
        log=tmp_path / "scheduler.log",
    )  # fmt: skip
    worker = _dask(
        "worker", addr, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
        log=tmp_path / "worker.log",
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while "Registered to" not in (tmp_path / "worker.log").read_text():
            assert time.monotonic() < deadline, (tmp_path / "worker.log").read_text()
            assert worker.poll() is None and sched.poll() is None
            time.sleep(0.2)
        cluster, err3 = _sweep(tmp_path / "cl", "--scheduler", addr)
        assert f"Dask scheduler {addr}" in err3
    finally:
        for p in (worker, sched):
            p.terminate()
        for p in (worker, sched):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert one == two == cluster
    assert json.loads(one)["n"] == 4
    shutil.rmtree(tmp_path / "w1")
