"""QGroundControl .plan and WPL files: items in MISSION_ITEM_INT form, clear refusals."""

import json
import math
from pathlib import Path

import pytest

from gcs_tui.missions import (
    MissionFileError,
    load_mission_file,
    parse_plan,
    parse_wpl,
    write_wpl,
)

DATA = Path(__file__).parent / "data"


def test_plan_file_gives_int_coordinates_relative_altitudes_and_commands():
    items = load_mission_file(DATA / "square.plan")
    assert [it.command for it in items] == [22, 16, 16, 20]
    assert [it.seq for it in items] == [0, 1, 2, 3]
    tk, _, wp2, rtl = items
    assert (tk.x, tk.y, tk.z, tk.frame) == (473977420, 85455940, 10.0, 6)
    assert wp2.param1 == 2.0 and wp2.z == 12.0 and wp2.lon_deg == pytest.approx(8.545727)
    assert math.isnan(tk.param4)  # QGC's null yaw means "not given": NaN on the wire
    assert rtl.frame == 2 and (rtl.x, rtl.y) == (0, 0)


def test_wpl_file_drops_the_home_row_for_px4_style_numbering():
    items = load_mission_file(DATA / "hop.waypoints")
    assert [(it.seq, it.command) for it in items] == [(0, 22), (1, 16), (2, 21)]
    assert items[1].x == 473978320 and items[1].frame == 6


def test_wpl_round_trip():
    items = load_mission_file(DATA / "square.plan")
    again = parse_wpl(write_wpl(items))
    assert [(i.command, i.frame, i.x, i.y, i.z) for i in again] == [
        (i.command, i.frame, i.x, i.y, i.z) for i in items
    ]


def _plan(items) -> str:
    return json.dumps({"fileType": "Plan", "mission": {"items": items}})


GOOD = {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 47.0, 8.0, 10]}


@pytest.mark.parametrize(
    "text, words",
    [
        ("{not json", "not valid JSON"),
        (json.dumps({"fileType": "Mission"}), "not a QGroundControl plan"),
        (json.dumps({"fileType": "Plan"}), "has no"),
        (_plan([{"type": "ComplexItem", "complexItemType": "survey"}]), "item 1: complex item"),
        (_plan([GOOD, {**GOOD, "params": [0, 0, 0]}]), "item 2: 'params' must be a list of 7"),
        (_plan([{**GOOD, "params": [0, 0, 0, 0, 95.0, 8.0, 10]}]), "out of range"),
        (_plan([{**GOOD, "command": "16"}]), "command must be an integer"),
        (_plan([{**GOOD, "params": [0, 0, 0, "x", 47, 8, 10]}]), "param 4 must be a number"),
        (
            _plan([{"type": "SimpleItem", "frame": 3, "params": GOOD["params"]}]),
            "missing 'command'",
        ),
    ],
)
def test_malformed_plans_are_refused_with_the_reason(text, words):
    with pytest.raises(MissionFileError, match=words):
        parse_plan(text, "m.plan")


@pytest.mark.parametrize(
    "text, words",
    [
        ("hello", "first line must be"),
        ("QGC WPL 100\n", "version 100"),
        ("QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\n", "line 2: expected 12 columns"),
        (
            "QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\tfoo\t8\t10\t1\n",
            "line 2: a column is not a number",
        ),
    ],
)
def test_malformed_wpl_is_refused_with_the_line(text, words):
    with pytest.raises(MissionFileError, match=words):
        parse_wpl(text, "m.waypoints")


def test_file_problems_name_the_file(tmp_path):
    with pytest.raises(MissionFileError, match="no such file"):
        load_mission_file(tmp_path / "missing.plan")
    with pytest.raises(MissionFileError, match="is a directory"):
        load_mission_file(tmp_path)
    (tmp_path / "x.txt").write_text("just words")
    with pytest.raises(MissionFileError, match=r"neither a QGC \.plan"):
        load_mission_file(tmp_path / "x.txt")
    (tmp_path / "empty.plan").write_text(_plan([]))
    with pytest.raises(MissionFileError, match="no items"):
        load_mission_file(tmp_path / "empty.plan")
    (tmp_path / "bin.plan").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(MissionFileError, match="cannot read"):
        load_mission_file(tmp_path / "bin.plan")
