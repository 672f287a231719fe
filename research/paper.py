"""trirotor-paper: reproduce the paper's Section 4 with F-Hybrid beside the adaptive RST.

Each scenario runs both controllers on the full nonlinear simulator (simulator.Simulation) and
writes, under ``--out DIR``:

* ``<scenario>/fig09_commands.png`` ... ``fig13_velocity.png``: the paper's Figs 9-13
  (control commands; height and vertical speed; Euler angles; body rates; translational
  velocities), F-Hybrid and adaptive RST on the same axes; ``fig_internals.png``: F-Hybrid's
  adaptive parameters and fuzzy gains over time, and the ARST's estimates.
* ``<scenario>/<controller>.csv``: the time series (dense, every ``RECORD_DT_S``).
* ``metrics.json``, ``metrics.csv``, ``metrics.md``: one record per (scenario, controller,
  signal); see :func:`signal_metrics` for the definitions.

The controller samples the plant every ``ts_s`` (0.2 s in the paper scenario); metrics are
computed on the dense plant output. The controllers are designed from the *nominal* preset;
scenario ``overrides`` change only the simulated vehicle.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint

RECORD_DT_S = 0.005
"""Dense recording step [s] (a multiple of every preset's physics step)."""
CONTROLLERS = ("fhybrid", "arst", "rst", "pid")
"""Every controller, all designed on the same nominal model and poles (docs/CONTROL.md)."""
LABELS = {"fhybrid": "F-Hybrid", "arst": "adaptive RST", "rst": "fixed RST", "pid": "cascaded PID"}
INTEGRAL_CAPABLE = ("fhybrid", "rst", "arst")
"""Controllers whose design takes ``integral=True`` (the fixed part q - 1 in R; the adaptive
RST re-solves the Diophantine with the same fixed part); the PID has its own integrator."""
SIGNALS = ("phi", "theta", "psi", "h", "U")
UNITS = {"phi": "deg", "theta": "deg", "psi": "deg", "h": "m", "U": "m/s"}
REFERENCE_PHYSICS = {"integrator": "rk4", "physics_dt_s": 1e-4}
"""CONTROL_SPEC §5: the Ts = 0.2 s paper scenarios integrate the plant with RK4 at 1e-4 s (the
simulator's reference mode); the others use the emulator's own 1 ms step."""
CLAIM = {"settling_s": 1.5, "overshoot_pct": 1.0, "e_ss": 0.01}
"""The paper's claim for F-Hybrid attitude (Section 4): 2 % settling <= 1.5 s, no overshoot
(we allow 1 %), zero steady-state error (we allow 0.01 deg)."""


@dataclass(frozen=True)
class Scenario:
    """One reproduction run. Angles in degrees here (the user edge), radians inside."""

    name: str
    description: str
    preset: str = "paper"
    ts_s: float = 0.2
    duration_s: float = 5.0
    euler0_deg: tuple[float, float, float] = (2.5, -2.0, 4.7)
    velocity_body0_m_s: tuple[float, float, float] = (1.0, 0.0, 0.0)
    altitude0_m: float = 10.0
    overrides: dict = field(default_factory=dict)
    """Changes to the simulated vehicle only (the design keeps the nominal preset)."""
    design_preset_overrides: dict = field(default_factory=dict)
    """Changes that are not model errors (e.g. the physics step), applied to both."""
    disturbance: tuple[float, tuple[float, float, float]] | None = None
    """(time [s], body torque [N m]) switched on as a step."""
    roll_step: tuple[float, float] | None = None
    """(time [s], roll target [deg]) from that time on."""
    design_overrides: dict = field(default_factory=dict)
    """ControlDesign fields to change (ablations), e.g. {"fuzzy": "off"}."""
    flight_options: dict = field(default_factory=dict)
    """FlightControl keyword options (ablations), e.g. {"decouple": False}."""
    measurement: str = "truth"
    """"truth": the exact state (an ideal estimator); "estimator": the sensors through
    autopilot.estimator (see ``sensor_noise``)."""
    sensor_noise: bool = True
    """With measurement = "estimator": noisy, biased sensors (True) or exact ones."""
    seed: int = 0


def _robust_overrides() -> dict:
    from simulator import load_params

    p = load_params("paper")
    ix, iy, iz = p.inertia_kg_m2
    return {
        "inertia_kg_m2": [ix * 1.3, iy * 0.7, iz * 1.3],
        "mass_kg": p.mass_kg * 1.2,
        # doubling the rotor inertia doubles the rotor-speed lag: tau_m 0.027 -> 0.054 s
        "motor.rotor_inertia_kg_m2": p.motor.rotor_inertia_kg_m2 * 2.0,
    }


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "paper": lambda: Scenario(
        "paper",
        "Section 4: Ts 0.2 s, 5 s, phi 2.5, theta -2, psi 4.7 deg, U = 1 m/s, Table 5",
    ),
    "realistic": lambda: Scenario(
        "realistic",
        "realistic preset (0.9 kg, real inertia), 100 Hz control, same initial state",
        preset="realistic",
        ts_s=0.01,
    ),
    "realistic400": lambda: Scenario(
        "realistic400",
        "realistic scenario at the 400 Hz control option (physics at 0.5 ms)",
        preset="realistic",
        ts_s=0.0025,
        overrides={"physics_dt_s": 0.0005},
        design_preset_overrides={"physics_dt_s": 0.0005},
    ),
    "paper_sensors": lambda: Scenario(
        "paper_sensors",
        "paper scenario through noise-free sensors and the runtime's estimator "
        "(autopilot/estimator.py) instead of the exact state",
        measurement="estimator",
        sensor_noise=False,
    ),
    "sensors": lambda: Scenario(
        "sensors",
        "realistic scenario seen through noisy, biased sensors and the runtime's estimator "
        "(autopilot/estimator.py), as the emulator flies",
        preset="realistic",
        ts_s=0.01,
        measurement="estimator",
    ),
    "robust": lambda: Scenario(
        "robust",
        "paper scenario with Ix +30 %, Iy -30 %, Iz +30 %, tau_m x2, mass +20 %, "
        "0.02 N m step torque on every axis at 2.5 s",
        overrides=_robust_overrides(),
        disturbance=(2.5, (0.02, 0.02, 0.02)),
    ),
    "robust30": lambda: Scenario(
        "robust30",
        "the robust scenario run for 30 s: does the adapted loop stay bounded, the error shrink?",
        duration_s=30.0,
        overrides=_robust_overrides(),
        disturbance=(2.5, (0.02, 0.02, 0.02)),
    ),
    "tracking": lambda: Scenario(
        "tracking",
        "paper vehicle at Ts 0.2 s, level start, 5 deg roll step at 1 s (exercises T)",
        euler0_deg=(0.0, 0.0, 0.0),
        velocity_body0_m_s=(0.0, 0.0, 0.0),
        roll_step=(1.0, 5.0),
    ),
}


DEFAULT_SCENARIOS = tuple(n for n in SCENARIOS if n != "robust30")
"""What ``trirotor-paper`` runs without ``--scenario`` (robust30 is six times the robust run)."""


@dataclass
class Run:
    """Time series of one (scenario, controller) run; angles in degrees, rates in deg/s."""

    scenario: Scenario
    controller: str
    t: np.ndarray
    data: dict[str, np.ndarray]
    control_t: np.ndarray
    control: dict[str, np.ndarray]
    internals_t: np.ndarray
    internals: dict[str, np.ndarray]
    saturated_pct: float
    wall_s: float
    design: ControlDesign | None = None
    plant: object | None = None
    """The simulated vehicle's SimParams (for the true linearised plant of the margins)."""


def _rotation(q) -> np.ndarray:
    """Rotation matrix body -> NED of a scalar-first unit quaternion."""
    w, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def simulate(sc: Scenario, controller: str, progress: Callable[[float], None] | None = None) -> Run:
    """Run one scenario with one controller on the nonlinear simulator."""
    from autopilot.estimator import Estimator
    from simulator import Simulation, load_params

    t_wall = time.perf_counter()
    nominal = load_params(sc.preset, overrides=sc.design_preset_overrides or None)
    plant_overrides = dict(sc.overrides)
    if sc.preset == "paper":
        plant_overrides = {**REFERENCE_PHYSICS, **plant_overrides}
    plant = load_params(sc.preset, overrides=plant_overrides) if plant_overrides else nominal
    design = ControlDesign.from_sim_params(nominal, ts_s=sc.ts_s, **sc.design_overrides)
    fc = FlightControl(
        design, Geometry.from_sim_params(nominal), controller=controller, **sc.flight_options
    )
    use_est = sc.measurement == "estimator"
    sim = Simulation(plant, seed=sc.seed, noise=use_est and sc.sensor_noise)
    e0 = tuple(math.radians(v) for v in sc.euler0_deg)
    sim.reset(
        position_ned_m=(0.0, 0.0, -sc.altitude0_m),
        velocity_body_m_s=sc.velocity_body0_m_s,
        euler_rad=e0,
        on_ground=False,
        motors_at_hover=True,
    )
    est = None
    if use_est:
        mag = plant.sensors.mag_field_ned_gauss
        est = Estimator(gravity_m_s2=plant.gravity_m_s2, declination_rad=math.atan2(mag[1], mag[0]))

    def measure() -> Measurement:
        if est is None:
            tr = sim.truth()
            return Measurement(
                tr.euler_rad, tr.omega_body_rad_s, tr.altitude_m, -tr.velocity_ned_m_s[2]
            )
        e = est.estimate(sim.sensors().gyro_rad_s)
        return Measurement(
            e.euler_rad, e.omega_body_rad_s, -e.position_ned_m[2], -e.velocity_ned_m_s[2]
        )

    if est is not None:
        # The scenarios start in flight (tilted, at hover thrust, moving), where the ground
        # alignment would take the thrust axis for "down" (roll -3.6 instead of 2.5 deg on the
        # paper state). A vehicle flying at t = 0 has had its estimator running before: start
        # it converged, at the true attitude, position, velocity and acceleration, with the
        # gyro bias its integrator would have learnt (the sensor model's; 0 without noise).
        # What it cannot know stays unknown: the accelerometer and baro biases, the noise.
        tr = sim.truth()
        r_nb = _rotation(tr.quaternion_wxyz)
        acc = r_nb @ tr.specific_force_body_m_s2 + np.array([0.0, 0.0, plant.gravity_m_s2])
        bias = plant.sensors.gyro_bias_rad_s if sc.sensor_noise else (0.0, 0.0, 0.0)
        est.initialise(tr.quaternion_wxyz, tr.position_ned_m, tr.velocity_ned_m_s, acc, bias)

    n_ctrl = round(sc.duration_s / sc.ts_s)
    rec_dt = min(RECORD_DT_S, sc.ts_s)
    n_sub = round(sc.ts_s / rec_dt)
    if abs(n_sub * rec_dt - sc.ts_s) > 1e-12:
        raise ValueError(f"ts_s = {sc.ts_s} must be a multiple of {RECORD_DT_S} s or below it")
    sp0 = Setpoint((0.0, 0.0, 0.0), altitude_m=sc.altitude0_m)
    fc.reset(measure(), sp=sp0)
    cols = (
        "phi",
        "theta",
        "psi",
        "p",
        "q",
        "r",
        "h",
        "climb",
        "U",
        "V",
        "W",
        "w1",
        "w2",
        "w3",
        "alpha",
        "ground",
    )
    rows: list[list[float]] = []
    ctl_t, ctl_rows, int_rows = [], [], []
    disturbed = False

    def record() -> None:
        tr = sim.truth()
        e = np.degrees(tr.euler_rad)
        om = np.degrees(tr.omega_body_rad_s)
        v = tr.velocity_body_m_s
        w = tr.rotor_speed_rad_s
        rows.append(
            [
                tr.time_s,
                *e,
                *om,
                tr.altitude_m,
                -tr.velocity_ned_m_s[2],
                *v,
                *w,
                math.degrees(tr.alpha_rad),
                1.0 if tr.on_ground else 0.0,
            ]
        )

    record()
    for k in range(n_ctrl):
        t_k = k * sc.ts_s
        roll_sp = 0.0
        if sc.roll_step is not None and t_k >= sc.roll_step[0] - 1e-9:
            roll_sp = math.radians(sc.roll_step[1])
        sp = Setpoint((roll_sp, 0.0, 0.0), altitude_m=sc.altitude0_m)
        act = fc.step(measure(), sp)
        ctl_t.append(t_k)
        ctl_rows.append([act.thrust_n, *act.torque_nm, act.alpha_rad, float(act.saturated)])
        int_rows.append(fc.internals())
        for _ in range(n_sub):
            if (
                sc.disturbance is not None
                and not disturbed
                and sim.time_s >= sc.disturbance[0] - 1e-9
            ):
                sim.set_disturbance_torque(sc.disturbance[1])
                disturbed = True
            sim.step(act.w_ref_rad_s, act.alpha_rad, rec_dt)
            if est is not None:
                est.update(sim.sensors(), rec_dt)
            record()
        if progress is not None:
            progress((k + 1) / n_ctrl)
    arr = np.array(rows)
    data = {c: arr[:, i + 1] for i, c in enumerate(cols)}
    carr = np.array(ctl_rows)
    control = {c: carr[:, i] for i, c in enumerate(("Col", "Lat", "Lon", "Ped", "alpha", "sat"))}
    keys = list(int_rows[0].keys())
    internals = {kk: np.array([r[kk] for r in int_rows]) for kk in keys}
    return Run(
        sc,
        controller,
        arr[:, 0],
        data,
        np.array(ctl_t),
        control,
        np.array(ctl_t),
        internals,
        100.0 * float(np.mean(carr[:, 5])),
        time.perf_counter() - t_wall,
        design,
        plant,
    )


def signal_metrics(
    t: np.ndarray, y: np.ndarray, target: float, t0: float, t_end: float | None = None
) -> dict[str, float | None]:
    """Step-response metrics of ``y`` settling to ``target`` after ``t0`` (CONTROL_SPEC §5).

    With ``d = y - target`` and ``d0 = d(t0)``: settling = last time |d| > 2 % |d0| (minus t0;
    None if still outside at the end of the window), rise = first time |d| <= 10 % |d0|,
    overshoot = max(0, -sign(d0) d) / |d0| in %, e_ss = mean |d| over the last 0.5 s of the
    window, IAE / ITAE / ISE over the window. ``t_end`` closes the window (e.g. before a
    disturbance). With d0 = 0 only the error integrals, e_ss and the peak are given.
    """
    if t_end is None:
        t_end = float(t[-1])
    m = (t >= t0 - 1e-9) & (t <= t_end + 1e-9)
    tt, d = t[m], y[m] - target
    d0 = float(d[0])
    dt = np.diff(tt, prepend=tt[0])
    ad = np.abs(d)
    out: dict[str, float | None] = {
        "d0": d0,
        "peak_abs": float(ad.max()),
        "e_ss": float(ad[tt >= tt[-1] - 0.5].mean()),
        "iae": float(np.sum(ad * dt)),
        "itae": float(np.sum((tt - t0) * ad * dt)),
        "ise": float(np.sum(d * d * dt)),
        "settling_s": None,
        "rise_s": None,
        "overshoot_pct": None,
    }
    if abs(d0) > 1e-12:
        outside = np.nonzero(ad > 0.02 * abs(d0))[0]
        if len(outside) == 0:
            out["settling_s"] = 0.0
        elif outside[-1] < len(tt) - 1:
            out["settling_s"] = float(tt[outside[-1] + 1] - t0)
        inside = np.nonzero(ad <= 0.1 * abs(d0))[0]
        if len(inside):
            out["rise_s"] = float(tt[inside[0]] - t0)
        out["overshoot_pct"] = float(max(0.0, float(np.max(-np.sign(d0) * d))) / abs(d0) * 100)
    return out


def _crash_time(run: Run) -> float | None:
    """First time the airborne start ends on the ground [s], or None."""
    hit = np.nonzero(run.data["ground"] > 0.5)[0]
    return float(run.t[hit[0]]) if len(hit) else None


def run_metrics(run: Run) -> list[dict]:
    """One record per signal of ``run`` (metrics plus control effort of the run)."""
    sc = run.scenario
    t = run.t
    t_end = sc.disturbance[0] if sc.disturbance is not None else None
    recs = []
    effort = {
        "u_max_L_nm": float(np.max(np.abs(run.control["Lat"]))),
        "u_max_M_nm": float(np.max(np.abs(run.control["Lon"]))),
        "u_max_N_nm": float(np.max(np.abs(run.control["Ped"]))),
        "u_int_sq": float(
            np.sum(run.control["Lat"] ** 2 + run.control["Lon"] ** 2 + run.control["Ped"] ** 2)
            * sc.ts_s
        ),
        "saturated_pct": run.saturated_pct,
        "alpha_peak_deg": float(np.max(np.abs(run.data["alpha"]))),
        "w_peak_rad_s": float(max(np.max(run.data[w]) for w in ("w1", "w2", "w3"))),
        "crashed_at_s": _crash_time(run),
    }
    for s in SIGNALS:
        y = run.data[s] if s != "U" else run.data["U"]
        t0 = 0.0
        target = 0.0
        if s == "h":
            target = sc.altitude0_m
        if s == "phi" and sc.roll_step is not None:
            t0, target = sc.roll_step[0], sc.roll_step[1]
        m = signal_metrics(t, y, target, t0, t_end)
        rec = {
            "scenario": sc.name,
            "controller": run.controller,
            "signal": s,
            "unit": UNITS[s],
            **m,
            **effort,
        }
        if sc.disturbance is not None:
            after = t >= sc.disturbance[0]
            rec["disturbance_peak"] = float(np.max(np.abs(y[after] - target)))
            rec["e_ss_end"] = float(np.mean(np.abs(y[t >= t[-1] - 0.5] - target)))
        if s in ("phi", "theta", "psi") and m["d0"] != 0.0:
            rec["meets_claim"] = bool(
                m["settling_s"] is not None
                and m["settling_s"] <= CLAIM["settling_s"]
                and m["overshoot_pct"] is not None
                and m["overshoot_pct"] <= CLAIM["overshoot_pct"]
                and m["e_ss"] <= CLAIM["e_ss"]
            )
        recs.append(rec)
    return recs


# ------------------------------------------------------------------------------------ output


def write_csv(run: Run, path: Path) -> None:
    """Dense time series plus the held control commands of that instant."""
    idx = np.minimum(
        np.searchsorted(run.control_t, run.t - 1e-9, side="right") - 1, len(run.control_t) - 1
    )
    idx = np.maximum(idx, 0)
    cols = list(run.data)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["t_s", *[f"{c}_{_unit(c)}" for c in cols], "Col_n", "Lat_nm", "Lon_nm", "Ped_nm"]
        )
        for i in range(len(run.t)):
            j = idx[i]
            w.writerow(
                [
                    f"{run.t[i]:.4f}",
                    *[f"{run.data[c][i]:.6g}" for c in cols],
                    *[f"{run.control[c][j]:.6g}" for c in ("Col", "Lat", "Lon", "Ped")],
                ]
            )


def _unit(c: str) -> str:
    return {
        "phi": "deg",
        "theta": "deg",
        "psi": "deg",
        "p": "deg_s",
        "q": "deg_s",
        "r": "deg_s",
        "h": "m",
        "climb": "m_s",
        "U": "m_s",
        "V": "m_s",
        "W": "m_s",
        "w1": "rad_s",
        "w2": "rad_s",
        "w3": "rad_s",
        "alpha": "deg",
        "ground": "bool",
    }[c]


STYLE = {
    "fhybrid": {"color": "#1f5fbf", "lw": 1.6},
    "arst": {"color": "#d2552a", "lw": 1.3, "ls": "--"},
    "rst": {"color": "#2a9d4b", "lw": 1.2, "ls": "-."},
    "pid": {"color": "#7a4fb0", "lw": 1.2, "ls": ":"},
}


def _figure(
    runs: dict[str, Run],
    panels: Sequence[tuple[str, str, str]],
    title: str,
    path: Path,
    control: bool = False,
) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(panels), 1, figsize=(7.5, 1.9 * len(panels) + 0.6), sharex=True, squeeze=False
    )
    for ax, (key, label, _) in zip(axes[:, 0], panels, strict=True):
        for name, run in runs.items():
            if control:
                ax.step(
                    run.control_t, run.control[key], where="post", label=LABELS[name], **STYLE[name]
                )
            else:
                ax.plot(run.t, run.data[key], label=LABELS[name], **STYLE[name])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_figures(runs: dict[str, Run], outdir: Path) -> list[Path]:
    """The paper's Figs 9-13 and the internals figure for one scenario."""
    import matplotlib

    matplotlib.use("Agg")
    sc = next(iter(runs.values())).scenario
    pre = f"{sc.name}: "
    specs = [
        (
            "fig09_commands.png",
            [
                ("Col", "Col [N]", ""),
                ("Lat", "Lat L [N m]", ""),
                ("Lon", "Lon M [N m]", ""),
                ("Ped", "Ped N [N m]", ""),
            ],
            "Fig 9 - control commands",
            True,
        ),
        (
            "fig10_height.png",
            [("h", "height [m]", ""), ("climb", "vertical speed [m/s]", "")],
            "Fig 10 - height and vertical speed",
            False,
        ),
        (
            "fig11_euler.png",
            [
                ("phi", "roll phi [deg]", ""),
                ("theta", "pitch theta [deg]", ""),
                ("psi", "yaw psi [deg]", ""),
            ],
            "Fig 11 - Euler angles",
            False,
        ),
        (
            "fig12_rates.png",
            [("p", "p [deg/s]", ""), ("q", "q [deg/s]", ""), ("r", "r [deg/s]", "")],
            "Fig 12 - body rates",
            False,
        ),
        (
            "fig13_velocity.png",
            [("U", "U [m/s]", ""), ("V", "V [m/s]", ""), ("W", "W [m/s]", "")],
            "Fig 13 - body velocities",
            False,
        ),
    ]
    paths = []
    for fname, panels, title, ctl in specs:
        p = outdir / fname
        _figure(runs, panels, pre + title, p, control=ctl)
        paths.append(p)
    paths.append(_internals_figure(runs, outdir / "fig_internals.png"))
    return paths


def _internals_figure(runs: dict[str, Run], path: Path) -> Path:
    """F-Hybrid's adaptive parameters (change from nominal, %) and fuzzy gains per axis, and
    the adaptive RST's estimated DC gain B(1) relative to the design model's."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(13, 7.5), sharex=True)
    fh = runs.get("fhybrid")
    ar = runs.get("arst")
    params = ("r0", "r1", "s0", "s1", "s2", "t0", "t1")
    for row, ch in enumerate(("phi", "theta", "psi")):
        ax = axes[row, 0]
        if fh is not None:
            t0n = abs(fh.internals[f"{ch}.t0"][0]) or 1.0
            for pnm in params:
                v = fh.internals[f"{ch}.{pnm}"]
                ref = abs(v[0]) if abs(v[0]) > 1e-12 else t0n  # t1 starts at 0: relative to t0
                ax.plot(
                    fh.internals_t, (v - v[0]) / ref * 100, lw=1.1, label=pnm if row == 0 else None
                )
        ax.set_ylabel(f"{ch}: R,S,T change [%]")
        ax.set_ylim(-55, 55)
        ax.grid(True, alpha=0.3)
        ax2 = axes[row, 1]
        if fh is not None:
            for g, c in (("G_R", "#1f5fbf"), ("G_S", "#2a9d4b"), ("G_T", "#b03aa0")):
                ax2.plot(
                    fh.internals_t,
                    fh.internals[f"{ch}.{g}"],
                    color=c,
                    lw=1.3,
                    label=g if row == 0 else None,
                )
        ax2.set_ylabel(f"{ch}: fuzzy gains")
        ax2.set_ylim(0, 1)
        ax2.grid(True, alpha=0.3)
        ax3 = axes[row, 2]
        if ar is not None:
            b = sum(ar.internals[f"{ch}.{k}"] for k in ("b0", "b1", "b2"))
            ax3.plot(ar.internals_t, b / b[0], color=STYLE["arst"]["color"], lw=1.3)
            ax3.axhline(1.0, color="0.5", lw=0.8)
        ax3.set_ylabel(f"{ch}: ARST B(1)/design")
        ax3.set_ylim(-1, 3)
        ax3.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=4, loc="upper right")
    axes[0, 1].legend(fontsize=8, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    sc = next(iter(runs.values())).scenario
    fig.suptitle(
        f"{sc.name}: controller internals - F-Hybrid adaptive parameters (projection "
        "band +-50 %) and fuzzy gains; adaptive RST estimated gain (clipped to [-1, 3])",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _fmt(v, nd=3) -> str:
    if v is None:
        return "not settled"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v != 0 and (abs(v) < 10 ** (-nd) or abs(v) >= 1e4):
            return f"{v:.2e}"
        return f"{v:.{nd}f}"
    return str(v)


MD_COLS = ("settling_s", "rise_s", "overshoot_pct", "e_ss", "iae", "itae", "peak_abs")


def write_metrics(records: list[dict], scenarios: Sequence[Scenario], outdir: Path) -> None:
    """metrics.json (records), metrics.csv (same, flat), metrics.md (tables per scenario)."""
    tmp = outdir / ".metrics.json.tmp"
    tmp.write_text(json.dumps({"claim": CLAIM, "records": records}, indent=1))
    os.replace(tmp, outdir / "metrics.json")
    keys: list[str] = []
    for r in records:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(outdir / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in records:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    lines = [
        "# Paper reproduction: F-Hybrid vs adaptive RST",
        "",
        "2 % settling, rise to 10 %, overshoot and e_ss (mean |error| over the last 0.5 s) "
        "on the dense plant output; IAE/ITAE in unit*s / unit*s^2. Claim (paper Sec. 4): "
        f"settling <= {CLAIM['settling_s']} s, overshoot <= {CLAIM['overshoot_pct']} %, "
        f"e_ss <= {CLAIM['e_ss']} deg.",
        "",
    ]
    for sc in scenarios:
        lines += [f"## {sc.name}", "", sc.description, ""]
        if sc.disturbance is not None:
            lines += [
                f"Transient metrics use t < {sc.disturbance[0]} s (before the disturbance); "
                "`dist peak` and `e_ss end` are after it.",
                "",
            ]
        head = ["controller", "signal", *MD_COLS, "meets claim"]
        if sc.disturbance is not None:
            head[-1:-1] = ["dist peak", "e_ss end"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for r in records:
            if r["scenario"] != sc.name:
                continue
            cells = [
                LABELS[r["controller"]],
                f"{r['signal']} [{r['unit']}]",
                *[_fmt(r[c]) if not (c == "settling_s" and r["d0"] == 0) else "-" for c in MD_COLS],
            ]
            if r["d0"] == 0:
                cells[3] = cells[4] = "-"
                cells[2] = "-"
            if sc.disturbance is not None:
                cells += [_fmt(r["disturbance_peak"]), _fmt(r["e_ss_end"])]
            cells.append(_fmt(r.get("meets_claim")) if "meets_claim" in r else "")
            lines.append("| " + " | ".join(cells) + " |")
        eff = {r["controller"]: r for r in records if r["scenario"] == sc.name}
        for c, r in eff.items():
            if r["crashed_at_s"] is not None:
                lines += [
                    "",
                    f"**{LABELS[c]} crashed: the vehicle hit the ground at "
                    f"t = {r['crashed_at_s']:.2f} s** (its later numbers mean nothing).",
                ]
        lines += [
            "",
            "| controller | max L [N m] | max M [N m] | max N [N m] | sum u^2 Ts | "
            "saturated [%] | peak alpha [deg] | peak rotor [rad/s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for c, r in eff.items():
            lines.append(
                f"| {LABELS[c]} | {_fmt(r['u_max_L_nm'])} | {_fmt(r['u_max_M_nm'])} | "
                f"{_fmt(r['u_max_N_nm'])} | {_fmt(r['u_int_sq'])} | "
                f"{_fmt(r['saturated_pct'], 1)} | {_fmt(r['alpha_peak_deg'], 2)} | "
                f"{_fmt(r['w_peak_rad_s'], 1)} |"
            )
        lines.append("")
    (outdir / "metrics.md").write_text("\n".join(lines))


class _Progress:
    """One status line on stderr (redrawn in place on a terminal, plain lines otherwise)."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total = total
        self.done = 0
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = time.perf_counter()
        self._last = -1.0

    def update(self, label: str, frac: float) -> None:
        if not self.tty and frac < 1.0:
            return
        pct = 100.0 * (self.done + frac) / self.total
        if self.tty and pct - self._last < 1.0 and frac < 1.0:
            return
        self._last = pct
        bar = "#" * int(pct / 5) + "." * (20 - int(pct / 5))
        msg = f"[{bar}] {pct:5.1f}%  {label:<24} {time.perf_counter() - self.t0:5.1f} s"
        if self.tty:
            self.stream.write("\r" + msg)
        else:
            self.stream.write(msg + "\n")
        self.stream.flush()

    def step_done(self) -> None:
        self.done += 1

    def close(self, text: str) -> None:
        if self.tty:
            self.stream.write("\n")
        self.stream.write(text + "\n")
        self.stream.flush()


AXES = ("phi", "theta", "psi")


def _loop_polys(run: Run, c: int, which: str):
    """(R, S) of axis ``c`` for an RST-type run: the nominal design, or the controller in use
    at the end of the run (F-Hybrid's adapted theta, the ARST's last re-solve)."""
    ch = run.design.channels[c]
    if which == "nominal" or run.controller == "rst":
        return ch.R, ch.S
    ax = AXES[c]
    it = run.internals
    if run.controller == "fhybrid":
        th = [float(it[f"{ax}.{nm}"][-1]) for nm in ch.theta_names]
        Rp = np.array([1.0, th[0], th[1]])
        return np.polymul(ch.Hr, Rp), np.array(th[2:-2])
    # arst
    Rp = np.array([1.0, float(it[f"{ax}.r0"][-1]), float(it[f"{ax}.r1"][-1])])
    names = ("s0", "s1", "s2", "s3") if ch.integral else ("s0", "s1", "s2")
    S = np.array([float(it[f"{ax}.{k}"][-1]) for k in names])
    return np.polymul(ch.Hr, Rp), S


def true_axis_plants(run: Run):
    """Per attitude axis: (gain K, actuator lag) of the simulated vehicle, linearised at hover."""
    p = run.plant
    taus = (p.motor_time_constant_s, p.motor_time_constant_s, p.servo_tau_s)
    return [(1.0 / float(p.inertia_kg_m2[c]), float(taus[c])) for c in range(3)]


def run_margins(run: Run) -> list[dict]:
    """Margins per attitude axis: the nominal controller and the one in use at the end of the
    run, each against the design model and against the true linearised plant."""
    from autopilot.control.pid import PIDController
    from autopilot.control.polynomials import zoh_axis_model
    from research.margins import pid_margins, rst_margins

    d = run.design
    ts = d.ts_s
    true = true_axis_plants(run)
    recs = []
    for c, ax in enumerate(AXES):
        ch = d.channels[c]
        tau_design = (d.tau_m_s, d.tau_m_s, d.tau_yaw)[c]
        plants = {
            "design": (ch.gain_k, tau_design, ch.A, ch.B),
            "true": (true[c][0], true[c][1], *zoh_axis_model(true[c][0], true[c][1], ts)),
        }
        for which in ("nominal", "end"):
            for pname, (k, tau, A, B) in plants.items():
                if run.controller == "pid":
                    g = PIDController(d).gains
                    m = pid_margins(g, 1.0 / ch.gain_k, k, tau, ts)
                else:
                    R, S = _loop_polys(run, c, which)
                    m = rst_margins(A, B, R, S, ts)
                recs.append(
                    {
                        "scenario": run.scenario.name,
                        "controller": run.controller,
                        "axis": ax,
                        "controller_state": which,
                        "plant": pname,
                        **m,
                    }
                )
    return recs


def write_margins(recs: list[dict], outdir: Path) -> None:
    """margins.json and margins.md (every scenario, controller, axis, state and plant)."""
    (outdir / "margins.json").write_text(json.dumps(recs, indent=1))
    lines = [
        "# Stability margins (loop broken at the plant input)",
        "",
        "`nominal`: the designed controller; `end`: the controller in use at the end of the run "
        "(F-Hybrid's adapted R, S; the adaptive RST's last re-solve; the fixed RST and the PID "
        "do not change). `design`: against the design model; `true`: against the simulated "
        "vehicle's linearised axis (its inertia and actuator lag). rho: closed-loop spectral "
        "radius (>= 1: unstable). Definitions: research/margins.py.",
        "",
        "| scenario | controller | axis | state | plant | GM [dB] | PM [deg] | delay margin [ms] "
        "| Ms | rho |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        dm = r["delay_margin_s"]
        lines.append(
            f"| {r['scenario']} | {LABELS[r['controller']]} | {r['axis']} | "
            f"{r['controller_state']} | {r['plant']} | {_fmt(r['gain_margin_db'], 1)} | "
            f"{_fmt(r['phase_margin_deg'], 1)} | {_fmt(None if dm is None else 1e3 * dm, 0)} | "
            f"{_fmt(r['ms'], 2)} | {_fmt(r['spectral_radius'], 3)} |"
        )
    (outdir / "margins.md").write_text("\n".join(lines).replace("not settled", "-") + "\n")


WINDOW_S = 2.5
"""Window of the peak-error table (windows.md): the robust scenario's torque step is at 2.5 s."""


def run_windows(run: Run, margin_recs: list[dict], window_s: float = WINDOW_S) -> dict:
    """Is the error bounded, and does it shrink? Peak |angle - target| [deg] per attitude axis
    in consecutive ``window_s`` windows, the updates the projection refused (F-Hybrid; the
    ARST's refused re-solves), the crash time, and the end-of-run controller's margins against
    the true linearised plant (``margin_recs``: this run's :func:`run_margins` records)."""
    sc = run.scenario
    t = run.t
    n_win = max(1, math.ceil(sc.duration_s / window_s - 1e-9))
    peaks: dict[str, list[float | None]] = {}
    for ax in AXES:
        y = run.data[ax]
        target = np.zeros_like(y)
        if ax == "phi" and sc.roll_step is not None:
            target = np.where(t >= sc.roll_step[0] - 1e-9, sc.roll_step[1], 0.0)
        err = np.abs(y - target)
        row: list[float | None] = []
        for k in range(n_win):
            m = (t >= k * window_s - 1e-9) & (t < (k + 1) * window_s - 1e-9)
            if k == n_win - 1:
                m |= t >= k * window_s - 1e-9
            row.append(float(err[m].max()) if np.any(m) else None)
        peaks[ax] = row
    refused = {}
    for ax in AXES:
        key = {"fhybrid": f"{ax}.rejected", "arst": f"{ax}.kept"}.get(run.controller)
        refused[ax] = int(run.internals[key][-1]) if key in run.internals else None
    end_true = {
        r["axis"]: {
            k: r[k] for k in ("gain_margin_db", "phase_margin_deg", "ms", "spectral_radius")
        }
        for r in margin_recs
        if r["controller_state"] == "end"
        and r["plant"] == "true"
        and r["controller"] == run.controller
        and r["scenario"] == sc.name
    }
    return {
        "scenario": sc.name,
        "controller": run.controller,
        "integral": bool(run.design is not None and run.design.integral),
        "window_s": window_s,
        "peak_deg": peaks,
        "refused": refused,
        "crashed_s": _crash_time(run),
        "end_margins_true": end_true,
    }


def write_windows(recs: list[dict], outdir: Path) -> None:
    """windows.json and windows.md: :func:`run_windows` for every run."""
    (outdir / "windows.json").write_text(json.dumps(recs, indent=1))
    lines = [
        "# Peak attitude error per window",
        "",
        "Peak |angle - target| [deg] in consecutive windows (roll / pitch / yaw); refused: "
        "updates the projection refused (F-Hybrid) or re-solves kept (adaptive RST) by the "
        "end; end margins: the controller in use at the end against the simulated vehicle's "
        "linearised axis (PM [deg] / Ms / closed-loop radius).",
        "",
    ]
    for sc in dict.fromkeys(r["scenario"] for r in recs):
        rows = [r for r in recs if r["scenario"] == sc]
        w = rows[0]["window_s"]
        n = len(rows[0]["peak_deg"]["phi"])
        head = [f"{k * w:g}-{(k + 1) * w:g} s" for k in range(n)]
        lines += [
            f"## {sc}",
            "",
            "| controller | axis | " + " | ".join(head) + " | refused | crashed [s] "
            "| end PM / Ms / rho (true plant) |",
            "|---|---|" + "---|" * n + "---|---|---|",
        ]
        for r in rows:
            lab = LABELS[r["controller"]] + (", integral" if r["integral"] else "")
            for ax in AXES:
                m = r["end_margins_true"].get(ax, {})
                lines.append(
                    f"| {lab} | {ax} | "
                    + " | ".join(_fmt(v, 3) for v in r["peak_deg"][ax])
                    + f" | {_fmt(r['refused'][ax], 0)} | {_fmt(r['crashed_s'], 2)} | "
                    f"{_fmt(m.get('phase_margin_deg'), 1)} / {_fmt(m.get('ms'), 2)} / "
                    f"{_fmt(m.get('spectral_radius'), 3)} |"
                )
        lines.append("")
    (outdir / "windows.md").write_text("\n".join(lines).replace("not settled", "-"))


def write_frequency_figures(runs: dict[str, Run], outdir: Path) -> list[Path]:
    """Bode and Nyquist of every controller's loop per attitude axis (nominal vs end, with the
    true plant), and the closed-loop pole-zero maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from autopilot.control.pid import PIDController
    from autopilot.control.polynomials import zoh_axis_model
    from research.margins import pid_loop, rst_loop

    sc = next(iter(runs.values())).scenario
    fig_b, axb = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    fig_n, axn = plt.subplots(1, 3, figsize=(13, 4.6))
    fig_p, axp = plt.subplots(1, 3, figsize=(13, 4.6))
    for name, run in runs.items():
        d = run.design
        ts = d.ts_s
        true = true_axis_plants(run)
        for c in range(3):
            ch = d.channels[c]
            tau_design = (d.tau_m_s, d.tau_m_s, d.tau_yaw)[c]
            At, Bt = zoh_axis_model(true[c][0], true[c][1], ts)
            for which, plant, ls in (("nominal", "design", "-"), ("end", "true", "--")):
                if name == "pid":
                    g = PIDController(d).gains
                    k, tau = (ch.gain_k, tau_design) if plant == "design" else true[c]
                    w, L = pid_loop(g, 1.0 / ch.gain_k, k, tau, ts)
                else:
                    R, S = _loop_polys(run, c, which)
                    A, B = (ch.A, ch.B) if plant == "design" else (At, Bt)
                    w, L = rst_loop(A, B, R, S, ts)
                st = {"color": STYLE[name]["color"], "lw": 1.1, "ls": ls}
                lab = f"{LABELS[name]} ({which}, {plant})" if c == 0 else None
                axb[0, c].semilogx(w, 20 * np.log10(np.abs(L)), label=lab, **st)
                axb[1, c].semilogx(w, np.degrees(np.unwrap(np.angle(L))), **st)
                axn[c].plot(L.real, L.imag, label=lab, **st)
                if name != "pid":
                    R, S = _loop_polys(run, c, which)
                    A, B = (ch.A, ch.B) if plant == "design" else (At, Bt)
                    poles = np.roots(np.polyadd(np.polymul(A, R), np.polymul(B, S)))
                    mk = "x" if which == "nominal" else "+"
                    axp[c].plot(
                        poles.real, poles.imag, mk, color=st["color"], ms=7,
                        label=f"{LABELS[name]} poles ({which}, {plant})" if c == 0 else None,
                    )  # fmt: skip
                    if which == "nominal":
                        zeros = np.roots(np.polymul(B, ch.T))
                        axp[c].plot(
                            zeros.real, zeros.imag, "o", mfc="none", color=st["color"], ms=6
                        )
    for c, ax in enumerate(AXES):
        axb[0, c].axhline(0.0, color="0.5", lw=0.8)
        axb[1, c].axhline(-180.0, color="0.5", lw=0.8)
        axb[0, c].set_title(ax)
        axb[1, c].set_xlabel("w [rad/s]")
        axb[0, c].set_ylim(-40, 60)
        axn[c].plot([-1], [0], "k+", ms=12)
        axn[c].set_xlim(-3, 1)
        axn[c].set_ylim(-2, 2)
        axn[c].set_title(f"{ax}: Nyquist of L")
        axn[c].grid(True, alpha=0.3)
        t = np.linspace(0, 2 * np.pi, 400)
        axp[c].plot(np.cos(t), np.sin(t), color="0.5", lw=0.8)
        axp[c].set_aspect("equal")
        axp[c].set_xlim(-1.6, 1.2)
        axp[c].set_ylim(-1.1, 1.1)
        axp[c].set_title(f"{ax}: closed-loop poles (x/+), zeros of B T (o)")
        for a in (axb[0, c], axb[1, c], axp[c]):
            a.grid(True, alpha=0.3)
    axb[0, 0].set_ylabel("|L| [dB]")
    axb[1, 0].set_ylabel("arg L [deg]")
    axb[0, 0].legend(fontsize=6)
    axn[0].legend(fontsize=6)
    axp[0].legend(fontsize=6)
    paths = []
    for fig, nm, title in (
        (fig_b, "fig_bode.png", "Bode of the loop at the plant input"),
        (fig_n, "fig_nyquist.png", "Nyquist of the loop at the plant input (-1 marked)"),
        (fig_p, "fig_polezero.png", "closed-loop pole-zero maps"),
    ):
        fig.suptitle(
            f"{sc.name}: {title}; solid: nominal vs design model, dashed: at the end vs the "
            "true linearised plant",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(outdir / nm, dpi=90)
        plt.close(fig)
        paths.append(outdir / nm)
    return paths


def reproduce(
    outdir: Path,
    names: Sequence[str],
    figures: bool = True,
    stream=sys.stderr,
    controllers: Sequence[str] = CONTROLLERS,
    design_overrides: dict | None = None,
) -> list[dict]:
    """Run ``names`` x ``controllers``, write everything under ``outdir``; return records.

    ``design_overrides`` (e.g. ``{"integral": True}``) go to every controller's design; the
    ``integral`` key only to :data:`INTEGRAL_CAPABLE` ones."""
    import dataclasses

    scenarios = [SCENARIOS[n]() for n in names]
    outdir.mkdir(parents=True, exist_ok=True)
    prog = _Progress(len(scenarios) * (len(controllers) + (1 if figures else 0)), stream)
    records: list[dict] = []
    margin_recs: list[dict] = []
    window_recs: list[dict] = []
    for sc in scenarios:
        sdir = outdir / sc.name
        sdir.mkdir(exist_ok=True)
        runs: dict[str, Run] = {}
        for c in controllers:
            label = f"{sc.name} / {c}"
            over = dict(design_overrides or {})
            if c not in INTEGRAL_CAPABLE:
                over.pop("integral", None)
            scc = dataclasses.replace(sc, design_overrides={**sc.design_overrides, **over})
            runs[c] = simulate(scc, c, progress=lambda f, lb=label: prog.update(lb, f))
            prog.step_done()
            write_csv(runs[c], sdir / f"{c}.csv")
            records += run_metrics(runs[c])
            mrec = run_margins(runs[c])
            margin_recs += mrec
            window_recs.append(run_windows(runs[c], mrec))
        if figures:
            prog.update(f"{sc.name} / figures", 0.0)
            write_figures(runs, sdir)
            write_frequency_figures(runs, sdir)
            prog.step_done()
            prog.update(f"{sc.name} / figures", 0.0)
    write_metrics(records, scenarios, outdir)
    write_margins(margin_recs, outdir)
    write_windows(window_recs, outdir)
    prog.close(
        f"wrote {outdir}/metrics.md, metrics.json, metrics.csv, margins.json, margins.md, "
        f"windows.md, windows.json and "
        f"{len(scenarios)} scenario folder(s) in {time.perf_counter() - prog.t0:.1f} s"
    )
    return records


def _linear_response(
    gain_k: float,
    tau_s: float,
    delay: int,
    y0: float,
    duration_s: float,
    ctrl: str,
    design: ControlDesign,
    sub: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Regulation from y0 of the roll channel on the continuous plant ``K / (s^2 (tau s + 1))``
    (tau = 0: a double integrator) with ``delay`` samples of input delay, under ZOH; returns
    the dense response (``sub`` points per sample), exact between samples."""
    from scipy.linalg import expm

    from autopilot.control.controllers import make_controller

    ts = design.ts_s
    if tau_s > 0.0:
        a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / tau_s]])
        b = np.array([0.0, 0.0, gain_k / tau_s])
    else:
        a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        b = np.array([0.0, gain_k, 0.0])
    h = ts / sub
    m = np.zeros((4, 4))
    m[:3, :3] = a * h
    m[:3, 3] = b * h
    e = expm(m)
    phi, gam = e[:3, :3], e[:3, 3]
    c = make_controller(ctrl, design)
    c.reset(np.array([y0, 0.0, 0.0, 0.0]))
    x = np.array([y0, 0.0, 0.0])
    pending = [0.0] * delay
    n = round(duration_s / ts)
    t_out, y_out = [0.0], [y0]
    for k in range(n):
        u = float(c.step(np.array([x[0], 0.0, 0.0, 0.0]), np.zeros(4))[0])
        pending.append(u)
        u_now = pending.pop(0)
        for j in range(sub):
            x = phi @ x + gam * u_now
            t_out.append(k * ts + (j + 1) * h)
            y_out.append(x[0])
    return np.array(t_out), np.array(y_out)


def linear_checks() -> list[dict]:
    """Single-axis linear checks (roll, Table-5 Ix, tau_m = 0.03 s), dense between samples.

    Shows what the design-model choice does: the ZOH model (deg B = 2) on its exact plant and
    with a 43 % gain error, and the paper's deg B = 1 reading (a double integrator with one
    sample of delay) on its own plant and on the real (lagged, undelayed) one.
    """
    ix, tau = 0.3105, 0.03
    k = 1.0 / ix
    rows = []
    for ts in (0.2, 0.01):
        inertia = (ix, 0.2112, 0.2215)
        d_zoh = ControlDesign.from_vehicle(0.785, inertia, tau, ts_s=ts)
        cases = [("ZOH model, exact plant", d_zoh, k, tau, 0, "fhybrid")]
        for fac, txt in ((1.43, "+43 %"), (0.7, "-30 %")):
            for name in ("fhybrid", "arst"):
                cases.append(
                    (f"ZOH model, plant gain {txt} ({LABELS[name]})", d_zoh, fac * k, tau, 0, name)
                )
            d_rst = d_zoh.with_(adapt_gain=1e-9)
            cases.append(
                (f"ZOH model, plant gain {txt} (RST alone)", d_rst, fac * k, tau, 0, "fhybrid")
            )
        if ts >= 0.1:
            d_lit = ControlDesign.from_vehicle(0.785, inertia, tau, ts_s=ts, model="paper_literal")
            cases.append(
                ("paper_literal (deg B = 1) on its own plant", d_lit, k, 0.0, 1, "fhybrid")
            )
            cases.append(("paper_literal design on the real plant", d_lit, k, tau, 0, "fhybrid"))
        for label, d, kk, tt, delay, ctrl in cases:
            t, y = _linear_response(kk, tt, delay, 1.0, 5.0, ctrl, d)
            m = signal_metrics(t, y, 0.0, 0.0)
            rows.append(
                {
                    "ts_s": ts,
                    "case": label,
                    "settling_s": m["settling_s"],
                    "overshoot_pct": m["overshoot_pct"],
                    "e_ss": m["e_ss"],
                }
            )
    return rows


def write_linear(outdir: Path) -> list[dict]:
    rows = linear_checks()
    lines = [
        "# Linear single-axis checks (roll, Ix = 0.3105 kg m^2, tau_m = 0.03 s)",
        "",
        "Unit initial roll, regulation; exact continuous response between samples.",
        "",
        "| Ts [s] | case | 2 % settling [s] | overshoot [%] |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['ts_s']} | {r['case']} | {_fmt(r['settling_s'], 2)} | "
            f"{_fmt(r['overshoot_pct'], 1)} |"
        )
    (outdir / "linear.md").write_text("\n".join(lines) + "\n")
    (outdir / "linear.json").write_text(json.dumps(rows, indent=1))
    return rows


ABLATIONS: tuple[tuple[str, str, str, dict], ...] = (
    ("F-Hybrid (as reported)", "fhybrid", "", {}),
    ("fixed RST (no adaptation)", "rst", "", {}),
    ("RST + MIT, no fuzzy layer", "fhybrid", "", {"design_overrides": {"fuzzy": "off"}}),
    ("F-Hybrid, MIT gain g0 = 5", "fhybrid", "", {"design_overrides": {"adapt_gain": 5.0}}),
    (
        "F-Hybrid, MIT step in relative coordinates",
        "fhybrid",
        "",
        {"design_overrides": {"adapt_metric": "relative"}},
    ),
    ("F-Hybrid, no decoupling feedforward", "fhybrid", "", {"flight_options": {"decouple": False}}),
    ("F-Hybrid, lag-aware thrust split", "fhybrid", "", {"flight_options": {"servo_split": True}}),
    (
        "F-Hybrid, tail-gyro feedforward on yaw too",
        "fhybrid",
        "",
        {"flight_options": {"tail_gyro_yaw": True}},
    ),
    ("F-Hybrid, yaw designed on tau_m", "fhybrid", "", {"design_overrides": {"tau_yaw_s": None}}),
    (
        "F-Hybrid, Eqs (17)-(19) literal (fuzzy gains on added PID terms)",
        "fhybrid",
        "",
        {"design_overrides": {"fuzzy": "terms"}},
    ),
    ("F-Hybrid, integral action", "fhybrid", "", {"design_overrides": {"integral": True}}),
    ("fixed RST, integral action", "rst", "", {"design_overrides": {"integral": True}}),
    ("adaptive RST (P0 from the uncertainty set)", "arst", "", {}),
    (
        "adaptive RST, P0 = 100 I (CONTROL_SPEC)",
        "arst",
        "",
        {"design_overrides": {"rls_prior": "scalar", "rls_p0": 100.0}},
    ),
    (
        "adaptive RST, P0 = 1 I",
        "arst",
        "",
        {"design_overrides": {"rls_prior": "scalar", "rls_p0": 1.0}},
    ),
    (
        "adaptive RST, P0 = 0.01 I",
        "arst",
        "",
        {"design_overrides": {"rls_prior": "scalar", "rls_p0": 0.01}},
    ),
    (
        "adaptive RST, structured (A fixed)",
        "arst",
        "",
        {"design_overrides": {"rls_structured": True}},
    ),
)
"""(label, controller, unused, Scenario changes): variants run by ``--ablations``."""


def ablations(outdir: Path, names: Sequence[str], stream=sys.stderr) -> list[dict]:
    """Each ABLATIONS variant on each scenario; writes ablations.md and ablations.json."""
    import dataclasses

    outdir.mkdir(parents=True, exist_ok=True)
    prog = _Progress(len(names) * len(ABLATIONS), stream)
    rows: list[dict] = []
    for n in names:
        base = SCENARIOS[n]()
        for label, ctrl, _, changes in ABLATIONS:
            merged = {k: {**getattr(base, k), **v} for k, v in changes.items()}
            sc = dataclasses.replace(base, **merged)
            run = simulate(sc, ctrl, progress=lambda f, lb=f"{n} / {label}": prog.update(lb, f))
            prog.step_done()
            recs = {r["signal"]: r for r in run_metrics(run)}
            rows.append(
                {
                    "scenario": n,
                    "variant": label,
                    "controller": ctrl,
                    **{
                        f"{ax}.{k}": recs[ax].get(k)
                        for ax in ("phi", "theta", "psi")
                        for k in (
                            "d0",
                            "settling_s",
                            "overshoot_pct",
                            "e_ss",
                            "disturbance_peak",
                            "e_ss_end",
                        )
                    },
                }
            )
    (outdir / "ablations.json").write_text(json.dumps(rows, indent=1))
    lines = [
        "# Ablations",
        "",
        "2 % settling [s] / overshoot [%] / e_ss [deg] per axis "
        "(transient window as in metrics.md).",
        "",
    ]
    for n in names:
        lines += [f"## {n}", "", "| variant | phi | theta | psi |", "|---|---|---|---|"]
        for r in rows:
            if r["scenario"] != n:
                continue
            cells = []
            for ax in ("phi", "theta", "psi"):
                if r[ax + ".d0"] == 0.0:  # not excited: only e_ss means something
                    cells.append(f"- / - / {_fmt(r[ax + '.e_ss'], 4)}")
                    continue
                cells.append(
                    f"{_fmt(r[ax + '.settling_s'], 2)} / "
                    f"{_fmt(r[ax + '.overshoot_pct'], 2)} / {_fmt(r[ax + '.e_ss'], 4)}"
                )
            lines.append(f"| {r['variant']} | " + " | ".join(cells) + " |")
        lines.append("")
    (outdir / "ablations.md").write_text("\n".join(lines))
    prog.close(f"wrote {outdir}/ablations.md and ablations.json")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="trirotor-paper",
        description="Reproduce the paper's simulations: F-Hybrid beside the adaptive RST on the "
        "nonlinear tri-rotor model; figures (PNG), time series (CSV) and metrics "
        "(Markdown, CSV, JSON).",
    )
    ap.add_argument("--out", required=True, type=Path, help="output directory")
    ap.add_argument(
        "--scenario",
        action="append",
        choices=sorted(SCENARIOS),
        default=None,
        help="scenario to run (repeatable; default: all)",
    )
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument(
        "--ablations",
        action="store_true",
        help="also run the design variants of ABLATIONS (writes ablations.md)",
    )
    ap.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLERS,
        default=None,
        help="controller(s) to run (repeatable; default: all four)",
    )
    ap.add_argument(
        "--integral",
        action="store_true",
        help="integral action in the RST designs (fixed RST, F-Hybrid, adaptive RST: Hr = q - 1)",
    )
    args = ap.parse_args(argv)
    names = args.scenario or list(DEFAULT_SCENARIOS)
    try:
        reproduce(
            args.out,
            names,
            figures=not args.no_figures,
            controllers=args.controller or CONTROLLERS,
            design_overrides={"integral": True} if args.integral else None,
        )
        if args.ablations:
            ablations(args.out, names)
            write_linear(args.out)
    except OSError as exc:
        print(f"trirotor-paper: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
