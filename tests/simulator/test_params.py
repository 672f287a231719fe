"""Presets, TOML files and overrides; every kind of bad input is refused naming the key."""

from __future__ import annotations

import math

import pytest

from simulator import ParamsError, SimParams, load_params


def test_presets_carry_their_documented_values():
    p = load_params("paper")
    assert p.inertia_kg_m2 == (0.3105, 0.2112, 0.2215)
    assert p.arm_length_m == 0.305 and p.mass_kg == 0.785
    r = load_params("realistic")
    assert isinstance(r, SimParams) and r.name == "realistic"
    # the realistic inertia is a physically possible one for its mass and span
    assert max(r.inertia_kg_m2) <= r.mass_kg * r.arm_length_m**2
    # Table 5's is not: Iz exceeds m l^2, the bound with all mass at the rotor hubs
    assert p.inertia_kg_m2[2] > p.mass_kg * p.arm_length_m**2
    for q in (p, r):
        assert 0.02 < q.motor_time_constant_s < 0.05
        assert q.servo_limit_rad == pytest.approx(math.radians(60.0))


def test_toml_round_trip_and_layering(tmp_path):
    p = load_params("realistic", overrides={"mass_kg": 1.1, "motor.resistance_ohm": 0.12})
    f = tmp_path / "p.toml"
    f.write_text(p.to_toml())
    assert load_params("realistic", path=f) == p
    g = tmp_path / "small.toml"
    g.write_text('preset = "paper"\nmass_kg = 0.9\n[battery]\ncells = 4\n')
    q = load_params(None, path=g, overrides={"battery": {"capacity_ah": 3.0}})
    assert q.name == "paper" and q.mass_kg == 0.9
    assert q.inertia_kg_m2 == (0.3105, 0.2112, 0.2215)
    assert q.battery.cells == 4 and q.battery.capacity_ah == 3.0
    assert p.replace(mass_kg=1.0).mass_kg == 1.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("mass_kg = -1.0", "mass_kg: must be > 0"),
        ("mass_kg = nan", "mass_kg: must be finite"),
        ("mass_kg = inf", "mass_kg: must be finite"),
        ('mass_kg = "heavy"', "mass_kg: expected a number"),
        ("mass_kg = true", "mass_kg: expected a number"),
        ("masss_kg = 1.0", "masss_kg: unknown key"),
        ("motor_time_constant_s = 0.02", "derived"),
        ("inertia_kg_m2 = [0.01, 0.01]", "inertia_kg_m2: expected a list of 3"),
        ("inertia_kg_m2 = [0.01, 0.01, 0.05]", "triangle inequality"),
        ("inertia_kg_m2 = [0.01, -0.01, 0.01]", "Iy must be > 0"),
        ("gyroscopic = 1", "gyroscopic: expected true/false"),
        ('integrator = "euler"', "integrator: must be one of"),
        ("[motor]\nresistance_ohm = 0.0", "motor.resistance_ohm: must be > 0"),
        ("[motor]\nwinding = 3", "motor.winding: unknown key"),
        ("[battery]\ncells = 2.5", "battery.cells: expected an integer"),
        ("[battery]\ninitial_soc = 1.5", "battery.initial_soc: must be <= 1"),
        ("[sensors]\ngyro_noise_rad_s = -0.1", "sensors.gyro_noise_rad_s: must be >= 0"),
        ("[gearbox]\nratio = 2", "gearbox: unknown key"),
        ("motor = 3", "motor: expected a table"),
        ("physics_dt_s = 0.1", "physics_dt_s: must be <= 0.005"),
        ("max_rotor_speed_rad_s = 5000.0", "exceeds what the motor reaches"),
        ("mass_kg = 5.0", "cannot lift"),
        ("physics_dt_s = 0.005\n[motor]\nrotor_inertia_kg_m2 = 1e-6", "rotor-speed lag"),
        ('preset = "realistic"', "file says"),
        ("this is not toml", "not valid TOML"),
    ],
)
def test_bad_files_are_refused_with_the_key_named(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    with pytest.raises(ParamsError, match=match):
        load_params("paper", path=f)


def test_unreadable_files_are_refused(tmp_path):
    binary = tmp_path / "params.toml"
    binary.write_bytes(b"\xff\xfe\x00mass")
    with pytest.raises(ParamsError, match="not UTF-8"):
        load_params(path=binary)
    with pytest.raises(ParamsError, match="cannot read"):
        load_params(path=tmp_path)


def test_missing_file_unknown_preset_and_bad_overrides():
    with pytest.raises(ParamsError, match="not found"):
        load_params("paper", path="/nonexistent/params.toml")
    with pytest.raises(ParamsError, match="unknown preset"):
        load_params("quadrotor")
    with pytest.raises(ParamsError, match=r"motor\.nope: unknown key"):
        load_params(overrides={"motor.nope": 1.0})
    with pytest.raises(ParamsError, match="unknown table"):
        load_params(overrides={"engine.r": 1.0})
    with pytest.raises(ParamsError, match="kf: must be > 0"):
        load_params(overrides={"kf": 0.0})


def test_params_are_immutable():
    p = load_params()
    with pytest.raises(AttributeError):
        p.mass_kg = 2.0  # type: ignore[misc]
