"""docs/MAVLINK.md is the user's reference: it must name every parameter and every flag."""

from pathlib import Path

from autopilot.cli import build_parser
from autopilot.navigation.params import register_params
from autopilot.parameters import ParamStore

DOC = Path(__file__).resolve().parents[2] / "docs" / "MAVLINK.md"


def test_every_parameter_is_documented_with_its_range():
    text = DOC.read_text()
    store = ParamStore()
    register_params(store)  # the navigator's parameters, as the runtime registers them
    for d in store.defs:
        row = f"| `{d.name}` | {d.default:g} | {d.min:g} .. {d.max:g} |"
        assert row in text, f"{d.name} missing or stale in docs/MAVLINK.md"


def test_every_flag_is_documented():
    text = DOC.read_text()
    for action in build_parser()._actions:
        for flag in action.option_strings:
            if flag.startswith("--") and flag != "--help":
                assert f"`{flag}" in text, flag
