"""Internals grouping/labels and the command line."""

import math
import subprocess
import sys

import pytest

from gcs_tui.__main__ import main
from gcs_tui.internals import plot_groups, summary_rows


def test_fhybrid_debug_vectors_get_titles_labels_and_channel_order():
    names = [
        f"{k}.{ch}.{a}"
        for k in ("G", "E", "S", "RT")
        for ch in ("h", "phi", "the", "psi")
        for a in "xyz"
    ]
    groups = plot_groups(names)
    assert [g.title for g in groups[:4]] == [
        "roll: fuzzy gains",
        "roll: errors [rad]",
        "roll: RST S",
        "roll: RST R, T",
    ]
    assert groups[0].members == (("G.phi.x", "G_R"), ("G.phi.y", "G_S"), ("G.phi.z", "G_T"))
    assert groups[-1].title == "altitude: RST R, T"
    assert len(groups) == 16
    assert [g.adaptive for g in groups[:4]] == [False, False, True, True]  # S, RT: show drift


def test_unknown_names_fall_back_to_prefix_groups_after_known_ones():
    groups = plot_groups(["ESC_t1", "ESC_t2", "G.phi.x", "G.phi.y", "G.phi.z", "loadavg"])
    assert [g.title for g in groups] == ["roll: fuzzy gains", "ESC", "loadavg"]
    assert groups[1].members == (("ESC_t1", "t1"), ("ESC_t2", "t2"))


def test_dashboard_summary_has_gains_and_tracking_error_per_channel():
    latest = {
        "G.phi.x": 0.667,
        "G.phi.y": 0.5,
        "G.phi.z": 0.5,
        "E.phi.x": 0.01,
        "E.phi.y": 0.2,
        "E.phi.z": 0.0,
        "S.phi.x": 4.3,
        "S.phi.y": -7.4,
        "S.phi.z": 3.1,
        "ESC_t1": 41.0,
    }
    rows = summary_rows(latest)
    assert rows[0][0] == "roll" and rows[0][1][:3] == [("G_R", 0.667), ("G_S", 0.5), ("G_T", 0.5)]
    assert rows[0][1][3] == ("e_track", pytest.approx(math.degrees(0.2)))  # shown in degrees
    assert rows[1] == ("ESC", [("t1", 41.0)])


def test_bad_command_line_input_exits_with_a_message(capsys):
    assert main(["tcp:1.2.3.4:5"]) == 2
    assert "unknown connection string 'tcp:1.2.3.4:5'" in capsys.readouterr().err
    assert main(["--link-timeout", "0", "udpin:127.0.0.1:14999"]) == 2
    assert "--link-timeout" in capsys.readouterr().err


def test_python_dash_m_is_the_same_program():
    out = subprocess.run(
        [sys.executable, "-m", "gcs_tui", "--help"], capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0 and "udpin:HOST:PORT" in out.stdout and "trirotor-gcs" in out.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "gcs_tui", "udpin:127.0.0.1:99999"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert bad.returncode == 2 and "outside 1-65535" in bad.stderr
