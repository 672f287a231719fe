"""BatchFlightControl: N FlightControl instances stacked into arrays, one compiled call per tick.

Monte-Carlo campaigns (research.sweep) fly hundreds of vehicles with the same controller
design. Stepping a FlightControl per vehicle costs a compiled call plus Python checks and an
Actuation per vehicle per sample; here every vehicle's state is one row of 2-D (or 3-D) arrays
and one compiled call per sample loops over the rows, running for each the very sample kernel
FlightControl runs (``flight._sample_fhybrid`` / ``_sample_arst`` / ``_sample_pid``: the same
arithmetic, so every row is bit-identical to a FlightControl given the same inputs; tested in
tests/control/test_batch_flight.py).

Refusal: a row whose measurement is not finite, or whose sample the kernel refuses, is marked
dead (``alive[i]`` False) and never stepped again, which is what a FlightControl's ValueError
meant to the sweep. A dead row's commands are zero rotor speed and its last tail command.

The batch shares one setpoint between its vehicles (attitude and altitude targets, or
``altitude_m=None`` to hold each vehicle's last target); direct thrust (``thrust_n``) and yaw
rate (``yaw_rate_rad_s``) setpoints are refused here (FlightControl has them), and so is a
per-vehicle ``alpha_rad`` at reset. Adaptation is frozen or resumed for every vehicle at once.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.allocation import Geometry
from autopilot.control.design import ControlDesign
from autopilot.control.flight import (
    R_ALPHA,
    R_N,
    R_SAT,
    R_W,
    W_CLIMB,
    FlightControl,
    Measurement,
    Setpoint,
    _sample_arst,
    _sample_fhybrid,
    _sample_pid,
)
from trirotor_jit import cached_njit


@cached_njit(inline="always")
def _row_finite(y, om, climb, i, need_rates, need_climb):  # pragma: no cover - compiled
    """FlightControl.step's input checks for row ``i``: the outputs, the climb rate (PID) and
    the body rates (when the decoupling or the PID uses them) must be finite."""
    for j in range(4):
        if not math.isfinite(y[i, j]):
            return False
    if need_climb and not math.isfinite(climb[i]):
        return False
    if need_rates:
        for j in range(3):
            if not math.isfinite(om[i, j]):
                return False
    return True


@cached_njit
def batch_fhybrid(
    cp, xs, gains, cargs, gain, us, ws, res, y, om, climb, uc, alive, need_rates
):  # pragma: no cover - compiled
    """One sample of every alive row with ``flight._sample_fhybrid`` (F-Hybrid, fixed RST).
    ``xs`` (n, 4, FX_NX), ``us`` (n, 4), ``ws`` (n, W_N), ``res`` (n, R_N): the rows' state,
    output, work and result arrays; ``y`` (n, 4), ``om`` (n, 3), ``climb`` (n,), ``uc`` (n, 4):
    the measurements and references. A refused row gets ``alive[i] = False`` (its state and
    result row unchanged)."""
    for i in range(xs.shape[0]):
        if not alive[i]:
            continue
        if not _row_finite(y, om, climb, i, need_rates, False):
            alive[i] = False
            continue
        if need_rates:
            p = om[i, 0]
            q = om[i, 1]
            r = om[i, 2]
        else:
            p = q = r = 0.0
        ok = _sample_fhybrid(
            cp, xs[i], gains, cargs, gain, us[i], ws[i], res[i], y[i, 0], y[i, 1], y[i, 2],
            y[i, 3], p, q, r, uc[i, 0], uc[i, 1], uc[i, 2], uc[i, 3], False, 0.0,
        )  # fmt: skip
        if not ok:
            alive[i] = False


@cached_njit
def batch_arst(
    cp, xs, gains, cargs, adapt, us, ws, res, y, om, climb, uc, alive, need_rates
):  # pragma: no cover - compiled
    """:func:`batch_fhybrid` with ``flight._sample_arst`` (the adaptive RST)."""
    for i in range(xs.shape[0]):
        if not alive[i]:
            continue
        if not _row_finite(y, om, climb, i, need_rates, False):
            alive[i] = False
            continue
        if need_rates:
            p = om[i, 0]
            q = om[i, 1]
            r = om[i, 2]
        else:
            p = q = r = 0.0
        ok = _sample_arst(
            cp, xs[i], gains, cargs, adapt, us[i], ws[i], res[i], y[i, 0], y[i, 1], y[i, 2],
            y[i, 3], p, q, r, uc[i, 0], uc[i, 1], uc[i, 2], uc[i, 3], False, 0.0,
        )  # fmt: skip
        if not ok:
            alive[i] = False


@cached_njit
def batch_pid(
    cp, xs, gains, cargs, adapt, us, ws, res, y, om, climb, uc, alive, need_rates
):  # pragma: no cover - compiled
    """:func:`batch_fhybrid` with ``flight._sample_pid`` (the cascaded PID: it always takes
    the body rates and the climb rate, which goes into the row's work array first)."""
    for i in range(xs.shape[0]):
        if not alive[i]:
            continue
        if not _row_finite(y, om, climb, i, True, True):
            alive[i] = False
            continue
        ws[i, W_CLIMB] = climb[i]
        ok = _sample_pid(
            cp, xs[i], gains, cargs, adapt, us[i], ws[i], res[i], y[i, 0], y[i, 1], y[i, 2],
            y[i, 3], om[i, 0], om[i, 1], om[i, 2], uc[i, 0], uc[i, 1], uc[i, 2], uc[i, 3],
            False, 0.0,
        )  # fmt: skip
        if not ok:
            alive[i] = False


_BATCH = {_sample_fhybrid: batch_fhybrid, _sample_arst: batch_arst, _sample_pid: batch_pid}


class BatchFlightControl:
    """``n`` vehicles' FlightControl (same design, geometry and options), stepped together.

    :meth:`reset` and :meth:`step` take arrays with one row per vehicle: Euler angles (n, 3)
    [rad], body rates (n, 3) [rad/s], altitude (n,) [m, up], climb rate (n,) [m/s, up]."""

    def __init__(
        self,
        design: ControlDesign,
        geometry: Geometry,
        n: int,
        controller: str = "fhybrid",
        decouple: bool = True,
        servo_split: bool = False,
        tail_gyro_yaw: bool = False,
    ):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n: expected a positive integer, got {n!r}")
        self.n = int(n)
        # One FlightControl holds the constants and builds each row's state at reset (its
        # own reset, so a row starts exactly as a FlightControl would); it never steps.
        self._fc = FlightControl(
            design,
            geometry,
            controller=controller,
            decouple=decouple,
            servo_split=servo_split,
            tail_gyro_yaw=tail_gyro_yaw,
        )
        fc = self._fc
        self._kernel = _BATCH[fc._kernel]
        self._need_rates = bool(fc.decouple or fc._kernel is _sample_pid)
        self._w0 = fc._w.copy()
        c = fc.controller
        self._cp, _, self._gains, self._cargs = fc._pre
        self._xs = np.repeat(c._x[np.newaxis], self.n, axis=0)
        self._us = np.repeat(c._u[np.newaxis], self.n, axis=0)
        self._ws = np.repeat(self._w0[np.newaxis], self.n, axis=0)
        self._res = np.zeros((self.n, R_N))
        self._uc = np.zeros((self.n, 4))
        self._y = np.zeros((self.n, 4))
        self._alt_sp = np.zeros(self.n)
        self.alive = np.ones(self.n, dtype=bool)
        """False for a vehicle whose sample was refused (it is never stepped again)."""
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.saturated_steps = np.zeros(self.n, dtype=np.int64)
        self._started = False

    @property
    def name(self) -> str:
        return self._fc.name

    def freeze_adaptation(self, frozen: bool) -> None:
        """Stop or resume adaptation for every vehicle (FlightControl.freeze_adaptation)."""
        self._fc.freeze_adaptation(frozen)

    def reset(self, euler_rad, omega_body_rad_s, altitude_m, climb_m_s, sp=None) -> None:
        """Start every vehicle from its measurement at rest, as FlightControl.reset does
        (``sp``: one Setpoint for all, or None for each vehicle's current attitude and
        height). Every vehicle is alive again. Raises ValueError (nothing changed) if a
        measurement or the setpoint is not finite."""
        e, om, h, cl = self._inputs(euler_rad, omega_body_rad_s, altitude_m, climb_m_s)
        fc, ctl = self._fc, self._fc.controller
        xs, us, ws, alt = self._xs.copy(), self._us.copy(), self._ws.copy(), self._alt_sp.copy()
        for i in range(self.n):
            fc._w[:] = self._w0
            try:
                fc.reset(Measurement(e[i], om[i], float(h[i]), float(cl[i])), sp=sp)
            except ValueError as exc:
                raise ValueError(f"vehicle {i}: {exc}") from None
            xs[i] = ctl._x
            us[i] = ctl._u
            ws[i] = fc._w
            alt[i] = fc._alt_sp
        self._xs, self._us, self._ws, self._alt_sp = xs, us, ws, alt
        self._res[:] = 0.0
        self.alive[:] = True
        self.steps[:] = 0
        self.saturated_steps[:] = 0
        self._started = True

    def step(self, euler_rad, omega_body_rad_s, altitude_m, climb_m_s, sp: Setpoint) -> np.ndarray:
        """One control sample of every alive vehicle, in one compiled call. Returns the
        rows stepped this sample (bool, n); a vehicle refused now or before is not among
        them and is dead (:attr:`alive`). Commands: :meth:`rotor_commands`."""
        if sp.thrust_n is not None or sp.yaw_rate_rad_s is not None:
            raise ValueError("BatchFlightControl takes attitude and altitude setpoints only")
        se = sp.euler_rad
        if len(se) != 3:
            raise ValueError(f"Setpoint.euler_rad needs 3 entries, got {len(se)}")
        uc0, uc1, uc2 = float(se[0]), float(se[1]), float(se[2])
        if not (math.isfinite(uc0) and math.isfinite(uc1) and math.isfinite(uc2)):
            raise ValueError(f"Setpoint.euler_rad not finite: {list(se)}")
        if sp.altitude_m is not None:
            alt_sp = float(sp.altitude_m)
            if not math.isfinite(alt_sp):
                raise ValueError(f"Setpoint.altitude_m not finite: {alt_sp}")
        e, om, h, cl = self._inputs(euler_rad, omega_body_rad_s, altitude_m, climb_m_s)
        if not self._started:
            self.reset(e, om, h, cl)
        if sp.altitude_m is not None:
            self._alt_sp[self.alive] = alt_sp
        y = self._y
        y[:, :3] = e
        y[:, 3] = h
        uc = self._uc
        uc[:, 0] = uc0
        uc[:, 1] = uc1
        uc[:, 2] = uc2
        uc[:, 3] = self._alt_sp
        before = self.alive.copy()
        self._kernel(
            self._cp, self._xs, self._gains, self._cargs, self._fc._switch(), self._us,
            self._ws, self._res, y, om, cl, uc, self.alive, self._need_rates,
        )  # fmt: skip
        stepped = before & self.alive
        self.steps += stepped
        self.saturated_steps += stepped & (self._res[:, R_SAT] > 0.5)
        return stepped

    def rotor_commands(self, w_ref_rad_s: np.ndarray, alpha_rad: np.ndarray) -> None:
        """Write the last sample's commands into ``w_ref_rad_s`` (n, 3) [rad/s] and
        ``alpha_rad`` (n,) [rad]: each alive vehicle's, zero rotor speed for a dead one (its
        tail command is left as it was: a dead vehicle's last)."""
        a = self.alive
        w_ref_rad_s[a] = self._res[a, R_W : R_W + 3]
        w_ref_rad_s[~a] = 0.0
        alpha_rad[a] = self._res[a, R_ALPHA]

    def results(self) -> np.ndarray:
        """A copy of the last sample's result rows (n, R_N; flight.R_* columns: rotor speeds,
        tail, torque, thrust, saturated); a dead vehicle's row is its last sample's."""
        return self._res.copy()

    def _inputs(self, euler_rad, omega_body_rad_s, altitude_m, climb_m_s):
        n = self.n
        e = np.ascontiguousarray(euler_rad, dtype=float)
        om = np.ascontiguousarray(omega_body_rad_s, dtype=float)
        h = np.ascontiguousarray(altitude_m, dtype=float)
        cl = np.ascontiguousarray(climb_m_s, dtype=float)
        if e.shape != (n, 3) or om.shape != (n, 3) or h.shape != (n,) or cl.shape != (n,):
            raise ValueError(
                f"expected euler_rad and omega_body_rad_s of shape ({n}, 3), altitude_m and "
                f"climb_m_s of shape ({n},); got {e.shape}, {om.shape}, {h.shape}, {cl.shape}"
            )
        return e, om, h, cl
