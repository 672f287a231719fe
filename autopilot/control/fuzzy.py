"""Mamdani fuzzy supervisor of the F-Hybrid controller (paper Tables 2-4, CONTROL_SPEC §2).

The supervisor maps the attitude error ``e`` [deg] and its rate ``de/dt`` [deg/s] to three gains
``G_R, G_S, G_T`` in [0, 1] that scale the MIT adaptation rates of the R, S and T coefficients.

The system is *defined* with scikit-fuzzy exactly as the paper's tables (interpretation A of
CONTROL_SPEC §2). ``compute()`` costs 13-27 ms a call, so the hot path never calls it: the
control surface is evaluated once on a grid (array inputs, caching off), stored on disk under a
key that hashes everything the surface depends on, and read back with a hand-written bilinear
lookup (:func:`lookup_gains`, numba).

Run ``python -m autopilot.control.fuzzy --build`` to pre-build the cache (CI does it once).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trirotor_jit import cache_root, cached_njit

LEVELS_IN = ("BN", "SN", "ZR", "SP", "BP")
"""Input labels, rows (error) and columns (de/dt) of Tables 2-4, in the paper's order."""

# Tables 2-4 verbatim (rows = error BN..BP, columns = de/dt BN..BP), including the paper's
# typos "S" and "LP" in Table 2, which LABEL_MAP resolves.
TABLE_R_RAW = (
    ("ZR", "SP", "MP", "MP", "SP"),
    ("SP", "SP", "SP", "MP", "MP"),
    ("SP", "MP", "MP", "MP", "MP"),
    ("SP", "SP", "MP", "SP", "SP"),
    ("ZR", "SP", "MP", "LP", "S"),
)
TABLE_S_RAW = (
    ("ZR", "ZR", "SP", "BP", "BP"),
    ("ZR", "SP", "SP", "SP", "BP"),
    ("ZR", "SP", "SP", "SP", "BP"),
    ("ZR", "SP", "SP", "SP", "BP"),
    ("ZR", "ZR", "SP", "SP", "BP"),
)
TABLE_T_RAW = (
    ("SP", "SP", "ZR", "ZR", "ZR"),
    ("BP", "SP", "SP", "SP", "BP"),
    ("BP", "SP", "SP", "SP", "BP"),
    ("BP", "SP", "SP", "SP", "SP"),
    ("BP", "BP", "BP", "SP", "SP"),
)
LABEL_MAP = {"S": "SP", "LP": "BP"}
"""CONTROL_SPEC §2: "S" is read as SP and "LP" (large positive) as BP."""

E_RANGE_DEG = (-10.0, 10.0)
DE_RANGE_DEG_S = (-5.0, 5.0)
UNIVERSE_POINTS = 201
DEFAULT_GRID = (161, 81)
"""Surface grid (error x rate). Every membership breakpoint lies on a node; max |LUT - skfuzzy|
is about 0.011 (CONTROL_SPEC §4)."""


def _resolve(table: tuple[tuple[str, ...], ...]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(LABEL_MAP.get(x, x) for x in row) for row in table)


TABLE_R = _resolve(TABLE_R_RAW)
TABLE_S = _resolve(TABLE_S_RAW)
TABLE_T = _resolve(TABLE_T_RAW)


def input_memberships(lo: float, hi: float) -> dict[str, tuple[float, float, float]]:
    """Five uniform triangles (BN..BP) on [lo, hi]; the outer two are shoulders at the ends."""
    c = np.linspace(lo, hi, 5)
    w = c[1] - c[0]
    out = {}
    for k, name in enumerate(LEVELS_IN):
        out[name] = (float(max(lo, c[k] - w)), float(c[k]), float(min(hi, c[k] + w)))
    return out


def output_memberships(labels: tuple[str, ...]) -> dict[str, tuple[float, float, float]]:
    """Uniform triangles on [0, 1], one per label, centred at k/(n-1) (interpretation A)."""
    n = len(labels)
    w = 1.0 / (n - 1)
    return {
        name: (max(0.0, k * w - w), k * w, min(1.0, k * w + w)) for k, name in enumerate(labels)
    }


OUT_LABELS = {"R": ("ZR", "SP", "MP", "BP"), "S": ("ZR", "SP", "BP"), "T": ("ZR", "SP", "BP")}


def build_system():
    """The Mamdani system in scikit-fuzzy: 25 rules ``e[a] & de[b] -> (R[x], S[y], T[z])``.

    AND = min, implication = min, aggregation = max, centroid defuzzification (the skfuzzy
    defaults). Returns ``skfuzzy.control.ControlSystem``.
    """
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    e = ctrl.Antecedent(np.linspace(*E_RANGE_DEG, UNIVERSE_POINTS), "e")
    de = ctrl.Antecedent(np.linspace(*DE_RANGE_DEG_S, UNIVERSE_POINTS), "de")
    for var, (lo, hi) in ((e, E_RANGE_DEG), (de, DE_RANGE_DEG_S)):
        for name, abc in input_memberships(lo, hi).items():
            var[name] = fuzz.trimf(var.universe, list(abc))
    outs = {}
    for key, labels in OUT_LABELS.items():
        var = ctrl.Consequent(
            np.linspace(0.0, 1.0, UNIVERSE_POINTS), key, defuzzify_method="centroid"
        )
        for name, abc in output_memberships(labels).items():
            var[name] = fuzz.trimf(var.universe, list(abc))
        outs[key] = var
    rules = []
    for i, a in enumerate(LEVELS_IN):
        for j, b in enumerate(LEVELS_IN):
            rules.append(
                ctrl.Rule(
                    e[a] & de[b],
                    (outs["R"][TABLE_R[i][j]], outs["S"][TABLE_S[i][j]], outs["T"][TABLE_T[i][j]]),
                )
            )
    return ctrl.ControlSystem(rules)


def compute_direct(e_deg: np.ndarray | float, de_deg_s: np.ndarray | float) -> np.ndarray:
    """Evaluate the supervisor with skfuzzy itself (slow; for building and checking).

    Inputs are clipped to the universes. Returns an array ``(..., 3)`` of (G_R, G_S, G_T).
    """
    from skfuzzy import control as ctrl

    e_arr = np.clip(np.asarray(e_deg, dtype=float), *E_RANGE_DEG)
    d_arr = np.clip(np.asarray(de_deg_s, dtype=float), *DE_RANGE_DEG_S)
    e_arr, d_arr = np.broadcast_arrays(e_arr, d_arr)
    shape = e_arr.shape
    sim = ctrl.ControlSystemSimulation(build_system(), cache=False)
    # skfuzzy's array path wants at least 1-D inputs.
    sim.input["e"] = np.atleast_1d(e_arr.ravel()).copy()
    sim.input["de"] = np.atleast_1d(d_arr.ravel()).copy()
    with warnings.catch_warnings():
        # skfuzzy 0.5.0 passes a third positional argument to np.maximum (deprecated in numpy 2)
        warnings.simplefilter("ignore", DeprecationWarning)
        sim.compute()
    out = np.stack([np.asarray(sim.output[k], dtype=float).ravel() for k in "RST"], axis=-1)
    return out.reshape(*shape, 3)


@dataclass(frozen=True)
class FuzzySurface:
    """Control surface of the supervisor on a regular grid.

    ``gains[k, i, j]`` is output k (0 = G_R, 1 = G_S, 2 = G_T) at error ``e0 + i*de_step``
    [deg] and rate ``d0 + j*d_step`` [deg/s].
    """

    gains: np.ndarray
    e0: float
    e_step: float
    d0: float
    d_step: float
    key: str

    def lookup(self, e_deg: float, de_deg_s: float) -> tuple[float, float, float]:
        """(G_R, G_S, G_T) at one point, by bilinear interpolation (inputs clipped)."""
        out = np.empty(3)
        lookup_gains(self.gains, self.e0, self.e_step, self.d0, self.d_step, e_deg, de_deg_s, out)
        return float(out[0]), float(out[1]), float(out[2])


@cached_njit
def lookup_gains(gains, e0, e_step, d0, d_step, e_deg, de_deg_s, out):  # pragma: no cover
    """Bilinear lookup of the three gains into ``out[0:3]``; inputs clipped to the grid."""
    ne = gains.shape[1]
    nd = gains.shape[2]
    x = (e_deg - e0) / e_step
    y = (de_deg_s - d0) / d_step
    # NaN fails both comparisons below, so it is mapped to the grid centre instead of
    # propagating (callers reject NaN before this; this is a last line of defence).
    if not (x >= 0.0):
        x = 0.0 if x < 0.0 else 0.5 * (ne - 1)
    if not (y >= 0.0):
        y = 0.0 if y < 0.0 else 0.5 * (nd - 1)
    if x > ne - 1:
        x = ne - 1.0
    if y > nd - 1:
        y = nd - 1.0
    i = int(x)
    j = int(y)
    if i > ne - 2:
        i = ne - 2
    if j > nd - 2:
        j = nd - 2
    fx = x - i
    fy = y - j
    w00 = (1.0 - fx) * (1.0 - fy)
    w10 = fx * (1.0 - fy)
    w01 = (1.0 - fx) * fy
    w11 = fx * fy
    for k in range(3):
        out[k] = (
            w00 * gains[k, i, j]
            + w10 * gains[k, i + 1, j]
            + w01 * gains[k, i, j + 1]
            + w11 * gains[k, i + 1, j + 1]
        )


def surface_key(grid: tuple[int, int] = DEFAULT_GRID) -> str:
    """Hash of everything the surface depends on: tables, memberships, grid, skfuzzy version."""
    import skfuzzy

    spec = {
        "tables": [TABLE_R, TABLE_S, TABLE_T],
        "in_e": input_memberships(*E_RANGE_DEG),
        "in_de": input_memberships(*DE_RANGE_DEG_S),
        "out": {k: output_memberships(v) for k, v in OUT_LABELS.items()},
        "universe_points": UNIVERSE_POINTS,
        "ranges": [E_RANGE_DEG, DE_RANGE_DEG_S],
        "grid": list(grid),
        "skfuzzy": skfuzzy.__version__,
        "method": "mamdani-min-min-max-centroid",
        "format": 1,
    }
    blob = json.dumps(spec, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:32]


def cache_dir() -> Path:
    """``$TRIROTOR_CACHE_DIR`` if set, else ``~/.cache/trirotor-sitl`` (beside the kernels)."""
    return cache_root()


def _grid_axes(grid: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    ne, nd = grid
    if ne < 2 or nd < 2:
        raise ValueError(f"fuzzy surface grid must be at least 2x2, got {grid}")
    return np.linspace(*E_RANGE_DEG, ne), np.linspace(*DE_RANGE_DEG_S, nd)


def build_surface(grid: tuple[int, int] = DEFAULT_GRID) -> FuzzySurface:
    """Evaluate the skfuzzy system on the grid (one array call, caching off)."""
    eg, dg = _grid_axes(grid)
    E, D = np.meshgrid(eg, dg, indexing="ij")
    vals = compute_direct(E, D)  # (ne, nd, 3)
    gains = np.ascontiguousarray(np.moveaxis(vals, -1, 0))
    return FuzzySurface(
        gains=gains,
        e0=float(eg[0]),
        e_step=float(eg[1] - eg[0]),
        d0=float(dg[0]),
        d_step=float(dg[1] - dg[0]),
        key=surface_key(grid),
    )


def _cache_path(key: str, directory: Path) -> Path:
    return directory / f"fuzzy-surface-{key}.npz"


def _load(path: Path, key: str, grid: tuple[int, int]) -> FuzzySurface | None:
    """The cached surface, or None if missing, unreadable, stale or implausible."""
    try:
        with np.load(path, allow_pickle=False) as z:
            stored_key = str(z["key"])
            gains = np.array(z["gains"], dtype=float)
            axes = np.array(z["axes"], dtype=float)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None
    if stored_key != key or gains.shape != (3, *grid) or axes.shape != (4,):
        return None
    if not np.all(np.isfinite(gains)) or gains.min() < 0.0 or gains.max() > 1.0:
        return None
    eg, dg = _grid_axes(grid)
    expect = np.array([eg[0], eg[1] - eg[0], dg[0], dg[1] - dg[0]])
    if not np.allclose(axes, expect, rtol=0, atol=1e-12):
        return None
    return FuzzySurface(np.ascontiguousarray(gains), *map(float, axes), key=key)


def _save(surface: FuzzySurface, path: Path) -> None:
    """Write atomically: a temp file in the same directory, then os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".fuzzy-", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(
                f,
                key=np.array(surface.key),
                gains=surface.gains,
                axes=np.array([surface.e0, surface.e_step, surface.d0, surface.d_step]),
            )
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_MEMO: dict[tuple[str, str], FuzzySurface] = {}


def load_surface(
    grid: tuple[int, int] = DEFAULT_GRID, directory: Path | None = None, rebuild: bool = False
) -> FuzzySurface:
    """The control surface from the disk cache; built (and cached) if missing, stale or corrupt.

    A cache directory that cannot be written is not fatal: the surface is then built in memory.
    """
    key = surface_key(grid)
    directory = cache_dir() if directory is None else Path(directory)
    memo_key = (key, str(directory))
    if not rebuild and memo_key in _MEMO:
        return _MEMO[memo_key]
    path = _cache_path(key, directory)
    surface = None if rebuild else _load(path, key, grid)
    if surface is None:
        surface = build_surface(grid)
        try:
            _save(surface, path)
        except OSError as exc:
            warnings.warn(
                f"fuzzy surface cache not written ({exc}); using the surface from memory",
                RuntimeWarning,
                stacklevel=2,
            )
    _MEMO[memo_key] = surface
    return surface


def main(argv: list[str] | None = None) -> int:
    """``python -m autopilot.control.fuzzy --build``: pre-build the cached control surface."""
    ap = argparse.ArgumentParser(prog="python -m autopilot.control.fuzzy", description=__doc__)
    ap.add_argument("--build", action="store_true", help="build (or verify) the cached surface")
    ap.add_argument("--force", action="store_true", help="rebuild even if a valid cache exists")
    ap.add_argument("--dir", type=Path, default=None, help="cache directory (default: see docs)")
    args = ap.parse_args(argv)
    if not args.build:
        ap.print_help()
        return 2
    directory = cache_dir() if args.dir is None else args.dir
    s = load_surface(directory=directory, rebuild=args.force)
    print(f"fuzzy surface {s.key} ({s.gains.shape[1]}x{s.gains.shape[2]}) in {directory}")
    g = s.lookup(0.0, 0.0)
    print(f"G_R, G_S, G_T at e = de = 0: {g[0]:.3f}, {g[1]:.3f}, {g[2]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
