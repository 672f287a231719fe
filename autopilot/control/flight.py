"""FlightControl: one control sample from a measurement and a setpoint to actuator commands.

The runtime calls :meth:`FlightControl.step` once per ``design.ts_s`` (100 Hz by default). It
runs the chosen four-channel controller (``fhybrid``, ``arst``, ``rst`` or ``pid``), adds the
tilt-compensated hover thrust to the altitude channel and allocates the result to rotor speeds
and the tail angle. It holds no clock: time advances one sample per call.

Decoupling (on by default): the per-axis design model is a decoupled double integrator, so the
rigid body's cross terms are cancelled by feedforward, ``tau = u + w x (I w) + w x h_rotors``
with ``h_rotors = sum Jr w_i d_i n_i`` from the last rotor and tail commands (the standard
inner-loop decoupling of multirotor attitude control), plus the pitch part of the torque that
tilting the tail exerts by turning rotor 3's angular momentum. Without it the yaw correction
pitches the craft (measured in docs/CONTROL.md).

Speed: the whole sample after input checking (controller kernel, tilt compensation,
feedforward, both allocations, servo model) is one numba call over one preallocated work array
(``_sample_fhybrid`` / ``_sample_arst``), bit-identical to the Python it replaced
(tests/control/test_flight_kernel.py keeps that as an oracle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control import kernels as K
from autopilot.control.allocation import SPIN, Geometry, allocate_kernel
from autopilot.control.controllers import make_controller
from autopilot.control.design import ControlDesign
from autopilot.control.pid import pid_step
from trirotor_jit import cached_njit

MIN_TILT_COS = 0.5
"""Tilt compensation 1/(cos phi cos theta) is capped at 2 (60 deg of combined tilt)."""
TWO_PI = 2.0 * math.pi

# FlightControl's constants and state for the compiled sample (flat arrays, named slots).
FP_HOVER = 0  # hover thrust m g [N]
FP_IX = 1  # design inertia Ix, Iy, Iz [kg m^2]
FP_JR = 4  # rotor inertia Jr [kg m^2]
FP_DECOUPLE = 5  # 1.0: decoupling feedforward on
FP_TAIL_GYRO_YAW = 6  # 1.0: cancel the tail-gyroscopic yaw torque too
FP_SERVO_DECAY = 7  # exp(-Ts / tau_servo)
FP_LAG_FRAC = 8  # weight of the servo's start angle in its mean over a sample
FP_TS = 9  # control period Ts [s]
FP_N = 10
FS_W_LAST = 0  # last rotor speed commands (3) [rad/s]
FS_ALPHA_LAST = 3  # last tail command [rad]
FS_ALPHA_NOW = 4  # servo model: tail angle at the start of the coming sample [rad]
FS_N = 5
# One work array holds them all, with the sample's scratch (fewer arguments to the compiled
# call: numba's dispatcher checks each one, ~40 ns apiece).
W_FP = 0
W_FS = W_FP + FP_N
W_G = W_FS + FS_N  # allocation geometry (Geometry.packed(), 5)
W_Y = W_G + 5  # measured outputs phi, theta, psi [rad], h [m]
W_UC = W_Y + 4  # references, same units
W_TQ = W_UC + 4  # body moments asked (L, M, N) [N m]
W_OUT = W_TQ + 3  # allocate_kernel's output (9)
W_CLIMB = W_OUT + 9  # climb rate [m/s, up] (written for the PID only, which uses it)
W_RATES = W_CLIMB + 1  # the PID's measured rates: Euler rates [rad/s] and climb [m/s]
W_N = W_RATES + 4
# The compiled sample's result: w_ref (3), alpha, torque (3), thrust, saturated.
R_W = 0
R_ALPHA = 3
R_TQ = 4
R_COL = 7
R_SAT = 8
R_N = 9


@cached_njit
def _finish_sample(u, fp, fs, g, y, tq, out, res, p, q, r, bypass, thrust_cmd):  # pragma: no cover
    """Everything after the controller: tilt-compensated collective, decoupling feedforward,
    allocation, the tail-gyroscopic correction and its second allocation, the servo model.
    ``u``: controller output (L, M, N [N m], dF [N]); ``y``: the measured outputs; ``p, q,
    r``: body rates [rad/s]; writes ``res`` (R_*). Same operations, in the same order, as the
    Python FlightControl.step they replace (results bit for bit)."""
    if bypass:
        col = thrust_cmd
    else:
        tilt = max(math.cos(y[0]) * math.cos(y[1]), MIN_TILT_COS)
        col = fp[FP_HOVER] / tilt + u[3]
    tq[0] = u[0]
    tq[1] = u[1]
    tq[2] = u[2]
    decouple = fp[FP_DECOUPLE] > 0.5
    jr = fp[FP_JR]
    if decouple:
        # w x (I w) + w x h_rotors (body FRD)
        ix = fp[FP_IX]
        iy = fp[FP_IX + 1]
        iz = fp[FP_IX + 2]
        tq[0] += (iz - iy) * q * r
        tq[1] += (ix - iz) * r * p
        tq[2] += (iy - ix) * p * q
        if jr > 0.0:
            w0 = fs[FS_W_LAST]
            w1 = fs[FS_W_LAST + 1]
            w2 = fs[FS_W_LAST + 2]
            sa = math.sin(fs[FS_ALPHA_LAST])
            ca = math.cos(fs[FS_ALPHA_LAST])
            hy = jr * w2 * SPIN[2] * sa
            hz = -jr * (SPIN[0] * w0 + SPIN[1] * w1 + SPIN[2] * w2 * ca)
            tq[0] += q * hz - r * hy
            tq[1] += -p * hz
            tq[2] += p * hy
    alpha_now = fs[FS_ALPHA_NOW]
    lag_frac = fp[FP_LAG_FRAC]
    decay = fp[FP_SERVO_DECAY]
    allocate_kernel(col, tq[0], tq[1], tq[2], g, alpha_now, lag_frac, out)
    if decouple and jr > 0.0:
        # Tilting the tail turns rotor 3's angular momentum: a torque -Jr w3 d3 alpha_dot
        # (cos a, sin a) on pitch and yaw. The pitch part is a cross-coupling onto an axis
        # the rotors actuate within the sample: cancel its mean over the coming sample
        # (from the servo model's motion under this command) and allocate again. The yaw
        # part is the tail's own response to its motion; "cancelling" it through the same
        # lagging servo arrives too late and measured worse (docs/CONTROL.md), so it is
        # left to the yaw loop unless tail_gyro_yaw is set.
        a_cmd = out[3]
        a_end = a_cmd + (alpha_now - a_cmd) * decay
        a_mid = 0.5 * (a_end + alpha_now)
        kick = jr * out[2] * SPIN[2] * (a_end - alpha_now) / fp[FP_TS]
        tq[1] += kick * math.cos(a_mid)
        if fp[FP_TAIL_GYRO_YAW] > 0.5:
            tq[2] += kick * math.sin(a_mid)
        allocate_kernel(col, tq[0], tq[1], tq[2], g, alpha_now, lag_frac, out)
    fs[FS_W_LAST] = out[0]
    fs[FS_W_LAST + 1] = out[1]
    fs[FS_W_LAST + 2] = out[2]
    fs[FS_ALPHA_LAST] = out[3]
    fs[FS_ALPHA_NOW] = out[3] + (alpha_now - out[3]) * decay
    res[R_W] = out[0]
    res[R_W + 1] = out[1]
    res[R_W + 2] = out[2]
    res[R_ALPHA] = out[3]
    res[R_TQ] = tq[0]
    res[R_TQ + 1] = tq[1]
    res[R_TQ + 2] = tq[2]
    res[R_COL] = col
    res[R_SAT] = out[4]


@cached_njit(inline="always")
def _stage_inputs(w, y0, y1, y2, y3, uc0, uc1, uc2, uc3):  # pragma: no cover - compiled
    """Write the measurement and reference into the work array; returns their views."""
    y = w[W_Y : W_Y + 4]
    uc = w[W_UC : W_UC + 4]
    y[0] = y0
    y[1] = y1
    y[2] = y2
    y[3] = y3
    uc[0] = uc0
    uc[1] = uc1
    uc[2] = uc2
    uc[3] = uc3
    return y, uc


@cached_njit
def _sample_fhybrid(
    cp,
    x,
    gains,
    cargs,
    gain,
    u,
    w,
    res,
    y0,
    y1,
    y2,
    y3,
    p,
    q,
    r,
    uc0,
    uc1,
    uc2,
    uc3,
    bypass,
    thrust_cmd,
):  # pragma: no cover - compiled
    """One FlightControl sample with the F-Hybrid controller (kernels.fhybrid_step), in one
    compiled call. ``cargs`` = (e0, e_step, d0, d_step, ts, alpha_n, radius, fuzzy_on) of
    fhybrid_step; ``w``: the work array (W_*). Returns False (nothing changed) if the
    controller refuses its input."""
    y, uc = _stage_inputs(w, y0, y1, y2, y3, uc0, uc1, uc2, uc3)
    ok = K.fhybrid_step(
        cp, x, y, uc, gains, cargs[0], cargs[1], cargs[2], cargs[3], cargs[4], cargs[5],
        cargs[6], cargs[7] > 0.5, gain, u,
    )  # fmt: skip
    if not ok:
        return False
    _finish_work(u, w, res, p, q, r, bypass, thrust_cmd)
    return True


@cached_njit
def _sample_arst(
    cp,
    x,
    gains,
    cargs,
    adapt,
    u,
    w,
    res,
    y0,
    y1,
    y2,
    y3,
    p,
    q,
    r,
    uc0,
    uc1,
    uc2,
    uc3,
    bypass,
    thrust_cmd,
):  # pragma: no cover - compiled
    """One FlightControl sample with the ARST controller (kernels.arst_step); ``cargs`` =
    (lam, dead_zone, trace_max, structured); ``gains`` is unused (F-Hybrid's fuzzy table)."""
    y, uc = _stage_inputs(w, y0, y1, y2, y3, uc0, uc1, uc2, uc3)
    if not K.arst_step(cp, x, y, uc, cargs[0], cargs[1], cargs[2], cargs[3] > 0.5, adapt, u):
        return False
    _finish_work(u, w, res, p, q, r, bypass, thrust_cmd)
    return True


@cached_njit
def _sample_pid(
    cp,
    x,
    gains,
    cargs,
    adapt,
    u,
    w,
    res,
    y0,
    y1,
    y2,
    y3,
    p,
    q,
    r,
    uc0,
    uc1,
    uc2,
    uc3,
    bypass,
    thrust_cmd,
):  # pragma: no cover - compiled
    """One FlightControl sample with the cascaded PID (pid.pid_step); ``cargs`` = (ts,). The
    gyro's body rates become Euler rates (the channels are Euler angles); the climb rate is
    read from the work array (W_CLIMB). ``gains`` and ``adapt`` are unused."""
    y, uc = _stage_inputs(w, y0, y1, y2, y3, uc0, uc1, uc2, uc3)
    rates = w[W_RATES : W_RATES + 4]
    sphi = math.sin(y0)
    cphi = math.cos(y0)
    cth = max(math.cos(y1), 1e-6)
    rates[0] = p + (q * sphi + r * cphi) * math.sin(y1) / cth
    rates[1] = q * cphi - r * sphi
    rates[2] = (q * sphi + r * cphi) / cth
    rates[3] = w[W_CLIMB]
    if not pid_step(cp, x, y, rates, True, uc, cargs[0], u):
        return False
    _finish_work(u, w, res, p, q, r, bypass, thrust_cmd)
    return True


@cached_njit(inline="always")
def _finish_work(u, w, res, p, q, r, bypass, thrust_cmd):  # pragma: no cover - compiled
    _finish_sample(
        u, w[W_FP : W_FP + FP_N], w[W_FS : W_FS + FS_N], w[W_G : W_G + 5], w[W_Y : W_Y + 4],
        w[W_TQ : W_TQ + 3], w[W_OUT : W_OUT + 9], res, p, q, r, bypass, thrust_cmd,
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class Measurement:
    """State estimate the controller sees. Euler ZYX [rad], body FRD rates [rad/s],
    altitude up-positive [m], climb rate up-positive [m/s]."""

    euler_rad: tuple[float, float, float] | np.ndarray
    omega_body_rad_s: tuple[float, float, float] | np.ndarray
    altitude_m: float
    climb_m_s: float


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What guidance or the pilot asks for.

    ``euler_rad``: roll, pitch, yaw targets [rad]. ``altitude_m``: height target [m, up]; None
    holds the last target (the current height on first use). ``thrust_n``: if given, the total
    thrust [N] is commanded directly and the altitude loop is bypassed. ``yaw_rate_rad_s``: if
    given, the yaw target integrates this rate and ``euler_rad[2]`` is ignored.
    """

    euler_rad: tuple[float, float, float] | np.ndarray
    altitude_m: float | None = None
    thrust_n: float | None = None
    yaw_rate_rad_s: float | None = None


@dataclass(frozen=True, slots=True)
class Actuation:
    """Commands for the simulator plus what produced them."""

    w_ref_rad_s: np.ndarray
    """Rotor speed commands (3) [rad/s]."""
    alpha_rad: float
    """Tail tilt command [rad]."""
    torque_nm: np.ndarray
    """Body moments (L, M, N) asked [N m]: controller output plus the decoupling
    feedforward, before saturation."""
    thrust_n: float
    """Total thrust asked [N, up-positive] (before saturation)."""
    saturated: bool


class FlightControl:
    """Attitude + altitude control and allocation, stepped once per ``design.ts_s``."""

    def __init__(
        self,
        design: ControlDesign,
        geometry: Geometry,
        controller: str = "fhybrid",
        decouple: bool = True,
        servo_split: bool = False,
        tail_gyro_yaw: bool = False,
    ):
        self.design = design
        self.geometry = geometry
        self.decouple = bool(decouple)
        self.tail_gyro_yaw = bool(tail_gyro_yaw)
        self._ts = float(design.ts_s)
        self.controller = make_controller(controller, design)
        w = np.zeros(W_N)
        self._w = w
        # views into the work array, for the Python side
        fp = w[W_FP : W_FP + FP_N]
        self._fs = w[W_FS : W_FS + FS_N]
        self._g = w[W_G : W_G + 5]
        self._g[:] = geometry.packed()
        self._y = w[W_Y : W_Y + 4]
        self._uc = w[W_UC : W_UC + 4]
        self._torque = w[W_TQ : W_TQ + 3]
        self._out = w[W_OUT : W_OUT + 9]
        hover_n = design.mass_kg * design.gravity_m_s2
        allocate_kernel(hover_n, 0.0, 0.0, 0.0, self._g, 0.0, 0.0, self._out)
        # Tail servo model (first order): its angle at the start of each sample, and the
        # weight of that angle in the mean over the sample.
        tau_s = geometry.servo_tau_s
        ts = design.ts_s
        servo_decay = math.exp(-ts / tau_s) if tau_s > 0.0 else 0.0
        lag = tau_s / ts * (1.0 - servo_decay) if tau_s > 0.0 else 0.0
        fp[FP_HOVER] = hover_n
        fp[FP_IX : FP_IX + 3] = [float(v) for v in design.inertia_kg_m2]
        fp[FP_JR] = geometry.rotor_inertia_kg_m2
        fp[FP_DECOUPLE] = 1.0 if self.decouple else 0.0
        fp[FP_TAIL_GYRO_YAW] = 1.0 if self.tail_gyro_yaw else 0.0
        fp[FP_SERVO_DECAY] = servo_decay
        # Splitting the thrust for the lagging servo's mean angle is an option (the default
        # is the commanded angle, as ArduPilot's AP_MotorsTri does); measured in
        # docs/CONTROL.md: about neutral over Monte-Carlo campaigns.
        fp[FP_LAG_FRAC] = lag if servo_split else 0.0
        fp[FP_TS] = ts
        self._fs[FS_W_LAST : FS_W_LAST + 3] = self._out[:3]
        self._fs[FS_ALPHA_LAST] = self._out[3]
        self._fs[FS_ALPHA_NOW] = self._out[3]
        # The compiled sample's leading arguments: the controller's arrays and constants
        # (all updated in place, never replaced), then the adaptation switch, then ours.
        c = self.controller
        if c.name in ("fhybrid", "rst"):
            self._kernel = _sample_fhybrid
            gains = c._args[0]
            cargs = [float(v) for v in c._args[1:8]] + [1.0 if c._args[8] else 0.0]
        elif c.name == "pid":
            self._kernel = _sample_pid
            gains = np.zeros((1, 1, 3))  # unused
            cargs = [float(design.ts_s)]
        else:
            self._kernel = _sample_arst
            gains = np.zeros((1, 1, 3))  # unused
            cargs = [float(v) for v in c._args[0:3]] + [1.0 if c._args[3] else 0.0]
        self._pre = (c._cp, c._x, gains, np.array(cargs))
        self._post = (c._u, w)
        self._started = False
        self._alt_sp: float | None = None
        self._psi_sp = 0.0
        self._bypass = False
        self.saturated_steps = 0
        self.steps = 0
        self._load_kernel()

    def _switch(self):
        """The controller's adaptation switch as its kernel takes it: F-Hybrid's MIT gain
        (0 while frozen), ARST's "adapt" flag."""
        c = self.controller
        return c._gain if self._kernel is _sample_fhybrid else not c.frozen

    def _load_kernel(self) -> None:
        """One sample on scratch copies of every state array (nothing here changes): loading
        the compiled kernel from numba's cache takes ~10 ms at its first call, which belongs
        in construction, not in the first control tick after arming."""
        cp, x, gains, cargs = self._pre
        u, w = self._post
        self._kernel(
            cp, x.copy(), gains, cargs, self._switch(), u.copy(), w.copy(), np.empty(R_N),
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0.0,
        )  # fmt: skip

    @property
    def name(self) -> str:
        return self.controller.name

    def reset(
        self, meas: Measurement, sp: Setpoint | None = None, alpha_rad: float | None = None
    ) -> None:
        """Start from ``meas`` at rest. The reference histories hold ``sp`` (attitude and
        altitude targets) if given, else the current attitude and height. ``alpha_rad``: the
        tail's angle now, if known (default: the hover trim)."""
        if alpha_rad is not None:
            if not math.isfinite(alpha_rad):
                raise ValueError(f"alpha_rad not finite: {alpha_rad}")
            self._fs[FS_ALPHA_NOW] = float(alpha_rad)
        y = self._measure(meas)
        uc0 = y.copy()
        if sp is not None:
            e = np.asarray(sp.euler_rad, dtype=float)
            if e.shape != (3,) or not np.all(np.isfinite(e)):
                raise ValueError(f"Setpoint.euler_rad must be 3 finite values, got {sp.euler_rad}")
            uc0[:3] = e
            if sp.altitude_m is not None:
                if not math.isfinite(sp.altitude_m):
                    raise ValueError(f"Setpoint.altitude_m not finite: {sp.altitude_m}")
                uc0[3] = sp.altitude_m
        uc0[2] = y[2] + math.remainder(uc0[2] - y[2], 2 * math.pi)  # yaw the short way
        self.controller.reset(y, uc0=uc0)
        self._alt_sp = float(uc0[3])
        self._psi_sp = math.remainder(float(uc0[2]), 2 * math.pi)
        self._started = True
        self._bypass = False

    def step(self, meas: Measurement, sp: Setpoint) -> Actuation:
        """One control sample. Raises ValueError on a non-finite measurement or setpoint; a
        refused sample changes nothing.

        The arithmetic runs in one compiled call (controller, tilt compensation, decoupling
        feedforward, both allocations, servo model); this method reads and checks the
        inputs, keeps the targets and builds the Actuation."""
        if not self._started:
            self.reset(meas)
        isfinite = math.isfinite
        e = meas.euler_rad
        y0 = float(e[0])
        y1 = float(e[1])
        y2 = float(e[2])
        y3 = float(meas.altitude_m)
        if not (isfinite(y0) and isfinite(y1) and isfinite(y2) and isfinite(y3)):
            raise ValueError(f"measurement not finite: euler={list(e)}, altitude={meas.altitude_m}")
        if self._kernel is _sample_pid:
            climb = float(meas.climb_m_s)
            if not isfinite(climb):
                raise ValueError(f"measurement not finite: climb={meas.climb_m_s}")
            self._w[W_CLIMB] = climb
        if self.decouple or self._kernel is _sample_pid:
            om = meas.omega_body_rad_s
            p = float(om[0])
            q = float(om[1])
            r = float(om[2])
            if not (isfinite(p) and isfinite(q) and isfinite(r)):
                raise ValueError(f"measurement not finite: omega={list(om)}")
        else:
            p = q = r = 0.0  # the rates only feed the decoupling (and the PID's rate loop)
        se = sp.euler_rad
        if len(se) != 3:
            raise ValueError(f"Setpoint.euler_rad needs 3 entries, got {len(se)}")
        uc0 = float(se[0])
        uc1 = float(se[1])
        rate = sp.yaw_rate_rad_s
        if rate is not None:
            rate = float(rate)
            if not isfinite(rate):
                raise ValueError(f"Setpoint.yaw_rate_rad_s not finite: {rate}")
            psi_sp = math.remainder(self._psi_sp + rate * self._ts, TWO_PI)
        else:
            psi_sp = float(se[2])
        thrust = sp.thrust_n
        bypass = thrust is not None
        alt_sp = self._alt_sp
        if bypass:
            thrust_cmd = float(thrust)
            if not (isfinite(thrust_cmd) and thrust_cmd >= 0.0):
                raise ValueError(f"Setpoint.thrust_n must be finite and >= 0, got {thrust_cmd}")
            uc3 = y3  # altitude loop idles on the current height
        else:
            thrust_cmd = 0.0
            if sp.altitude_m is not None:
                alt_sp = float(sp.altitude_m)
                if not isfinite(alt_sp):
                    raise ValueError(f"Setpoint.altitude_m not finite: {alt_sp}")
            elif alt_sp is None or self._bypass:
                alt_sp = y3
            uc3 = alt_sp
        if not (isfinite(uc0) and isfinite(uc1) and isfinite(psi_sp)):
            raise ValueError(f"Setpoint.euler_rad not finite: {list(se)}")
        if not bypass and self._bypass:
            # Coming back from direct thrust: restart the altitude loop from here.
            self.controller.reset_channel(3, y3, alt_sp)
        res = np.empty(R_N)
        ok = self._kernel(
            *self._pre, self._switch(), *self._post, res,
            y0, y1, y2, y3, p, q, r, uc0, uc1, psi_sp, uc3, bypass, thrust_cmd,
        )  # fmt: skip
        if not ok:
            raise ValueError(
                f"controller input not finite: y={[y0, y1, y2, y3]}, uc={[uc0, uc1, psi_sp, uc3]}"
            )
        self._psi_sp = psi_sp
        self._alt_sp = alt_sp
        self._bypass = bypass
        sat = res[R_SAT] > 0.5
        self.steps += 1
        if sat:
            self.saturated_steps += 1
        # positional: keywords cost a frozen dataclass 0.2 us more per sample
        return Actuation(
            res[R_W : R_W + 3],  # w_ref_rad_s
            float(res[R_ALPHA]),  # alpha_rad
            res[R_TQ : R_TQ + 3],  # torque_nm
            float(res[R_COL]),  # thrust_n
            bool(sat),  # saturated
        )

    def freeze_adaptation(self, frozen: bool) -> None:
        """Stop or resume adaptation (MIT rule or RLS) without touching the control law. Freeze
        it while the vehicle sits on the ground or idles: the plant is then not the flying
        vehicle, and adapting to it would detune the controller for take-off."""
        self.controller.freeze(frozen)

    @property
    def psi_sp_rad(self) -> float:
        """The yaw target the controller holds now [rad] (a yaw-rate setpoint integrates it).
        The same value as ``internals()["psi_sp_rad"]``, without building the other ~50."""
        return float(self._psi_sp)

    def internals(self) -> dict[str, float]:
        """Controller internals plus targets and saturation counters."""
        d = self.controller.internals()
        d["alt_sp_m"] = float(self._alt_sp) if self._alt_sp is not None else math.nan
        d["psi_sp_rad"] = float(self._psi_sp)
        d["saturated_steps"] = float(self.saturated_steps)
        d["steps"] = float(self.steps)
        d["adaptation_frozen"] = 1.0 if self.controller.frozen else 0.0
        return d

    def _measure(self, meas: Measurement) -> np.ndarray:
        y = self._y
        e = meas.euler_rad
        y[0] = e[0]
        y[1] = e[1]
        y[2] = e[2]
        y[3] = meas.altitude_m
        if not (
            math.isfinite(y[0])
            and math.isfinite(y[1])
            and math.isfinite(y[2])
            and math.isfinite(y[3])
        ):
            raise ValueError(f"measurement not finite: euler={list(e)}, altitude={meas.altitude_m}")
        return y
