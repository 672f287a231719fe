"""trirotor-sweep: a small campaign is reproducible from its seed and reports honestly."""

from __future__ import annotations

import json

import numpy as np
import pytest

from research import sweep


def test_same_seed_same_campaign(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert sweep.main(["--n", "4", "--seed", "3", "--duration", "2", "--out", str(a)]) == 0
    assert sweep.main(["--n", "4", "--seed", "3", "--duration", "2", "--out", str(b)]) == 0
    ja = json.loads((a / "sweep.json").read_text())
    jb = json.loads((b / "sweep.json").read_text())
    assert ja.pop("command").endswith(str(a)) and jb.pop("command").endswith(str(b))
    assert ja == jb
    assert ja["summary"]["fhybrid"]["n"] == 4
    assert "| F-Hybrid |" in (a / "sweep.md").read_text()


def test_draws_are_physical_and_seeded():
    _, params, e0, tq, draws = sweep.draw("paper", 40, 1, sweep.Spread())
    for p in params:
        i = np.array(p.inertia_kg_m2)
        assert 2 * i.max() <= i.sum()
    assert np.all(np.abs(np.degrees(e0)) <= 5.0) and np.all(np.abs(np.degrees(e0)) >= 2.0)
    _, _, e0b, tqb, _ = sweep.draw("paper", 40, 1, sweep.Spread())
    assert np.array_equal(e0, e0b) and np.array_equal(tq, tqb)
    _, _, e0c, _, _ = sweep.draw("paper", 40, 2, sweep.Spread())
    assert not np.array_equal(e0, e0c)
    assert draws["mass_factor"].min() >= 0.8 and draws["mass_factor"].max() <= 1.2


def test_nominal_vehicle_settles():
    base, _, _, _, _ = sweep.draw("paper", 1, 0, sweep.Spread())
    flight = sweep.fly(
        "fhybrid", base, [base], np.radians([[2.5, -2.0, 4.7]]), np.zeros((1, 3)), 0.2, 5.0, 0.005
    )
    summ, per = sweep.summarise(flight)
    assert summ["crashed"] == 0 and summ["settled_all_axes"] == 1
    # the batch physics is the single-vehicle kernel: same roll response as trirotor-paper's
    from research import paper

    single = {
        r["signal"]: r
        for r in paper.run_metrics(paper.simulate(paper.SCENARIOS["paper"](), "fhybrid"))
    }
    assert per[0]["phi"]["settling_s"] == pytest.approx(single["phi"]["settling_s"], abs=0.006)


@pytest.mark.parametrize("argv", [["--n", "0"], ["--duration", "-1"], ["--ts", "nan"]])
def test_bad_arguments_refused(argv):
    with pytest.raises(SystemExit) as exc:
        sweep.main(argv)
    assert exc.value.code == 2


@pytest.mark.parametrize("controller", ["fhybrid", "pid"])
def test_run_vehicle_is_the_batch_vehicle(controller):
    """The pure per-vehicle function gives the batch campaign's record for that vehicle."""
    base, params, e0, tq, _ = sweep.draw("paper", 3, 5, sweep.Spread())
    flight = sweep.fly(controller, base, params, e0, tq, 0.2, 2.0, 0.005)
    _, per = sweep.summarise(flight)
    one = sweep.run_vehicle(
        params[2], e0[2], tq[2], controller, base=base, ts_s=0.2, duration_s=2.0
    )
    assert one == {**per[2], "vehicle": 0}


def test_every_controller_reported_with_oscillation_and_figure(tmp_path):
    out = tmp_path / "s"
    argv = ["--n", "2", "--seed", "1", "--duration", "1.5", "--integral", "--out", str(out)]
    assert sweep.main(argv) == 0
    js = json.loads((out / "sweep.json").read_text())
    assert set(js["summary"]) == {"fhybrid", "arst", "rst", "pid"}
    assert js["design_options"] == {"integral": True}
    for s in js["summary"].values():
        assert 0 <= s["oscillating_at_end"] <= 2
        assert s["phi"]["e_ss_max_deg"] >= s["phi"]["e_ss_median_deg"]
    assert (out / "settling.png").stat().st_size > 10_000
    md = (out / "sweep.md").read_text()
    assert "| cascaded PID |" in md and "| fixed RST |" in md and "oscillating at end" in md


def test_bad_design_option_refused():
    with pytest.raises(SystemExit) as exc:
        sweep.main(["--design", "no_such_field=1"])
    assert exc.value.code == 2
