"""The demo command prints a real open-loop run."""

from __future__ import annotations

import io

import pytest

from simulator import demo


def _rows(text: str) -> list[list[str]]:
    return [ln.split() for ln in text.splitlines() if ln and not ln.startswith(("#", "   t_s"))]


def test_hover_demo_holds_altitude():
    out = io.StringIO()
    assert demo.run("realistic", "hover", 1.0, None, out=out) == 0
    rows = _rows(out.getvalue())
    assert len(rows) == 5  # t = 0, 0.25, ... 1.0
    assert all(float(r[1]) == pytest.approx(10.0, abs=1e-3) for r in rows)
    assert "alpha 3.07 deg" in out.getvalue()


def test_motor_loss_demo_rolls_left_and_falls():
    out = io.StringIO()
    demo.run("paper", "motor-loss", 2.0, None, out=out)
    last = _rows(out.getvalue())[-1]
    assert float(last[5]) < -5.0  # roll [deg]
    assert float(last[1]) < 10.0  # altitude [m]


def test_demo_cli_refuses_bad_arguments(capsys, tmp_path):
    with pytest.raises(SystemExit):
        demo.main(["--duration", "-1"])
    bad = tmp_path / "bad.toml"
    bad.write_text("mass_kg = -1\n")
    assert demo.main(["--params", str(bad)]) == 2
    assert "mass_kg" in capsys.readouterr().err
