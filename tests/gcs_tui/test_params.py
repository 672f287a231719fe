"""Parameter validation and parameter files."""

import pytest

from gcs_tui.params import (
    ParamFileError,
    ParamValueError,
    float32,
    load_params,
    parse_params,
    same_value,
    save_params,
    validate_value,
)
from gcs_tui.store import ParamEntry

REAL = ParamEntry("MPC_THR_HOVER", 0.5, 9, 0)
INT8 = ParamEntry("SYS_FLAG", 1.0, 2, 1)


def test_valid_values_pass():
    assert validate_value(" 0.55 ", REAL) == 0.55
    assert validate_value("1e-3", REAL) == 0.001
    assert validate_value("-12", INT8) == -12.0


@pytest.mark.parametrize(
    "text, entry, words",
    [
        ("", REAL, "enter a number"),
        ("fast", REAL, "not a number"),
        ("nan", REAL, "NaN and infinity"),
        ("-inf", REAL, "NaN and infinity"),
        ("1e39", REAL, "32-bit float"),
        ("1.5", INT8, "integer parameter"),
        ("300", INT8, "-128..127"),
    ],
)
def test_invalid_values_are_refused_before_sending(text, entry, words):
    with pytest.raises(ParamValueError, match=words):
        validate_value(text, entry)


def test_values_compare_as_the_32_bit_floats_they_travel_as():
    assert same_value(0.1, float32(0.1))
    assert not same_value(0.1, 0.1001)


def test_save_and_load_round_trip(tmp_path):
    params = {
        "B_PARAM": ParamEntry("B_PARAM", 2.5, 9, 1),
        "A_PARAM": ParamEntry("A_PARAM", -1.0, 9, 0),
    }
    path = save_params(tmp_path / "v.params", params, 1, 1)
    text = path.read_text()
    assert text.splitlines()[3] == "1\t1\tA_PARAM\t-1\t9"
    loaded = load_params(path)
    assert [(p.name, p.value) for p in loaded] == [("A_PARAM", -1.0), ("B_PARAM", 2.5)]
    assert not (tmp_path / "v.params.tmp").exists()


def test_mavproxy_style_files_are_read():
    got = parse_params("# comment\nMPC_THR_HOVER 0.45\nMIS_TAKEOFF_ALT,3\n")
    assert [(p.name, p.value, p.line) for p in got] == [
        ("MPC_THR_HOVER", 0.45, 2),
        ("MIS_TAKEOFF_ALT", 3.0, 3),
    ]


@pytest.mark.parametrize(
    "text, words",
    [
        ("A 1 2\n", "line 1: expected"),
        ("A nan\n", "line 1: A: NaN"),
        ("A 1\nA 2\n", "line 2: A appears twice"),
        ("# only comments\n", "no parameters"),
        ("NAME_LONGER_THAN_16 1\n", "not a parameter name"),
    ],
)
def test_bad_parameter_files_name_the_line(text, words):
    with pytest.raises(ParamFileError, match=words):
        parse_params(text, "f.params")


def test_file_errors(tmp_path):
    with pytest.raises(ParamFileError, match="no such file"):
        load_params(tmp_path / "nope.params")
    with pytest.raises(ParamFileError, match="download them"):
        save_params(tmp_path / "x.params", {}, 1, 1)
    with pytest.raises(ParamFileError, match="cannot write"):
        save_params(tmp_path / "no-dir" / "x.params", {"A": REAL}, 1, 1)
