"""Attitude-estimate quality in flight: truth vs estimate vs setpoint, in process (no sockets).

Prints, for the realistic preset at 100 Hz (noise-free and ``SIM_NOISE = 1`` seed 7):

* OFFBOARD 10 deg roll step (altitude hold, and direct thrust at MPC_THR_HOVER) after a
  take-off and hover in ALTCTL: time to 90 %, 2 % settling, overshoot of the true roll, and
  the largest / final truth-vs-estimate roll error;
* the same step with the vehicle's estimate replaced by the exact state (the estimator out of
  the loop) and with a freshly reset controller: which part of the path is slow; each step
  also prints F-Hybrid's roll DC gain T(1)/S(1) as adapted before the step (1 by design);
* a 20 m goto (AUTO.LOITER reposition at MPC_XY_CRUISE): largest pitch error, mean pitch error
  over the 3 s after braking, and the time from 1 m short of the target to within 0.1 m;
* a 10 s hover with noise: roll/pitch error rms.

Run: ``.venv/bin/python benchmarks/bench_estimator.py``
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control import Measurement
from autopilot.core import FlightMode
from autopilot.estimator import Estimate
from autopilot.geo import DEFAULT_HOME, Home
from autopilot.navigation.mission_items import MissionStore
from autopilot.navigation.params import register_params
from autopilot.navigation.vehicle_navigator import VehicleNavigator
from autopilot.parameters import ParamStore
from autopilot.sim_io import headless_flight
from autopilot.vehicle import ManualInput, OffboardTarget

HOME = Home(*DEFAULT_HOME)


class Flight:
    """A vehicle (with the navigator) on the runtime's schedule (autopilot.loop)."""

    def __init__(self, noise: bool, seed: int = 7) -> None:
        store = ParamStore()
        register_params(store)
        if noise:
            store.set("SIM_NOISE", 1)
        self.flight = headless_flight(seed=seed, noise=noise, store=store, home=HOME)
        self.sim = self.flight.bridge.sim
        self.v = self.flight.vehicle
        self.nav = VehicleNavigator(MissionStore(), store, HOME, self.v.notify, None)
        self.v.navigator = self.nav

    def run(self, seconds: float, inputs=None) -> None:
        self.flight.run(seconds, inputs)

    def exact_state(self) -> None:
        """Feed the controller the simulator's truth (the estimator keeps running aside)."""
        est, sim = self.v.estimator, self.sim
        update = est.update

        def exact(sens, dt, at_rest=False):
            update(sens, dt, at_rest)
            tr = sim.truth()
            return Estimate(
                tuple(tr.quaternion_wxyz),
                tuple(tr.euler_rad),
                tuple(tr.omega_body_rad_s),
                tuple(tr.position_ned_m),
                tuple(tr.velocity_ned_m_s),
                True,
            )

        est.update = exact

    def hover(self, ground_s: float = 0.2) -> None:
        """Sit disarmed for ``ground_s`` (the estimator's ground phase), arm, climb to 5 m."""
        v = self.v
        v.set_mode(FlightMode.ALTCTL)
        self.run(ground_s)
        assert v.arm().ok
        self.run(2.5, lambda t: v.set_manual_input(ManualInput(0, 0, 0, 1.0, t)))
        self.run(2.0, lambda t: v.set_manual_input(ManualInput(0, 0, 0, 0.5, t)))


def roll_step(
    noise: bool, thrust: bool, exact: bool = False, fresh: bool = False, ground_s: float = 0.2
) -> dict:
    f = Flight(noise)
    v = f.v
    if exact:
        f.exact_state()
    f.hover(ground_s)
    if fresh:
        tr = f.sim.truth()
        v.rebuild_controller()
        v.fc.reset(
            Measurement(tr.euler_rad, tr.omega_body_rad_s, tr.altitude_m, -tr.velocity_ned_m_s[2])
        )
    # F-Hybrid's roll loop DC gain T(1)/S(1) as adapted so far (1 at the design: the plant is
    # a double integrator, A(1) = 0): below 1 the step first stops short, then the MIT rule
    # raises T and the roll creeps in
    th = v.fc.controller.parameters()[0]
    a0 = float(np.sum(v.fc.controller.design.channels[0].A0))
    dc_gain = (th[5] + th[6]) * a0 / float(np.sum(th[2:5]))
    target = math.radians(10.0)
    thr = v.store["MPC_THR_HOVER"] if thrust else None
    rows = []

    def stream(t: float) -> None:
        v.set_offboard_target(OffboardTarget((target, 0.0, 0.0), thr, (None,) * 3, True, t))

    stream(f.flight.time_s)
    assert v.set_mode(FlightMode.OFFBOARD).ok
    t0 = f.flight.time_s

    def rec(t: float) -> None:
        stream(t)
        rows.append((t - t0, f.sim.truth().euler_rad[0], v.est.euler_rad[0]))

    f.run(8.0, rec)
    a = np.degrees(np.array(rows))
    t, tru, est = a[:, 0] / (180 / math.pi), a[:, 1], a[:, 2]
    out = np.nonzero(np.abs(tru - 10.0) > 0.2)[0]
    settle = float(t[out[-1] + 1]) if len(out) and out[-1] + 1 < len(t) else math.nan
    return {
        "roll_dc_gain": dc_gain,
        "t90_s": float(t[np.argmax(tru >= 9.0)]),
        "settle2pct_s": settle,
        "overshoot_deg": max(0.0, float(tru.max() - 10.0)),
        "err_max_deg": float(np.max(np.abs(tru - est))),
        "err_end_deg": float(np.mean(np.abs(tru - est)[t >= t[-1] - 1.0])),
    }


def goto(noise: bool, dist_m: float = 20.0) -> dict:
    f = Flight(noise, seed=1)
    v = f.v
    f.run(1.0)
    assert v.set_mode(FlightMode.AUTO_LOITER).ok and v.arm().ok
    v.nav_command(FlightMode.AUTO_TAKEOFF, lambda s: f.nav.takeoff(s, 10.0))
    for _ in range(400):
        f.run(0.05)
        if v.mode == FlightMode.AUTO_LOITER and -f.sim.truth().position_ned_m[2] > 9.5:
            break
    f.run(3.0)
    lat, lon, _ = HOME.ned_to_geodetic(dist_m, 0.0, 0.0)
    goto = dict(lat_deg=lat, lon_deg=lon, alt_m=math.nan, amsl=True, yaw_rad=math.nan)
    v.nav_command(FlightMode.AUTO_LOITER, lambda s: f.nav.reposition(s, **goto, speed_m_s=math.nan))
    t0 = f.flight.time_s
    rows = []

    def rec(t: float) -> None:
        tr = f.sim.truth()
        rows.append((t - t0, tr.euler_rad[1], v.est.euler_rad[1], tr.position_ned_m[0]))

    f.run(20.0, rec)
    a = np.array(rows)
    t, err, north = a[:, 0], np.degrees(a[:, 1] - a[:, 2]), a[:, 3]
    # braking ends when the vehicle first stops short of the target (velocity sign change)
    t_1m = float(t[np.argmax(north >= dist_m - 1.0)])
    t_01 = float(t[np.argmax(np.abs(north - dist_m) <= 0.1)])
    after = (t >= t_1m) & (t <= t_1m + 3.0)
    return {
        "pitch_err_max_deg": float(np.max(np.abs(err))),
        "pitch_err_after_brake_deg": float(np.mean(np.abs(err[after]))),
        "last_metre_s": t_01 - t_1m,
    }


def hover_noise(ground_s: float = 0.2) -> dict:
    f = Flight(True)
    f.hover(ground_s)
    v = f.v
    errs = []

    def rec(t: float) -> None:
        v.set_manual_input(ManualInput(0, 0, 0, 0.5, t))
        errs.append(np.asarray(f.sim.truth().euler_rad) - v.est.euler_rad)

    f.run(10.0, rec)
    e = np.degrees(np.array(errs))
    return {
        "roll_rms_deg": float(np.sqrt(np.mean(e[:, 0] ** 2))),
        "pitch_rms_deg": float(np.sqrt(np.mean(e[:, 1] ** 2))),
        "yaw_rms_deg": float(np.sqrt(np.mean(e[:, 2] ** 2))),
    }


def _show(label: str, d: dict) -> None:
    print(f"{label:58s} " + "  ".join(f"{k} {v:.3f}" for k, v in d.items()))


def main() -> None:
    for noise in (False, True):
        tag = "noise" if noise else "clean"
        _show(f"roll step 10 deg, alt hold, {tag}", roll_step(noise, False))
        _show(f"roll step 10 deg, direct thrust, {tag}", roll_step(noise, True))
    _show(
        "roll step 10 deg, alt hold, noise, armed after 2 s", roll_step(True, False, ground_s=2.0)
    )
    _show("roll step, alt hold, clean, EXACT state", roll_step(False, False, exact=True))
    _show("roll step, direct thrust, clean, EXACT state", roll_step(False, True, exact=True))
    _show(
        "roll step, alt hold, clean, EXACT state, fresh controller",
        roll_step(False, False, True, True),
    )
    for noise in (False, True):
        _show(f"goto 20 m, {'noise' if noise else 'clean'}", goto(noise))
    _show("hover 10 s, noise", hover_noise())
    _show("hover 10 s, noise, armed after 2 s", hover_noise(2.0))


if __name__ == "__main__":
    main()
