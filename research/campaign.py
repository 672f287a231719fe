"""Execution layer for Monte-Carlo campaigns: vehicles in chunks on a Dask cluster.

``trirotor-sweep`` says *what* one vehicle's run computes (research.sweep: the draws, the
flight, the metrics, the tables); this module says *where* the runs happen. The campaign's
vehicles are drawn once, on the client, from the seed; they are cut into chunks of
``chunk_size`` vehicles; each chunk is one task (``run_chunk``: research.sweep.fly on the batch
simulator, then research.sweep.vehicle_records) sent to a Dask worker; the records come back
in vehicle order and research.sweep.summary_of summarises them. The batch simulator is
bit-identical to single runs vehicle by vehicle, so a seed gives the same records, and so the
same sweep.json, whatever the number of workers or the chunk size.

Where it runs:

* ``workers=N`` (default: the machine's cores): an embedded ``distributed.LocalCluster`` of N
  single-threaded worker processes, closed at the end;
* ``scheduler="tcp://HOST:8786"``: an existing cluster (``dask scheduler`` and ``dask worker``
  started by hand or by a job system); its workers need this package installed;
* ``workers=0``: in this process, without Dask (for debugging and profiling); also the
  default when only one chunk is left to run.

With an output directory every finished chunk is written to ``OUT/chunks/`` as it arrives (the
dense flight arrays stay in the worker, so memory is bounded by the chunk, not the campaign),
and a rerun of the same campaign into the same directory keeps the finished chunks and runs
only the missing ones (resume after an interruption). ``OUT/campaign.json`` names the
campaign the chunks belong to; a different campaign refuses to mix with them.

Designs (``--lhs FIELD=LO:HI``, ``--grid FIELD=V1,V2,...``) set any numeric SimParams field
(dotted for tables: ``motor.resistance_ohm``; ``inertia_kg_m2[0]`` for one component) per
vehicle, replacing that field's value from the random spread; a Latin hypercube has one
stratum per vehicle in each factor, a grid is the full factorial (its size is the campaign's
n).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DEFAULT_CHUNK = 32
"""Vehicles per task: small enough to balance two workers on a 256-vehicle campaign (8 tasks)
and to bound a worker's memory (the dense flight of a chunk), large enough that the batch
kernel's blocks fill (simulator.vkernel.W = 32 lanes) and the per-task and per-tick overheads
(design, construction, one compiled controller call per tick) spread over enough vehicles
(measured in docs/CONTROL.md, "The sweep's batched controllers")."""

FORMAT = 1
"""Version of the chunk files' layout (a change makes old chunks unusable, not wrong)."""


class CampaignError(ValueError):
    """A campaign that cannot run as asked (the message says why)."""


# --- designs over SimParams fields ------------------------------------------------------------


@dataclass(frozen=True)
class Factor:
    """One design dimension: a SimParams field and either a range (Latin hypercube) or levels
    (grid)."""

    field: str
    lo: float = math.nan
    hi: float = math.nan
    levels: tuple[float, ...] = ()

    @property
    def kind(self) -> str:
        return "grid" if self.levels else "lhs"


def parse_factor(text: str, kind: str) -> Factor:
    """``FIELD=LO:HI`` (kind "lhs") or ``FIELD=V1,V2,...`` (kind "grid"); CampaignError."""
    name, sep, rng = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise CampaignError(
            f"--{kind} {text!r}: expected FIELD=" + ("LO:HI" if kind == "lhs" else "V1,V2,...")
        )
    _check_field(name)
    try:
        if kind == "lhs":
            lo_s, sep2, hi_s = rng.partition(":")
            if not sep2:
                raise ValueError
            lo, hi = float(lo_s), float(hi_s)
        else:
            levels = tuple(float(v) for v in rng.split(","))
    except ValueError:
        raise CampaignError(f"--{kind} {text!r}: values must be numbers") from None
    if kind == "lhs":
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise CampaignError(f"--lhs {text!r}: needs finite LO < HI")
        return Factor(name, lo=lo, hi=hi)
    if not levels or not all(math.isfinite(v) for v in levels):
        raise CampaignError(f"--grid {text!r}: needs one or more finite values")
    return Factor(name, levels=levels)


def _split_index(name: str) -> tuple[str, int | None]:
    if name.endswith("]") and "[" in name:
        base, _, idx = name[:-1].partition("[")
        return base, int(idx)
    return name, None


def _check_field(name: str) -> None:
    """A numeric SimParams field (or one component of a 3-vector), else CampaignError."""
    from simulator import load_params

    base, idx = _split_index(name)
    p = load_params("realistic")
    d = p.to_dict()
    head, _, sub = base.partition(".")
    try:
        v = d[head][sub] if sub else d[head]
    except (KeyError, TypeError):
        raise CampaignError(f"{name}: not a SimParams field") from None
    if idx is not None:
        if not isinstance(v, list) or not 0 <= idx < len(v):
            raise CampaignError(f"{name}: {base} has no component {idx}")
        v = v[idx]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise CampaignError(f"{name}: not a numeric field")


def design_points(factors: Sequence[Factor], n: int, seed: int) -> list[dict[str, float]]:
    """Per vehicle, the design's values {field: value}. Grid factors: the full factorial (its
    size must be n); Latin-hypercube factors: n strata each, shuffled, one uniform point in
    each, from their own stream of ``seed`` (the random spread's draws are unchanged)."""
    grid = [f for f in factors if f.kind == "grid"]
    lhs = [f for f in factors if f.kind == "lhs"]
    if grid and lhs:
        raise CampaignError("a design is either --grid or --lhs factors, not both")
    if len({f.field for f in factors}) != len(factors):
        raise CampaignError("a field appears twice in the design")
    if grid:
        pts = list(itertools.product(*(f.levels for f in grid)))
        if len(pts) != n:
            raise CampaignError(f"the grid has {len(pts)} points but --n is {n}")
        return [{f.field: v for f, v in zip(grid, pt, strict=True)} for pt in pts]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x4C4853]))  # "LHS"
    cols = {}
    for f in lhs:
        u = (rng.permutation(n) + rng.random(n)) / n
        cols[f.field] = f.lo + u * (f.hi - f.lo)
    return [{k: float(cols[k][i]) for k in cols} for i in range(n)]


def apply_design(p, point: dict[str, float]):
    """``p`` (SimParams) with the design's fields set (validated by SimParams.replace)."""
    if not point:
        return p
    changes: dict = {}
    d = p.to_dict()
    for name, v in point.items():
        base, idx = _split_index(name)
        head, _, sub = base.partition(".")
        cur = d[head][sub] if sub else d[head]
        if idx is not None:
            vec = list(changes.get(base, cur))
            vec[idx] = v
            changes[base] = vec
        elif isinstance(cur, int):
            changes[base] = round(v)
        else:
            changes[base] = v
    return p.replace(**changes)


# --- the campaign -----------------------------------------------------------------------------


@dataclass
class Campaign:
    """Everything that determines a campaign's results (not where it runs)."""

    preset: str
    n: int
    seed: int
    ts_s: float
    duration_s: float
    controllers: tuple[str, ...]
    design_options: dict = field(default_factory=dict)
    torque_std_nm: float = 0.005
    factors: tuple[Factor, ...] = ()
    record_dt_s: float = 0.005

    def key(self) -> str:
        """A digest of the campaign (chunk files carry it: only the same campaign resumes)."""
        d = {
            "format": FORMAT,
            "preset": self.preset,
            "n": self.n,
            "seed": self.seed,
            "ts_s": self.ts_s,
            "duration_s": self.duration_s,
            "controllers": list(self.controllers),
            "design_options": self.design_options,
            "torque_std_nm": self.torque_std_nm,
            "factors": [[f.field, f.lo, f.hi, list(f.levels)] for f in self.factors],
            "record_dt_s": self.record_dt_s,
        }
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class Vehicles:
    """The drawn vehicles of a campaign (made once, on the client)."""

    base: object
    params: list
    euler0: np.ndarray
    torque: np.ndarray
    draws: dict
    design: list[dict[str, float]]


def draw_vehicles(c: Campaign) -> Vehicles:
    """research.sweep.draw for the seed, then the design's fields on top."""
    from research.sweep import Spread, draw

    spread = Spread(torque_std_nm=c.torque_std_nm)
    base, params, euler0, torque, draws = draw(c.preset, c.n, c.seed, spread)
    design = design_points(c.factors, c.n, c.seed) if c.factors else [{} for _ in range(c.n)]
    if c.factors:
        try:
            params = [apply_design(p, pt) for p, pt in zip(params, design, strict=True)]
        except ValueError as exc:
            raise CampaignError(f"design: {exc}") from None
    return Vehicles(base, params, euler0, torque, draws, design)


def run_chunk(c: Campaign, base, params, euler0, torque, start: int) -> dict[str, list[dict]]:
    """One task: the chunk's vehicles (global indices start, start + 1, ...) flown with every
    controller; returns {controller: per-vehicle records}. Runs on a worker."""
    from research.sweep import fly, vehicle_records

    out = {}
    for ctrl in c.controllers:
        flight = fly(
            ctrl,
            base,
            list(params),
            np.asarray(euler0),
            np.asarray(torque),
            c.ts_s,
            c.duration_s,
            c.record_dt_s,
            design_options=c.design_options,
        )
        recs = vehicle_records(flight)
        for r in recs:
            r["vehicle"] += start
        out[ctrl] = recs
    return out


def chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(a, min(a + size, n)) for a in range(0, n, size)]


class _Store:
    """Finished chunks on disk (OUT/chunks/), written atomically, keyed by the campaign."""

    def __init__(self, out: Path | None, key: str) -> None:
        self.out = out
        self.key = key
        if out is None:
            return
        self.dir = out / "chunks"
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = out / "campaign.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text()).get("key")
            except (OSError, ValueError):
                old = None
            if old != key and any(self.dir.glob("chunk-*.json")):
                raise CampaignError(
                    f"{out} holds chunks of another campaign (key {old}, this one {key}); "
                    "use another --out or delete its chunks/"
                )
        manifest.write_text(json.dumps({"key": key, "format": FORMAT}) + "\n")

    def _path(self, a: int, b: int) -> Path:
        return self.dir / f"chunk-{a:06d}-{b:06d}.json"

    def load(self, a: int, b: int) -> dict | None:
        if self.out is None:
            return None
        p = self._path(a, b)
        try:
            d = json.loads(p.read_text())
        except (OSError, ValueError):
            return None  # missing or cut short by an interruption: run it again
        return d["records"] if d.get("key") == self.key else None

    def save(self, a: int, b: int, records: dict) -> None:
        if self.out is None:
            return
        p = self._path(a, b)
        tmp = p.with_suffix(".tmp")
        tmp.write_text(json.dumps({"key": self.key, "start": a, "stop": b, "records": records}))
        os.replace(tmp, p)


class Progress:
    """A progress bar on stderr: chunks done, vehicles, elapsed and remaining time."""

    def __init__(self, total: int, vehicles: int, stream=sys.stderr) -> None:
        self.total = total
        self.vehicles = vehicles
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = time.perf_counter()
        self.done = 0
        self._shown = -1

    def advance(self, k: int = 1) -> None:
        self.done += k
        pct = int(100 * self.done / max(1, self.total))
        if not self.tty and pct < 100 and pct // 10 == self._shown // 10:
            return  # a pipe gets a line per 10 %
        self._shown = pct
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else 0.0
        bar = "#" * (pct // 5) + "." * (20 - pct // 5)
        msg = (
            f"[{bar}] {pct:3d}%  chunk {self.done}/{self.total} of {self.vehicles} vehicles  "
            f"{el:6.1f} s, ~{eta:.0f} s left"
        )
        self.stream.write(("\r" + msg) if self.tty else (msg + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None, log: Callable[[str], None]):
    """A distributed.Client: on ``scheduler`` if given, else an embedded LocalCluster of
    ``workers`` single-threaded processes (default: the machine's cores)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise CampaignError(f"dask.distributed is not installed ({exc})") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        log(f"trirotor-sweep: Dask scheduler {scheduler}, dashboard {client.dashboard_link}")
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",
        silence_logs=40,
    )
    client = Client(cluster)
    log(f"trirotor-sweep: {n} local Dask workers, dashboard {client.dashboard_link}")
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run(
    c: Campaign,
    vehicles: Vehicles,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    out: Path | None = None,
    progress: bool = True,
    log: Callable[[str], None] = lambda text: print(text, file=sys.stderr, flush=True),
) -> dict[str, list[dict]]:
    """Run the campaign; returns {controller: records of all vehicles, in vehicle order}."""
    if chunk_size < 1:
        raise CampaignError(f"chunk size must be >= 1, got {chunk_size}")
    if workers is not None and workers < 0:
        raise CampaignError(f"workers must be >= 0, got {workers}")
    store = _Store(out, c.key())
    parts = chunks(c.n, chunk_size)
    results: dict[tuple[int, int], dict] = {}
    for a, b in parts:
        got = store.load(a, b)
        if got is not None:
            results[(a, b)] = got
    todo = [ab for ab in parts if ab not in results]
    if len(todo) < len(parts):
        log(f"trirotor-sweep: resuming, {len(parts) - len(todo)} of {len(parts)} chunks kept")
    bar = Progress(len(parts), c.n) if progress else None
    if bar is not None and len(todo) < len(parts):
        bar.advance(len(parts) - len(todo))

    def args(a: int, b: int):
        v = vehicles
        return (c, v.base, v.params[a:b], v.euler0[a:b], v.torque[a:b], a)

    # one task has nothing to share between workers: run it here unless a cluster was asked for
    local = workers == 0 or (workers is None and len(todo) <= 1)
    if todo and local and not scheduler:
        for a, b in todo:
            results[(a, b)] = run_chunk(*args(a, b))
            store.save(a, b, results[(a, b)])
            if bar is not None:
                bar.advance()
    elif todo:
        from distributed import as_completed

        with dask_client(workers, scheduler, log) as client:
            futs = {}
            for a, b in todo:
                f = client.submit(
                    run_chunk, *args(a, b), key=f"chunk-{c.key()}-{a}-{b}", pure=False
                )
                futs[f] = (a, b)
            for f in as_completed(futs):
                a, b = futs[f]
                results[(a, b)] = f.result()
                store.save(a, b, results[(a, b)])
                if bar is not None:
                    bar.advance()
    if bar is not None:
        bar.close()
    merged: dict[str, list[dict]] = {ctrl: [] for ctrl in c.controllers}
    for ab in parts:
        for ctrl in c.controllers:
            merged[ctrl].extend(results[ab][ctrl])
    return merged


# --- the per-vehicle table --------------------------------------------------------------------

METRICS = ("d0", "settling_s", "overshoot_pct", "e_ss", "peak_abs", "pp_end_deg")


def table_rows(vehicles: Vehicles, records: dict[str, list[dict]]) -> Iterator[dict]:
    """One row per (controller, vehicle): its draws, design values and metrics."""
    from research.sweep import AXES

    design_fields = sorted({k for pt in vehicles.design for k in pt})
    for ctrl, recs in records.items():
        for r in recs:
            i = r["vehicle"]
            row: dict = {"controller": ctrl, "vehicle": i}
            for name, arr in vehicles.draws.items():
                a = np.asarray(arr)
                if a.ndim == 1:
                    row[name] = float(a[i])
                else:
                    for j, ax in enumerate(AXES):
                        row[f"{name}_{ax}"] = float(a[i, j])
            for j, ax in enumerate(AXES):
                row[f"euler0_{ax}_rad"] = float(vehicles.euler0[i, j])
                row[f"torque_{ax}_nm"] = float(vehicles.torque[i, j])
            for f in design_fields:
                row[f] = vehicles.design[i].get(f)
            row["crashed"] = r["crashed"]
            row["oscillating_at_end"] = r.get("oscillating_at_end")
            for ax in AXES:
                for m in METRICS:
                    row[f"{ax}_{m}"] = r[ax].get(m)
            yield row


def write_table(path: Path, vehicles: Vehicles, records: dict[str, list[dict]]) -> Path:
    """vehicles.csv: every vehicle of every controller (empty cell = no value)."""
    rows = table_rows(vehicles, records)
    first = next(rows, None)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        if first is not None:
            w = csv.DictWriter(fh, fieldnames=list(first))
            w.writeheader()
            w.writerow(first)
            for row in rows:
                w.writerow(row)
    os.replace(tmp, path)
    return path
