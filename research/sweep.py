"""trirotor-sweep: Monte-Carlo robustness campaign over every controller.

N vehicles are drawn around a preset (inertia, mass, rotor lag, initial attitude, a constant
disturbance torque), all seeded from one integer, and flown with each controller (F-Hybrid, the
adaptive RST, the fixed RST, the cascaded PID), all designed on the *nominal* preset, on the
batch simulator (simulator.batch.BatchSimulation: the single-vehicle physics, vectorised across
vehicles) with the batched controllers (autopilot.control.batch.BatchFlightControl:
FlightControl's sample for every vehicle in one compiled call per tick). The report gives,
per controller, how many vehicles crashed, settled (all axes, and within the paper's 1.5 s),
still oscillate at the end (> 0.1 deg peak-to-peak over the last second on any axis), and the
spread of settling time, overshoot and steady-state error per attitude axis (metric
definitions: research.paper.signal_metrics), plus box plots of the settling times (PNG).

    trirotor-sweep --n 64 --preset paper --seed 1 --out sweep/

:func:`run_vehicle` is one vehicle's run as a pure function (numbers in, a result dict out),
for an execution layer that distributes vehicles.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.control import ControlDesign, FlightControl, Geometry, Measurement, Setpoint
from autopilot.control.batch import BatchFlightControl
from research.paper import CONTROLLERS, INTEGRAL_CAPABLE, LABELS, signal_metrics

AXES = ("phi", "theta", "psi")
OSC_WINDOW_S = 1.0
"""A vehicle "oscillates at the end" if an attitude axis swings by more than OSC_PP_DEG peak to
peak over the last OSC_WINDOW_S of the flight (issue 10's audit definition)."""
OSC_PP_DEG = 0.1


@dataclass(frozen=True)
class Spread:
    """Ranges of the random draws (uniform unless said otherwise)."""

    inertia: tuple[float, float] = (0.7, 1.3)
    """Factor on each principal inertia, drawn per axis."""
    mass: tuple[float, float] = (0.8, 1.2)
    rotor_lag: tuple[float, float] = (0.5, 2.0)
    """Factor on the rotor inertia, which scales the rotor-speed lag about proportionally."""
    euler0_deg: tuple[float, float] = (2.0, 5.0)
    """Initial roll, pitch, yaw: magnitude uniform in this range [deg], random sign (a
    near-zero start would make the relative metrics meaningless)."""
    torque_std_nm: float = 0.005
    """Constant disturbance torque per axis, normal with this standard deviation [N m]."""


def draw(preset: str, n: int, seed: int, spread: Spread):
    """The n vehicles (SimParams), initial Euler angles (n, 3) [rad] and torques (n, 3)."""
    from simulator import load_params

    if n < 1:
        raise ValueError(f"--n must be >= 1, got {n}")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    base = load_params(preset)
    ix, iy, iz = base.inertia_kg_m2
    params = []
    fi = rng.uniform(*spread.inertia, size=(n, 3))
    for k in range(n):
        # Only physical bodies: redraw until the principal inertias satisfy the triangle
        # inequality (the paper's Table 5 sits close to its edge, Ix ~ Iy + Iz).
        for _ in range(1000):
            i3 = np.array([ix, iy, iz]) * fi[k]
            if 2.0 * i3.max() <= i3.sum():
                break
            fi[k] = rng.uniform(*spread.inertia, size=3)
        else:
            raise ValueError("could not draw physical inertias; narrow Spread.inertia")
    fm = rng.uniform(*spread.mass, size=n)
    fl = rng.uniform(*spread.rotor_lag, size=n)
    for k in range(n):
        params.append(
            load_params(
                preset,
                overrides={
                    "inertia_kg_m2": [ix * fi[k, 0], iy * fi[k, 1], iz * fi[k, 2]],
                    "mass_kg": base.mass_kg * fm[k],
                    "motor.rotor_inertia_kg_m2": base.motor.rotor_inertia_kg_m2 * fl[k],
                },
            )
        )
    mag = rng.uniform(*spread.euler0_deg, size=(n, 3))
    sign = np.where(rng.random((n, 3)) < 0.5, -1.0, 1.0)
    euler0 = np.radians(mag * sign)
    torque = rng.normal(0.0, spread.torque_std_nm, size=(n, 3))
    draws = {"inertia_factor": fi, "mass_factor": fm, "rotor_lag_factor": fl}
    return base, params, euler0, torque, draws


def fly(
    controller: str,
    base,
    params,
    euler0,
    torque,
    ts_s: float,
    duration_s: float,
    record_dt_s: float,
    progress=None,
    flight_options: dict | None = None,
    design_options: dict | None = None,
    batched: bool = True,
) -> dict[str, np.ndarray]:
    """Fly every vehicle with ``controller``; dense Euler angles [deg] and ground contact.

    ``design_options``: ControlDesign fields (e.g. ``{"integral": True}``; ``integral`` is
    dropped for controllers that do not take it, see research.paper.INTEGRAL_CAPABLE).
    ``batched``: every vehicle's controller in one compiled call per control tick
    (autopilot.control.batch.BatchFlightControl) and the physics with its record in one
    call per tick; False steps one FlightControl per vehicle and records every interval from
    Python (the sweep's path before the batch).
    Both give bit-identical results (tests/research/test_sweep_batched.py). A vehicle whose
    control sample is refused (non-finite measurement) is marked ``refused`` and gets zero
    rotor command from then on."""
    from simulator.batch import BatchSimulation

    n = len(params)
    dopts = dict(design_options or {})
    if controller not in INTEGRAL_CAPABLE:
        dopts.pop("integral", None)
    design = ControlDesign.from_sim_params(base, ts_s=ts_s, **dopts)
    geo = Geometry.from_sim_params(base)
    opts = flight_options or {}
    sim = BatchSimulation(params, n)
    alt0 = 10.0
    sim.reset(
        position_ned_m=(0.0, 0.0, -alt0),
        velocity_body_m_s=(1.0, 0.0, 0.0),
        euler_rad=euler0,
        on_ground=False,
        motors_at_hover=True,
    )
    sim.set_disturbance_torque(torque)
    sp = Setpoint((0.0, 0.0, 0.0), altitude_m=alt0)
    rec = min(record_dt_s, ts_s)
    n_sub = round(ts_s / rec)
    n_ctrl = round(duration_s / ts_s)
    w = np.zeros((n, 3))
    alpha = np.zeros(n)
    if batched:
        bfc = BatchFlightControl(design, geo, n, controller=controller, **opts)
        control = _batch_control(bfc, sp, w, alpha)
    else:
        fcs = [FlightControl(design, geo, controller=controller, **opts) for _ in range(n)]
        control = _vehicle_control(fcs, sp, w, alpha)
    ts_rec = [0.0]
    dead = np.zeros(n, dtype=bool)
    if batched:
        # the record of every interval from one call per control tick (BatchSimulation.
        # step_recorded: the same bits as the per-interval loop below)
        eul_rad = [sim.euler_rad[np.newaxis]]
        ground = [sim.on_ground[np.newaxis]]
    else:
        eul = [np.degrees(sim.euler_rad)]
        ground = [sim.on_ground.copy()]
    for k in range(n_ctrl):
        dead = control(
            k,
            sim.euler_rad,
            sim.omega_body_rad_s,
            -sim.position_ned_m[:, 2],
            -sim.velocity_ned_m_s[:, 2],
        )
        if batched:
            t_k, e_k, g_k = sim.step_recorded(w, alpha, rec, n_sub)
            ts_rec.extend(t_k.tolist())
            eul_rad.append(e_k)
            ground.append(g_k)
        else:
            for _ in range(n_sub):
                sim.step(w, alpha, rec)
                ts_rec.append(sim.time_s)
                eul.append(np.degrees(sim.euler_rad))
                ground.append(sim.on_ground.copy())
        if progress is not None:
            progress((k + 1) / n_ctrl)
    if batched:
        euler_deg = np.degrees(np.concatenate(eul_rad))
        contact = np.concatenate(ground)
    else:
        euler_deg = np.array(eul)
        contact = np.array(ground)
    return {
        "t": np.array(ts_rec),
        "euler_deg": euler_deg,
        "ground": contact,
        "refused": dead.copy(),
    }


def _batch_control(bfc: BatchFlightControl, sp: Setpoint, w: np.ndarray, alpha: np.ndarray):
    """fly's control tick on a BatchFlightControl: writes the commands into ``w``, ``alpha``
    and returns the dead vehicles."""

    def tick(k, e, om, h, climb):
        if k == 0:
            bfc.reset(e, om, h, climb, sp=sp)
        bfc.step(e, om, h, climb, sp)
        bfc.rotor_commands(w, alpha)
        return ~bfc.alive

    return tick


def _vehicle_control(fcs: list, sp: Setpoint, w: np.ndarray, alpha: np.ndarray):
    """fly's control tick with one FlightControl per vehicle (the reference the batch is
    tested against)."""
    dead = np.zeros(len(fcs), dtype=bool)

    def tick(k, e, om, h, climb):
        for i, fc in enumerate(fcs):
            if dead[i]:
                continue
            meas = Measurement(e[i], om[i], float(h[i]), float(climb[i]))
            if k == 0:
                fc.reset(meas, sp=sp)
            try:
                act = fc.step(meas, sp)
            except ValueError:
                dead[i] = True  # refused input: treated as a lost vehicle
                w[i] = 0.0
                continue
            w[i] = act.w_ref_rad_s
            alpha[i] = act.alpha_rad
        w[dead] = 0.0
        return dead

    return tick


def summarise(flight: dict[str, np.ndarray], claim_s: float = 1.5) -> tuple[dict, list[dict]]:
    """Per-vehicle metrics and their summary for one controller."""
    per = vehicle_records(flight)
    return summary_of(per, claim_s), per


def vehicle_records(flight: dict[str, np.ndarray]) -> list[dict]:
    """The per-vehicle metrics of one controller's flight (the records of :func:`summarise`)."""
    t = flight["t"]
    e = flight["euler_deg"]
    n = e.shape[1]
    per = []
    end = t >= t[-1] - OSC_WINDOW_S
    for i in range(n):
        crashed = bool(flight["ground"][:, i].any() or flight["refused"][i])
        rec = {"vehicle": i, "crashed": crashed}
        osc = False
        for a, ax in enumerate(AXES):
            m = signal_metrics(t, e[:, i, a], 0.0, 0.0)
            rec[ax] = {k: m[k] for k in ("d0", "settling_s", "overshoot_pct", "e_ss", "peak_abs")}
            tail = e[end, i, a]
            pp = float(np.max(tail) - np.min(tail)) if np.all(np.isfinite(tail)) else math.inf
            rec[ax]["pp_end_deg"] = pp
            osc = osc or pp > OSC_PP_DEG
        rec["oscillating_at_end"] = bool(osc and not crashed)
        per.append(rec)
    return per


def summary_of(per: list[dict], claim_s: float = 1.5) -> dict:
    """The summary of one controller's per-vehicle records (all vehicles, in order), so a
    campaign run in chunks (research.campaign) summarises exactly as one batch does."""
    n = len(per)
    ok = [r for r in per if not r["crashed"]]
    summ: dict = {"n": n, "crashed": n - len(ok)}
    summ["oscillating_at_end"] = sum(r["oscillating_at_end"] for r in ok)
    settled_all = [r for r in ok if all(r[ax]["settling_s"] is not None for ax in AXES)]
    summ["settled_all_axes"] = len(settled_all)
    summ["within_claim_all_axes"] = sum(
        all(r[ax]["settling_s"] is not None and r[ax]["settling_s"] <= claim_s for ax in AXES)
        for r in ok
    )
    for ax in AXES:
        st = np.array([r[ax]["settling_s"] for r in ok if r[ax]["settling_s"] is not None])
        osv = np.array([r[ax]["overshoot_pct"] for r in ok if r[ax]["overshoot_pct"] is not None])
        ess = np.array([r[ax]["e_ss"] for r in ok])
        summ[ax] = {
            "settled": len(st),
            "settling_median_s": float(np.median(st)) if len(st) else None,
            "settling_p90_s": float(np.percentile(st, 90)) if len(st) else None,
            "overshoot_median_pct": float(np.median(osv)) if len(osv) else None,
            "overshoot_p90_pct": float(np.percentile(osv, 90)) if len(osv) else None,
            "e_ss_median_deg": float(np.median(ess)) if len(ess) else None,
            "e_ss_p90_deg": float(np.percentile(ess, 90)) if len(ess) else None,
            "e_ss_max_deg": float(np.max(ess)) if len(ess) else None,
            "pp_end_median_deg": float(np.median([r[ax]["pp_end_deg"] for r in ok]))
            if ok
            else None,
            "pp_end_max_deg": float(np.max([r[ax]["pp_end_deg"] for r in ok])) if ok else None,
        }
    return summ


def run_vehicle(
    params,
    euler0_rad,
    torque_nm,
    controller: str,
    *,
    base,
    ts_s: float,
    duration_s: float = 5.0,
    record_dt_s: float = 0.005,
    flight_options: dict | None = None,
    design_options: dict | None = None,
) -> dict:
    """One vehicle of a campaign as a pure function: its SimParams, initial Euler angles
    (3) [rad], constant torque (3) [N m], the controller (designed on ``base``, the nominal
    preset) -> the per-vehicle record of :func:`summarise` (crashed, per-axis settling,
    overshoot, e_ss, peak, end swing, oscillating_at_end). Deterministic: the same inputs give
    the same record; the batch of :func:`fly` gives the same records vehicle by vehicle."""
    flight = fly(
        controller,
        base,
        [params],
        np.asarray(euler0_rad, dtype=float).reshape(1, 3),
        np.asarray(torque_nm, dtype=float).reshape(1, 3),
        ts_s,
        duration_s,
        record_dt_s,
        flight_options=flight_options,
        design_options=design_options,
    )
    return summarise(flight)[1][0]


def write_settling_figure(vehicles: dict[str, list[dict]], title: str, path: Path) -> Path:
    """Box plots of the settling time per axis and controller (settled vehicles only; the
    count settled is printed under each box), and histograms of the end swing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(vehicles)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for a, ax in enumerate(AXES):
        data, labels = [], []
        for c in names:
            ok = [r for r in vehicles[c] if not r["crashed"]]
            st = [r[ax]["settling_s"] for r in ok if r[ax]["settling_s"] is not None]
            data.append(st if st else [math.nan])
            labels.append(f"{LABELS[c]}\n{len(st)}/{len(vehicles[c])}")
        axp = axes[0, a]
        axp.boxplot(data, tick_labels=labels, showfliers=True)
        axp.axhline(1.5, color="0.5", lw=0.8, ls="--")
        axp.set_title(f"{ax}: 2 % settling time [s] (settled/all)")
        axp.tick_params(axis="x", labelsize=7)
        axp.grid(True, alpha=0.3)
        axh = axes[1, a]
        bins = np.geomspace(1e-4, 30.0, 30)
        for c in names:
            pp = [max(r[ax]["pp_end_deg"], 1e-4) for r in vehicles[c] if not r["crashed"]]
            axh.hist(pp, bins=bins, histtype="step", lw=1.3, label=LABELS[c])
        axh.axvline(OSC_PP_DEG, color="0.5", lw=0.8, ls="--")
        axh.set_xscale("log")
        axh.set_title(f"{ax}: peak-to-peak over the last {OSC_WINDOW_S:g} s [deg]")
        axh.grid(True, alpha=0.3)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _f(v, nd=2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def report_markdown(
    preset: str,
    n: int,
    seed: int,
    ts_s: float,
    summaries: dict,
    spread: Spread,
    design_options: dict | None = None,
    command: str = "",
) -> str:
    dopts = design_options or {}
    integ = (
        "integral action on (Hr = q - 1 in the fixed RST, F-Hybrid and the adaptive RST)"
        if dopts.get("integral")
        else "no integral action in the RST designs (a constant torque leaves an offset there; "
        "the PID has its integrator)"
    )
    lines = [
        f"# Monte-Carlo sweep: {n} vehicles around the {preset} preset, seed {seed}, Ts {ts_s} s",
        "",
        *([f"`{command}`", ""] if command else []),
        f"Inertia x{list(spread.inertia)} per axis, mass x{list(spread.mass)}, rotor lag "
        f"x{list(spread.rotor_lag)}, initial |attitude| in {list(spread.euler0_deg)} deg "
        f"(random sign), constant torque N(0, {spread.torque_std_nm} N m) per axis; {integ}. "
        "Settling to 2 % of the initial angle; every controller designed on the nominal "
        f"preset; design options {dopts or 'default'}. Oscillating at end: > {OSC_PP_DEG} deg "
        f"peak to peak on an axis over the last {OSC_WINDOW_S:g} s.",
        "",
        "| controller | crashed | settled (all axes) | <= 1.5 s (all axes) | oscillating at end "
        "| axis | settling median / p90 [s] | overshoot median / p90 [%] | "
        "e_ss median / p90 / max [deg] | end p-p median / max [deg] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c, s in summaries.items():
        for j, ax in enumerate(AXES):
            a = s[ax]
            head = (
                (
                    f"| {LABELS[c]} | {s['crashed']}/{s['n']} | {s['settled_all_axes']} | "
                    f"{s['within_claim_all_axes']} | {s['oscillating_at_end']} |"
                )
                if j == 0
                else "| | | | | |"
            )
            lines.append(
                f"{head} {ax} | {_f(a['settling_median_s'])} / "
                f"{_f(a['settling_p90_s'])} | {_f(a['overshoot_median_pct'], 1)} / "
                f"{_f(a['overshoot_p90_pct'], 1)} | {_f(a['e_ss_median_deg'], 3)} / "
                f"{_f(a['e_ss_p90_deg'], 3)} / {_f(a['e_ss_max_deg'], 3)} | "
                f"{_f(a['pp_end_median_deg'], 3)} / {_f(a['pp_end_max_deg'], 2)} |"
            )
    return "\n".join(lines) + "\n"


EXECUTION_OPTIONS = {"--workers": 1, "--scheduler": 1, "--chunk": 1}
"""Options that say where a campaign runs, not what it computes (left out of the recorded
command, so sweep.json is the same on one worker, two, or a cluster)."""


def _campaign_options(ap: argparse.ArgumentParser) -> None:
    """The execution and design options (research.campaign)."""
    from research.campaign import DEFAULT_CHUNK

    ap.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local Dask worker processes (default: one per core; 0 = run in this process)",
    )
    ap.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:8786",
        help="run on an existing Dask cluster instead of local workers",
    )
    ap.add_argument(
        "--chunk",
        type=int,
        default=DEFAULT_CHUNK,
        help=f"vehicles per task (default {DEFAULT_CHUNK}; results do not depend on it)",
    )
    ap.add_argument(
        "--lhs",
        action="append",
        default=[],
        metavar="FIELD=LO:HI",
        help="Latin-hypercube factor over a SimParams field, e.g. mass_kg=0.8:1.2 or "
        "motor.resistance_ohm=0.1:0.2 (repeatable; replaces that field's random spread)",
    )
    ap.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="FIELD=V1,V2,...",
        help="grid factor over a SimParams field (repeatable; full factorial, --n = its size)",
    )


def _campaign(args, ts: float, ctrls: list[str], dopts: dict):
    """The research.campaign.Campaign of the command line and its drawn vehicles."""
    from research import campaign as cp

    factors = tuple(
        [cp.parse_factor(t, "lhs") for t in args.lhs]
        + [cp.parse_factor(t, "grid") for t in args.grid]
    )
    n = args.n
    if args.grid:
        n = math.prod(len(f.levels) for f in factors if f.kind == "grid")
        if n > 10000:
            raise cp.CampaignError(f"the grid has {n} points (at most 10000)")
    camp = cp.Campaign(
        preset=args.preset,
        n=n,
        seed=args.seed,
        ts_s=ts,
        duration_s=args.duration,
        controllers=tuple(ctrls),
        design_options=dopts,
        torque_std_nm=args.torque_std,
        factors=factors,
    )
    return camp, cp.draw_vehicles(camp)


def _without_execution_options(argv: list[str]) -> list[str]:
    out, skip = [], 0
    for a in argv:
        if skip:
            skip -= 1
            continue
        name = a.split("=", 1)[0]
        if name in EXECUTION_OPTIONS:
            skip = 0 if "=" in a else EXECUTION_OPTIONS[name]
            continue
        out.append(a)
    return out


def _design_options(items: list[str]) -> dict:
    """``KEY=VALUE`` strings -> ControlDesign fields (numbers, true/false), checked by name."""
    import dataclasses

    fields = {f.name for f in dataclasses.fields(ControlDesign)} - {"channels"}
    out: dict = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or key not in fields:
            raise ValueError(
                f"--design {it!r}: expected KEY=VALUE with KEY one of {sorted(fields)}"
            )
        low = val.strip().lower()
        if low in ("true", "false"):
            out[key] = low == "true"
        else:
            try:
                out[key] = float(val)
            except ValueError:
                out[key] = val
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="trirotor-sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=32, help="number of vehicles (default 32)")
    ap.add_argument("--seed", type=int, default=0, help="one seed reproduces the campaign")
    ap.add_argument("--preset", choices=("paper", "realistic"), default="paper")
    ap.add_argument(
        "--ts",
        type=float,
        default=None,
        help="control period [s] (default 0.2 for paper, 0.01 for realistic)",
    )
    ap.add_argument("--duration", type=float, default=5.0, help="flight time [s]")
    ap.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLERS,
        default=None,
        help="controller(s) to fly (repeatable; default all four)",
    )
    ap.add_argument(
        "--integral",
        action="store_true",
        help="integral action in the RST designs (fixed RST, F-Hybrid, adaptive RST: Hr = q - 1)",
    )
    ap.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a ControlDesign field for every controller, e.g. adapt_leak=0.5 (repeatable)",
    )
    ap.add_argument(
        "--torque-std",
        type=float,
        default=Spread.torque_std_nm,
        help="std of the constant disturbance torque per axis [N m] "
        f"(default {Spread.torque_std_nm}; 0 = none)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="directory for sweep.md, sweep.json, vehicles.csv and the finished chunks "
        "(a rerun into it resumes; default: print only)",
    )
    _campaign_options(ap)
    args = ap.parse_args(argv)
    if args.n < 1 or args.n > 10000:
        ap.error("--n must be in 1..10000")
    if not (args.duration > 0 and math.isfinite(args.duration)):
        ap.error("--duration must be > 0")
    ts = args.ts if args.ts is not None else (0.2 if args.preset == "paper" else 0.01)
    if not (ts > 0 and math.isfinite(ts)):
        ap.error("--ts must be > 0")
    if not (args.torque_std >= 0 and math.isfinite(args.torque_std)):
        ap.error("--torque-std must be >= 0")
    ctrls = args.controller or list(CONTROLLERS)
    try:
        dopts = _design_options(args.design)
    except ValueError as exc:
        ap.error(str(exc))
    if args.integral:
        dopts["integral"] = True
    t0 = time.perf_counter()
    spread = Spread(torque_std_nm=args.torque_std)
    from research import campaign as cp

    try:
        camp, fleet = _campaign(args, ts, ctrls, dopts)
        vehicles = cp.run(
            camp,
            fleet,
            workers=args.workers,
            scheduler=args.scheduler,
            chunk_size=args.chunk,
            out=args.out,
        )
    except cp.CampaignError as exc:
        ap.error(str(exc))
    except ValueError as exc:
        print(f"trirotor-sweep: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"trirotor-sweep: {exc}", file=sys.stderr)
        return 1
    summaries = {c: summary_of(vehicles[c]) for c in ctrls}
    draws, euler0, torque = fleet.draws, fleet.euler0, fleet.torque
    print(
        f"{camp.n} vehicles x {len(ctrls)} controllers in {time.perf_counter() - t0:.1f} s",
        file=sys.stderr,
    )
    cmd = "trirotor-sweep " + " ".join(
        _without_execution_options(argv if argv is not None else sys.argv[1:])
    )
    md = report_markdown(args.preset, camp.n, args.seed, ts, summaries, spread, dopts, cmd)
    print(md)
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "sweep.md").write_text(md)
            payload = {
                "preset": args.preset,
                "n": camp.n,
                "seed": args.seed,
                "ts_s": ts,
                "design_options": dopts,
                "command": cmd,
                "summary": summaries,
                "vehicles": vehicles,
                "draws": {k: v.tolist() for k, v in draws.items()},
                "euler0_rad": euler0.tolist(),
                "torque_nm": torque.tolist(),
            }
            if camp.factors:
                payload["design"] = fleet.design
            (args.out / "sweep.json").write_text(json.dumps(payload, indent=1))
            cp.write_table(args.out / "vehicles.csv", fleet, vehicles)
            write_settling_figure(
                vehicles,
                f"{camp.n} vehicles around the {args.preset} preset, seed {args.seed}, Ts {ts} s, "
                f"torque std {args.torque_std} N m" + (", integral" if args.integral else ""),
                args.out / "settling.png",
            )
        except OSError as exc:
            print(f"trirotor-sweep: cannot write to {args.out}: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
