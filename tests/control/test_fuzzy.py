"""The Mamdani supervisor: tables as printed, nominal point, cached surface vs skfuzzy."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import fuzzy

# Independent encoding of Tables 2-4: output level index per (error row, rate column), with the
# paper's "S" read as SP and "LP" as BP. R levels: 0 ZR, 1 SP, 2 MP, 3 BP; S, T: 0 ZR, 1 SP, 2 BP.
R_LEVELS = [
    [0, 1, 2, 2, 1],
    [1, 1, 1, 2, 2],
    [1, 2, 2, 2, 2],
    [1, 1, 2, 1, 1],
    [0, 1, 2, 3, 1],
]
S_LEVELS = [
    [0, 0, 1, 2, 2],
    [0, 1, 1, 1, 2],
    [0, 1, 1, 1, 2],
    [0, 1, 1, 1, 2],
    [0, 0, 1, 1, 2],
]
T_LEVELS = [
    [1, 1, 0, 0, 0],
    [2, 1, 1, 1, 2],
    [2, 1, 1, 1, 2],
    [2, 1, 1, 1, 1],
    [2, 2, 2, 1, 1],
]


def test_rule_tables_match_independent_encoding():
    for table, levels, labels in (
        (fuzzy.TABLE_R, R_LEVELS, ("ZR", "SP", "MP", "BP")),
        (fuzzy.TABLE_S, S_LEVELS, ("ZR", "SP", "BP")),
        (fuzzy.TABLE_T, T_LEVELS, ("ZR", "SP", "BP")),
    ):
        assert [[labels.index(x) for x in row] for row in table] == levels


def test_skfuzzy_system_has_25_rules_wired_as_tables():
    system = fuzzy.build_system()
    rules = list(system.rules)
    assert len(rules) == 25
    # rule (i, j) fires alone at the centre of cell (i, j): its outputs are the level centres
    centres_e = np.linspace(-10, 10, 5)
    centres_d = np.linspace(-5, 5, 5)
    E, D = np.meshgrid(centres_e, centres_d, indexing="ij")
    out = fuzzy.compute_direct(E, D)
    for i in range(5):
        for j in range(5):
            want_r = R_LEVELS[i][j] / 3
            want_s = S_LEVELS[i][j] / 2
            want_t = T_LEVELS[i][j] / 2
            # centroid of a lone triangle = its peak, except the shoulders at 0 and 1
            for got, want, w in (
                (out[i, j, 0], want_r, 1 / 3),
                (out[i, j, 1], want_s, 0.5),
                (out[i, j, 2], want_t, 0.5),
            ):
                if want == 0:
                    want = w / 3
                elif want == 1:
                    want = 1 - w / 3
                assert got == pytest.approx(want, abs=2e-3), (i, j)


def test_nominal_point_is_papers_values():
    g = fuzzy.compute_direct(0.0, 0.0)
    np.testing.assert_allclose(g, [0.667, 0.5, 0.5], atol=5e-4)
    s = fuzzy.load_surface()
    np.testing.assert_allclose(s.lookup(0.0, 0.0), [0.667, 0.5, 0.5], atol=5e-4)


def test_lookup_within_0p012_of_skfuzzy_at_200_random_points():
    rng = np.random.default_rng(20260)
    e = rng.uniform(-10, 10, 200)
    d = rng.uniform(-5, 5, 200)
    direct = fuzzy.compute_direct(e, d)
    s = fuzzy.load_surface()
    lut = np.array([s.lookup(a, b) for a, b in zip(e, d, strict=True)])
    err = np.abs(lut - direct).max()
    assert err <= 0.012
    # and the outputs stay in the ranges CONTROL_SPEC §2 lists
    assert 0.11 <= lut[:, 0].min() and lut[:, 0].max() <= 0.89
    assert 0.16 <= lut[:, 1:].min() and lut[:, 1:].max() <= 0.84


def test_lookup_clips_out_of_range_inputs():
    s = fuzzy.load_surface()
    assert s.lookup(50.0, -80.0) == pytest.approx(s.lookup(10.0, -5.0))
    assert s.lookup(-1e9, 1e9) == pytest.approx(s.lookup(-10.0, 5.0))


def test_cache_written_atomically_and_reused(tmp_path, monkeypatch):
    grid = (21, 11)
    s1 = fuzzy.load_surface(grid, directory=tmp_path)
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == [f"fuzzy-surface-{s1.key}.npz"]  # no temp file left behind
    calls = []
    monkeypatch.setattr(fuzzy, "build_surface", lambda g: calls.append(g))
    fuzzy._MEMO.clear()
    s2 = fuzzy.load_surface(grid, directory=tmp_path)
    assert calls == [] and np.array_equal(s1.gains, s2.gains)


@pytest.mark.parametrize("damage", ["garbage", "truncate", "nan", "wrong_key"])
def test_corrupt_or_stale_cache_is_rebuilt(tmp_path, damage):
    grid = (21, 11)
    good = fuzzy.load_surface(grid, directory=tmp_path)
    path = tmp_path / f"fuzzy-surface-{good.key}.npz"
    if damage == "garbage":
        path.write_bytes(b"not an npz at all")
    elif damage == "truncate":
        path.write_bytes(path.read_bytes()[:100])
    else:
        gains = good.gains.copy()
        key = good.key
        if damage == "nan":
            gains[1, 3, 3] = np.nan
        else:
            key = "0" * 32
        with open(path, "wb") as f:
            np.savez(
                f,
                key=np.array(key),
                gains=gains,
                axes=np.array([good.e0, good.e_step, good.d0, good.d_step]),
            )
    fuzzy._MEMO.clear()
    again = fuzzy.load_surface(grid, directory=tmp_path)
    assert np.array_equal(again.gains, good.gains)
    assert fuzzy._load(path, good.key, grid) is not None  # the rebuilt file is valid again


def test_key_depends_on_tables_and_grid(monkeypatch):
    k = fuzzy.surface_key()
    assert fuzzy.surface_key((81, 41)) != k
    t = [list(r) for r in fuzzy.TABLE_S]
    t[0][0] = "SP"
    monkeypatch.setattr(fuzzy, "TABLE_S", tuple(tuple(r) for r in t))
    assert fuzzy.surface_key() != k


def test_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv("TRIROTOR_CACHE_DIR", str(tmp_path))
    assert fuzzy.cache_dir() == tmp_path
    monkeypatch.delenv("TRIROTOR_CACHE_DIR")
    assert fuzzy.cache_dir().name == "trirotor-sitl"


def test_bad_grid_refused():
    with pytest.raises(ValueError):
        fuzzy.build_surface((1, 5))


def test_cli_build_verifies_the_default_cache(capsys):
    # the default cache is the one CI pre-builds; --build on a valid cache only verifies it
    assert fuzzy.main(["--build"]) == 0
    assert "0.667, 0.500, 0.500" in capsys.readouterr().out
    assert fuzzy.main([]) == 2


def test_unwritable_cache_dir_still_gives_a_surface(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    fuzzy._MEMO.clear()
    with pytest.warns(RuntimeWarning, match="not written"):
        s = fuzzy.load_surface((21, 11), directory=blocker / "sub")
    assert s.gains.shape == (3, 21, 11)
