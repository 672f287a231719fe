"""trirotor-paper end to end: run the scenarios, read the JSON it writes, check the claims.

The paper's claim (F-Hybrid: 2 % settling <= 1.5 s, overshoot <= 1 %, e_ss <= 0.01 deg) is
checked axis by axis as measured; where it does not hold at the paper's Ts = 0.2 s, the
bounds below are the measured figures docs/CONTROL.md reports, so that a regression shows.
"""

from __future__ import annotations

import csv
import json

import pytest

from research import paper


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert (
        paper.main(
            [
                "--out",
                str(out),
                "--scenario",
                "paper",
                "--scenario",
                "realistic",
                "--scenario",
                "robust",
                "--no-figures",
            ]
        )
        == 0
    )
    data = json.loads((out / "metrics.json").read_text())
    recs = {(r["scenario"], r["controller"], r["signal"]): r for r in data["records"]}
    return out, data, recs


def test_json_has_one_record_per_scenario_controller_signal(results):
    _, data, recs = results
    assert len(data["records"]) == 3 * len(paper.CONTROLLERS) * 5 == len(recs)
    for r in data["records"]:
        for k in (
            "settling_s",
            "rise_s",
            "overshoot_pct",
            "e_ss",
            "iae",
            "itae",
            "ise",
            "u_max_L_nm",
            "u_int_sq",
            "saturated_pct",
            "unit",
        ):
            assert k in r
    assert data["claim"] == {"settling_s": 1.5, "overshoot_pct": 1.0, "e_ss": 0.01}


def test_margins_json_covers_every_scenario_controller_axis(results):
    """Issue 10: gain, phase and delay margins and Ms per scenario, controller and axis, for the
    nominal design and the controller at the end, against the design and the true plant."""
    out, _, _ = results
    recs = json.loads((out / "margins.json").read_text())
    keys = {
        (r["scenario"], r["controller"], r["axis"], r["controller_state"], r["plant"]) for r in recs
    }
    assert len(keys) == len(recs) == 3 * len(paper.CONTROLLERS) * 3 * 2 * 2
    for r in recs:
        for k in ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "ms", "spectral_radius"):
            assert k in r
        assert r["ms"] >= 1.0
    nominal = next(
        r for r in recs if r["scenario"] == "paper" and r["controller"] == "rst"
        and r["axis"] == "phi" and r["plant"] == "design"
    )  # fmt: skip
    assert nominal["phase_margin_deg"] == pytest.approx(34.7, abs=0.1)
    # the robust vehicle is not the design model: its true-plant margins differ
    rob = {
        r["plant"]: r for r in recs if r["scenario"] == "robust" and r["controller"] == "rst"
        and r["axis"] == "theta" and r["controller_state"] == "nominal"
    }  # fmt: skip
    assert rob["true"]["ms"] != pytest.approx(rob["design"]["ms"], rel=1e-3)


def test_windows_give_the_peak_error_per_window_refusals_and_end_margins(results):
    """Issue 10: is the robust run bounded, does its error shrink? windows.json gives the peak
    |angle| per 2.5 s window (the second window of the robust run is its disturbance peak),
    the refused updates and the end-of-run margins against the true plant."""
    out, _, recs = results
    wins = json.loads((out / "windows.json").read_text())
    assert {(w["scenario"], w["controller"]) for w in wins} == {
        (s, c) for s in ("paper", "realistic", "robust") for c in paper.CONTROLLERS
    }
    for w in wins:
        assert w["window_s"] == 2.5 and all(len(w["peak_deg"][ax]) == 2 for ax in paper.AXES)
        assert set(w["end_margins_true"]) == set(paper.AXES)
        if w["controller"] in ("fhybrid", "arst"):
            assert all(isinstance(w["refused"][ax], int) for ax in paper.AXES)
        else:
            assert all(w["refused"][ax] is None for ax in paper.AXES)
        if w["scenario"] == "robust":
            for ax in paper.AXES:
                peak = recs[("robust", w["controller"], ax)]["disturbance_peak"]
                assert w["peak_deg"][ax][1] == pytest.approx(peak, rel=1e-12)
        if w["scenario"] == "paper":  # from the initial state
            assert w["peak_deg"]["phi"][0] == pytest.approx(2.5, abs=0.05)
    assert "## robust" in (out / "windows.md").read_text()


def test_paper_scenario_roll_meets_the_claim(results):
    r = results[2][("paper", "fhybrid", "phi")]
    assert r["settling_s"] <= 1.5 and r["overshoot_pct"] <= 1.0 and r["e_ss"] <= 0.01
    assert r["meets_claim"] is True


def test_paper_scenario_pitch_and_yaw_as_reported(results):
    recs = results[2]
    th, ps = recs[("paper", "fhybrid", "theta")], recs[("paper", "fhybrid", "psi")]
    # pitch settles within the claim with zero steady-state error; its overshoot (yaw-pitch
    # coupling through the tail at Ts = 0.2 s, plus the MIT layer) is about 1.2 %: the one
    # miss of the paper's claim
    assert th["settling_s"] <= 1.5 and th["e_ss"] <= 0.01 and th["overshoot_pct"] < 2.5
    # yaw meets the claim since the adaptation keeps T(1) = S(1) and bounds S(1) (it settled
    # in 1.9 s while S(1) was free to drift)
    assert ps["settling_s"] <= 1.5 and ps["overshoot_pct"] <= 1.0 and ps["e_ss"] <= 0.01
    assert ps["meets_claim"] is True
    # and F-Hybrid settles no later than the adaptive RST on any attitude axis (with the ARST's
    # RLS prior from the uncertainty set, issue 10, the two tie on roll: 0.965 s each)
    for ax in ("phi", "theta", "psi"):
        assert (
            recs[("paper", "fhybrid", ax)]["settling_s"]
            <= recs[("paper", "arst", ax)]["settling_s"]
        ), ax
    for r in (recs[("paper", "fhybrid", a)] for a in ("phi", "theta", "psi")):
        claim = r["settling_s"] <= 1.5 and r["overshoot_pct"] <= 1.0 and r["e_ss"] <= 0.01
        assert r["meets_claim"] is claim
    # altitude is held: no initial deviation, millimetres of excursion
    assert recs[("paper", "fhybrid", "h")]["peak_abs"] < 0.02


def test_paper_scenario_rst_alone_meets_the_claim_on_every_axis():
    """The pole-placement RST without adaptation meets the paper's claim at Ts = 0.2 s."""
    import dataclasses

    sc = dataclasses.replace(paper.SCENARIOS["paper"](), design_overrides={"adapt_gain": 1e-9})
    recs = {r["signal"]: r for r in paper.run_metrics(paper.simulate(sc, "fhybrid"))}
    for ax in ("phi", "theta", "psi"):
        assert recs[ax]["meets_claim"] is True, (ax, recs[ax])


def test_realistic_100hz_meets_the_claim_and_beats_arst(results):
    recs = results[2]
    for ax in ("phi", "theta", "psi"):
        fh, ar = recs[("realistic", "fhybrid", ax)], recs[("realistic", "arst", ax)]
        assert fh["meets_claim"] is True, ax
        # with the fair ARST prior (issue 10) the two are within a record step or two of each
        # other: a tie on roll (1.0 s), ARST 10 ms faster on pitch (1.255 vs 1.265 s)
        assert fh["settling_s"] <= ar["settling_s"] + 0.05, ax


def test_robust_fhybrid_stays_bounded_where_arst_saturates(results):
    # Before issue 10 the adaptive RST (RLS prior P0 = 100 I) saturated the allocation three
    # quarters of the time here, with disturbance peaks 4.6x / 30x / 8.7x F-Hybrid's. With the
    # prior from the uncertainty set (the fair baseline) it no longer saturates and rejects the
    # disturbance as well as F-Hybrid; F-Hybrid keeps a lower pitch ITAE and settles pitch,
    # which the adaptive RST does not. Measured: trirotor-paper --out DIR --scenario robust.
    recs = results[2]
    for ax in ("phi", "theta", "psi"):
        fh, ar = recs[("robust", "fhybrid", ax)], recs[("robust", "arst", ax)]
        assert fh["peak_abs"] < 5.0 and fh["disturbance_peak"] < 2.0
        assert ar["peak_abs"] < 5.0 and ar["disturbance_peak"] < 2.0
        assert fh["saturated_pct"] < 1.0 and ar["saturated_pct"] < 1.0
        assert fh["itae"] <= ar["itae"] * 1.01, ax
    fh, ar = recs[("robust", "fhybrid", "theta")], recs[("robust", "arst", "theta")]
    assert fh["itae"] < 0.9 * ar["itae"]
    assert fh["settling_s"] is not None and ar["settling_s"] is None
    for ax in ("phi", "psi"):
        assert recs[("robust", "fhybrid", ax)]["settling_s"] is not None, ax


def test_markdown_and_csv_written(results):
    out = results[0]
    md = (out / "metrics.md").read_text()
    assert "## paper" in md and "| F-Hybrid | phi [deg] |" in md
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 3 * len(paper.CONTROLLERS) * 5
    series = list(csv.DictReader(open(out / "paper" / "fhybrid.csv")))
    assert abs(float(series[0]["phi_deg"]) - 2.5) < 1e-9
    assert float(series[-1]["t_s"]) == pytest.approx(5.0)


def test_figures_are_png(tmp_path):
    paper.reproduce(tmp_path, ["tracking"], figures=True, stream=open("/dev/null", "w"))
    names = sorted(p.name for p in (tmp_path / "tracking").glob("*.png"))
    assert names == [
        "fig09_commands.png",
        "fig10_height.png",
        "fig11_euler.png",
        "fig12_rates.png",
        "fig13_velocity.png",
        "fig_bode.png",
        "fig_internals.png",
        "fig_nyquist.png",
        "fig_polezero.png",
    ]
    for n in names:
        assert (tmp_path / "tracking" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_metric_definitions():
    import numpy as np

    t = np.linspace(0, 5, 1001)
    y = 2.0 * np.exp(-3 * t) * np.cos(2 * t)
    m = paper.signal_metrics(t, y, 0.0, 0.0)
    assert m["d0"] == 2.0
    outside = t[np.abs(y) > 0.04]
    assert m["settling_s"] == pytest.approx(outside[-1] + 0.005, abs=1e-9)
    assert m["overshoot_pct"] == pytest.approx(-y.min() / 2.0 * 100, rel=1e-9)
    assert m["iae"] == pytest.approx(np.sum(np.abs(y[1:]) * 0.005), rel=1e-9)
    never = paper.signal_metrics(t, np.ones_like(t), 0.0, 0.0)
    assert never["settling_s"] is None and never["overshoot_pct"] == 0.0


def test_bad_output_dir_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert (
        paper.main(["--out", str(blocker / "sub"), "--scenario", "tracking", "--no-figures"]) == 1
    )
    assert "cannot write" in capsys.readouterr().err


def test_linear_checks_reproduce_the_spec_figures():
    """CONTROL_SPEC §5's single-axis numbers (computed independently of this code)."""
    rows = {(r["ts_s"], r["case"]): r for r in paper.linear_checks()}
    exact = rows[(0.2, "ZOH model, exact plant")]
    assert exact["settling_s"] == pytest.approx(1.06, abs=0.015)
    assert exact["overshoot_pct"] < 0.01
    assert rows[(0.01, "ZOH model, exact plant")]["settling_s"] == pytest.approx(1.07, abs=0.015)
    low = rows[(0.2, "ZOH model, plant gain -30 % (RST alone)")]
    assert low["settling_s"] == pytest.approx(2.07, abs=0.05)
    assert low["overshoot_pct"] == pytest.approx(9.0, abs=0.5)
    low100 = rows[(0.01, "ZOH model, plant gain -30 % (RST alone)")]
    assert low100["settling_s"] == pytest.approx(1.44, abs=0.02)
    assert low100["overshoot_pct"] == pytest.approx(3.1, abs=0.2)
    # the paper's deg B = 1 model only works on a plant that really has a sample of delay
    assert rows[(0.2, "paper_literal design on the real plant")]["settling_s"] is None
