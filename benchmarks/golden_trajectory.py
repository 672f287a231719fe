"""Golden trajectories: a seeded in-process flight through the real runtime, recorded per tick.

    .venv/bin/python benchmarks/golden_trajectory.py record /tmp/golden    # write the .npy files
    .venv/bin/python benchmarks/golden_trajectory.py compare /tmp/golden   # bit-identical?

Speed work on the per-tick path (FlightControl, the simulator facade, the scheduler) must not
change a single bit of the flight. This script builds the real ``Runtime`` (vehicle,
estimator, FlightControl, Simulation, scheduler, telemetry to a discard port) with sensor noise
on, for both presets and both controllers, and flies: disarmed on the ground, arm in ALTCTL,
climb with the throttle stick, hover, roll/pitch/yaw stick inputs, then OFFBOARD with attitude
targets (altitude held), a body-rate target, direct thrust, and back to altitude hold. After
every control tick it records the kernel's full truth state vector plus the commands and the
estimate the controller saw. ``compare`` demands ``np.array_equal`` against the recording.
Prints, never asserts; the exit status is 1 if any run differs.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

RUNS = [(preset, ctrl) for preset in ("realistic", "paper") for ctrl in ("fhybrid", "arst")]
SEED = 11


def fly(preset: str, controller: str) -> tuple[np.ndarray, str]:
    """One scripted flight: one row per control tick (time, x, w_ref, alpha, thrust, estimate)
    and how it ended ("completed", or the error that stopped it: a flight that diverges is
    still a trajectory to reproduce bit for bit)."""
    from autopilot.config import build_config
    from autopilot.core import FlightMode
    from autopilot.runtime import Runtime
    from autopilot.vehicle import ManualInput, OffboardTarget

    cfg = build_config(
        {
            "out": ["udp:127.0.0.1:9"],
            "speedup": "max",
            "quiet": True,
            "preset": preset,
            "controller": controller,
            "seed": SEED,
            # telemetry on simulated time: with the default wall-clock cap, which frames go
            # out (and so where an out-of-range value fails to encode) depends on the machine
            "_params": {"SIM_NOISE": 1, "TEL_WALL_CAP": 0},
        }
    )
    rt = Runtime(cfg)
    v, sim, sch = rt.vehicle, rt.sim, rt.scheduler
    rows: list[np.ndarray] = []
    control = rt.control_task.fn

    def recorded(t_s: float) -> None:
        control(t_s)
        e = v.est
        rows.append(
            np.concatenate(
                (
                    [t_s],
                    sim.state_vector(),
                    np.asarray(v.w_ref, dtype=float),
                    [v.alpha_cmd, v.thrust_cmd_n],
                    e.euler_rad,
                    e.omega_body_rad_s,
                    e.position_ned_m,
                    e.velocity_ned_m_s,
                )
            )
        )

    rt.control_task.fn = recorded

    def run_to(t_s: float, manual: tuple[float, float, float, float] | None = None) -> None:
        # a fresh MANUAL_CONTROL every 50 ms of simulated time, as a joystick sends it
        while sch.time_s < t_s - 1e-9:
            if manual is not None:
                v.set_manual_input(ManualInput(*manual, time_s=sch.time_s))
            sch.run(until_s=min(t_s, sch.time_s + 0.05))

    def offboard(euler, thrust, rates, attitude_given, until_s) -> None:
        while sch.time_s < until_s - 1e-9:
            v.set_offboard_target(OffboardTarget(euler, thrust, rates, attitude_given, sch.time_s))
            sch.run(until_s=min(until_s, sch.time_s + 0.05))

    ending = "completed"
    try:
        run_to(2.0)  # disarmed at rest: the estimator learns its biases
        v.set_mode(FlightMode.ALTCTL)
        res = v.arm()
        if not res.ok:
            raise RuntimeError(f"{preset}/{controller}: arming refused: {res.text}")
        run_to(6.0, (0.0, 0.0, 0.0, 0.9))  # climb
        run_to(9.0, (0.0, 0.0, 0.0, 0.5))  # hold
        run_to(11.0, (0.4, 0.0, 0.0, 0.5))  # roll
        run_to(13.0, (0.0, -0.4, 0.3, 0.5))  # pitch and yaw rate
        run_to(15.0, (0.0, 0.0, 0.0, 0.5))
        d = math.radians
        offboard((0.0, 0.0, 0.0), None, (None, None, None), True, 15.5)
        res = v.set_mode(FlightMode.OFFBOARD)
        if not res.ok:
            raise RuntimeError(f"{preset}/{controller}: OFFBOARD refused: {res.text}")
        offboard((d(8), 0.0, 0.0), None, (None, None, None), True, 18.0)
        offboard((0.0, d(-6), d(30)), None, (None, None, None), True, 21.0)
        offboard((0.0, 0.0, 0.0), None, (d(5), 0.0, d(20)), False, 23.0)
        offboard((0.0, 0.0, 0.0), 0.55, (None, None, None), True, 25.0)  # direct thrust
        offboard((0.0, 0.0, 0.0), None, (None, None, None), True, 28.0)  # back to alt hold
    except (ValueError, OverflowError) as exc:
        ending = f"stopped at t = {sch.time_s:.3f} s: {type(exc).__name__}: {exc}"
    finally:
        rt.close()
    return np.array(rows), ending


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print(__doc__)
        return 2
    what, folder = argv[0], Path(argv[1])
    folder.mkdir(parents=True, exist_ok=True)
    bad = 0
    for preset, ctrl in RUNS:
        traj, ending = fly(preset, ctrl)
        path = folder / f"{preset}_{ctrl}.npy"
        end_path = path.with_suffix(".txt")
        if what == "record":
            np.save(path, traj)
            end_path.write_text(ending + "\n")
            print(f"{preset:9s} {ctrl:7s}: recorded {traj.shape[0]} ticks ({ending})")
            continue
        ref = np.load(path)
        ref_ending = end_path.read_text().strip()
        if ref.shape == traj.shape and np.array_equal(ref, traj) and ending == ref_ending:
            print(f"{preset:9s} {ctrl:7s}: bit-identical ({traj.shape[0]} ticks, {ending})")
            continue
        bad += 1
        if ending != ref_ending:
            print(f"{preset:9s} {ctrl:7s}: DIFFERENT ending {ending!r} vs {ref_ending!r}")
        n = min(ref.shape[0], traj.shape[0])
        if ref.shape[1] != traj.shape[1] or np.array_equal(ref[:n], traj[:n]):
            print(f"{preset:9s} {ctrl:7s}: DIFFERENT shape {traj.shape} vs {ref.shape}")
            continue
        ref, traj = ref[:n], traj[:n]
        diff = np.argwhere(ref != traj)
        tick, col = diff[0]
        print(
            f"{preset:9s} {ctrl:7s}: DIFFERENT from tick {tick} (t = {ref[tick, 0]:.3f} s), "
            f"column {col}: {traj[tick, col]!r} vs {ref[tick, col]!r}; "
            f"max |diff| {np.max(np.abs(ref - traj)):.3g}"
        )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
