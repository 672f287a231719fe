"""Named design parameters and the nominal RST design of each channel (CONTROL_SPEC §2).

Four channels share one structure: roll ``phi``, pitch ``theta``, yaw ``psi`` (input torque
[N m], output angle [rad]) and altitude ``h`` (input thrust change [N], up-positive, output
height [m], up-positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from autopilot.control.polynomials import (
    DesignError,
    closed_loop_poles,
    desired_polynomials,
    literal_axis_model,
    pmul,
    solve_diophantine_fixed,
    zoh_axis_model,
)

CHANNELS = ("phi", "theta", "psi", "h")
Model = Literal["zoh", "paper_literal"]

INTEGRAL_OBSERVER_DEADBEAT_RAD_S = 3.0
"""Observer pair of the integral design when the plain design's observer is deadbeat (A0 = q,
Ts >= 0.1 s): A0 = (q - e^{-3 Ts})^2. Squaring the deadbeat A0 (q^2) left the paper preset's
roll loop at Ms 3.88, PM 18 deg, GM 2.8 dB and unstable on the uncertainty set's vertex plants
(closed-loop radius 1.146): 59/64 Monte-Carlo vehicles oscillated. Slow auxiliary poles are
Landau's robustification. At 3 rad/s: roll Ms 2.50, PM 26.5 deg, GM 5.4 dB, worst vertex
radius 0.868 (yaw 2.61, 25.6 deg, 5.0 dB, 0.918); 2 rad/s matches the plain design's Ms (2.22)
but rejects a torque slower (paper campaign: e_ss median 0.008 against 0.001 deg, settling
median 3.3 against 2.35 s). docs/CONTROL.md, "Integral action at Ts = 0.2 s"."""


@dataclass(frozen=True)
class ChannelDesign:
    """Design of one channel: model, desired poles and the resulting nominal RST.

    Polynomials are in ``q``, highest power first. ``T = (t0 q + t1) A0``. ``R = Hr R'``
    with the fixed part ``Hr`` (``[1]``, or ``q - 1`` for integral action) and the free,
    monic ``R' = q^2 + r0 q + r1``; deg R = deg S = deg T.
    """

    name: str
    gain_k: float
    """Plant gain K = 1/I [1/(kg m^2)] or 1/m [1/kg]."""
    A: np.ndarray
    B: np.ndarray
    Am: np.ndarray
    A0: np.ndarray
    R: np.ndarray
    S: np.ndarray
    t0: float
    t1: float
    Hr: np.ndarray = field(default_factory=lambda: np.ones(1))
    """Fixed factor of R: ``[1]`` (none) or ``[1, -1]`` (integral action, a pole at z = 1)."""

    @property
    def integral(self) -> bool:
        return self.Hr.shape[0] > 1

    @property
    def Rp(self) -> np.ndarray:
        """The free, monic part ``R' = q^2 + r0 q + r1`` of ``R = Hr R'``."""
        if not self.integral:
            return self.R
        return np.polydiv(self.R, self.Hr)[0]

    @property
    def Ac(self) -> np.ndarray:
        """Designed characteristic polynomial ``A0 Am`` (deg 5)."""
        return pmul(self.A0, self.Am)

    @property
    def T(self) -> np.ndarray:
        return pmul([self.t0, self.t1], self.A0)

    @property
    def theta(self) -> np.ndarray:
        """Nominal adaptive parameter vector ``(r0, r1, s0, .., s_n, t0, t1)`` (r0, r1 of R';
        n = 2, or 3 with integral action)."""
        rp = self.Rp
        return np.array([rp[1], rp[2], *self.S, self.t0, self.t1])

    @property
    def theta_names(self) -> tuple[str, ...]:
        ns = self.S.shape[0]
        return ("r0", "r1", *(f"s{i}" for i in range(ns)), "t0", "t1")

    def poles(self) -> np.ndarray:
        return closed_loop_poles(self.A, self.B, self.R, self.S)


def design_channel(
    name: str,
    gain_k: float,
    tau_m_s: float,
    ts_s: float,
    poles_rad_s: tuple[float, ...],
    observer_rad_s: float | None,
    model: Model = "zoh",
    integral: bool = False,
    integral_observer_rad_s: float | None = None,
) -> ChannelDesign:
    """Pole-placement RST for one channel (Diophantine via the Sylvester system).

    ``integral``: put the fixed factor ``Hr = q - 1`` in R (integral action: zero steady error
    under a constant input disturbance). The closed loop gains one pole, placed on the observer:
    ``A0 = (q - e^{-p0 Ts})^2`` with ``p0 = integral_observer_rad_s``, by default the plain
    design's observer pole squared (100-400 Hz: 50 rad/s) or, when that is deadbeat (A0 = q),
    :data:`INTEGRAL_OBSERVER_DEADBEAT_RAD_S`. The observer cancels in ``y/uc = B (t0 q + t1) /
    Am``, so the reference model is the same as without it."""
    if model == "zoh":
        A, B = zoh_axis_model(gain_k, tau_m_s, ts_s)
    elif model == "paper_literal":
        A, B = literal_axis_model(gain_k, ts_s)
    else:
        raise DesignError(f"unknown design model {model!r} (use 'zoh' or 'paper_literal')")
    Am, A0 = desired_polynomials(poles_rad_s, observer_rad_s, ts_s)
    Hr = np.array([1.0, -1.0]) if integral else np.ones(1)
    if integral:
        p0 = integral_observer_rad_s
        if p0 is None:
            p0 = INTEGRAL_OBSERVER_DEADBEAT_RAD_S if observer_rad_s is None else observer_rad_s
        if not (math.isfinite(p0) and p0 > 0.0):
            raise DesignError(f"integral_observer_rad_s must be finite and > 0, got {p0!r}")
        A0 = np.poly([math.exp(-p0 * ts_s)] * 2)
    R, S, _ = solve_diophantine_fixed(A, B, pmul(A0, Am), Hr)
    b1 = float(np.sum(B))
    if abs(b1) < 1e-300:
        raise DesignError(f"{name}: B(1) = 0, no DC gain to track with")
    t0 = float(np.sum(Am)) / b1  # unit DC gain of y/uc = B (t0 q + t1) / Am
    return ChannelDesign(name, float(gain_k), A, B, Am, A0, R, S, t0, 0.0, Hr)


@dataclass(frozen=True)
class ControlDesign:
    """Everything the controllers need, with the reasons for the defaults in CONTROL_SPEC §2-3.

    Build it with :meth:`from_vehicle` (or :meth:`from_sim_params`); the channels are designed
    at construction and ``channels[i]`` follows :data:`CHANNELS`.
    """

    ts_s: float
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    tau_m_s: float
    """Actuator lag of roll, pitch and altitude: the rotor-speed (motor + ESC) time constant."""
    poles_rad_s: tuple[float, float, float, float]
    observer_rad_s: float | None
    model: Model = "zoh"
    tau_yaw_s: float | None = None
    """Actuator lag of the yaw channel: yaw torque comes from the tail tilt, so the servo time
    constant; None = tau_m_s (CONTROL_SPEC's single tau)."""
    gravity_m_s2: float = 9.80665
    integral: bool = False
    """Integral action: the fixed part ``Hr = q - 1`` in R (Landau's standard practice), for
    the fixed RST and F-Hybrid; zero steady-state error under a constant torque."""
    integral_observer_rad_s: float | None = None
    """Observer pair of the integral design, A0 = (q - e^{-p0 Ts})^2 [rad/s]; None = the plain
    design's observer pole, or INTEGRAL_OBSERVER_DEADBEAT_RAD_S if that is deadbeat."""
    # MIT rule (F-Hybrid)
    adapt_gain: float = 1.0
    """g0: base MIT adaptation gain; the fuzzy supervisor scales it by G/G_nominal."""
    adapt_norm: float = 1e-4
    """alpha_n of the normalised update ``phi / (alpha_n + phi' phi)``."""
    adapt_metric: Literal["plain", "relative"] = "plain"
    """MIT step metric: "plain" = CONTROL_SPEC's coefficient-wise normalised gradient;
    "relative" = the gradient in relative coordinates (Gamma_i scaled by theta_nom_i^2)."""
    adapt_band: float = 0.5
    """Projection: each coefficient stays within +-adapt_band * |nominal|."""
    stability_radius: float | None = None
    """Projection rejects a step whose design closed loop has a root with modulus >= this;
    None = 0.95 at Ts >= 0.05 s, else 0.995 (CONTROL_SPEC §2)."""
    adapt_leak: float = 0.5
    """sigma-modification (Ioannou & Sun): leakage of theta toward the nominal design at this
    rate [1/s] (a 2 s return time: bounded parameters under a bounded disturbance, where
    plain MIT drifts); 0 = off (CONTROL_SPEC's plain MIT)."""
    adapt_dead_zone: float = 0.0021
    """Dead zone on the model-following error |y - ym| of the attitude channels [rad]: no
    adaptation while the error is within it; 0 = off. Default: 3 sigma + |mean| of the
    estimator's attitude error in the noisy "sensors" scenario, worst axis (pitch: 3 x 0.022 +
    0.054 = 0.12 deg; docs/CONTROL.md)."""
    adapt_dead_zone_alt_m: float = 0.0
    """The same for the altitude channel [m]."""
    adapt_robust: bool = True
    """Robust projection: refuse a step unless the closed loop is also stable with every
    vertex plant of the uncertainty set (gain x robust_gain_range, lag x robust_lag_range),
    not only with the design model."""
    robust_gain_range: tuple[float, float] = (0.7, 1.45)
    """Plant-gain factors of the vertex plants (1/I for inertia x[0.7, 1.3], 1/m for mass
    x[0.8, 1.2]: the Monte-Carlo spread)."""
    robust_lag_range: tuple[float, float] = (0.5, 2.0)
    """Actuator-lag factors of the vertex plants (rotor lag x[0.5, 2]: the Monte-Carlo spread)."""
    fuzzy: Literal["rates", "off", "terms"] = "rates"
    """"rates": G_R, G_S, G_T scale the adaptation rates (CONTROL_SPEC §2); "off": plain MIT;
    "terms": the literal Eqs (17)-(19) ablation, the gains also multiply P, I and D terms of
    e = uc - y added to the RST law (gains of autopilot.control.pid.pid_gains, as an angle
    PID: kp = k1, ki = k1 p/4, kd = k2, times 1/K), on top of the rate scaling."""
    # Adaptive RST baseline (ref [20] as an indirect STR)
    rls_forgetting: float = 0.99
    rls_prior: Literal["uncertainty", "scalar"] = "uncertainty"
    """RLS prior covariance P0. "uncertainty" (the stated principle): P0 = diag(sigma_i^2) with
    sigma_i the largest deviation of coefficient i of (A, B) over the vertex plants of the
    stated uncertainty set (robust_gain_range x robust_lag_range), i.e. the prior says what
    the designer knows; "scalar": P0 = rls_p0 I (CONTROL_SPEC §3's 100 I)."""
    rls_p0: float = 100.0
    rls_dead_zone: float = 1e-7
    rls_trace_max: float = 1e4
    rls_structured: bool = False
    """True: A is fixed to the design A and only B is estimated."""
    channels: tuple[ChannelDesign, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        _finite_positive("ts_s", self.ts_s)
        _finite_positive("mass_kg", self.mass_kg)
        _finite_positive("tau_m_s", self.tau_m_s)
        if len(self.inertia_kg_m2) != 3:
            raise DesignError("inertia_kg_m2 must have three entries (Ixx, Iyy, Izz)")
        for i, v in enumerate(self.inertia_kg_m2):
            _finite_positive(f"inertia_kg_m2[{i}]", v)
        if not (0.0 < self.adapt_gain <= 50.0 and math.isfinite(self.adapt_gain)):
            raise DesignError(f"adapt_gain must be in (0, 50], got {self.adapt_gain!r}")
        if not (0.0 < self.rls_forgetting <= 1.0):
            raise DesignError(f"rls_forgetting must be in (0, 1], got {self.rls_forgetting!r}")
        if self.rls_prior not in ("uncertainty", "scalar"):
            raise DesignError(
                f"rls_prior must be 'uncertainty' or 'scalar', got {self.rls_prior!r}"
            )
        if not (0.0 < self.adapt_band < 1.0):
            raise DesignError(f"adapt_band must be in (0, 1), got {self.adapt_band!r}")
        if self.adapt_metric not in ("plain", "relative"):
            raise DesignError(
                f"adapt_metric must be 'plain' or 'relative', got {self.adapt_metric!r}"
            )
        if self.fuzzy not in ("rates", "off", "terms"):
            raise DesignError(f"fuzzy must be 'rates', 'off' or 'terms', got {self.fuzzy!r}")
        if not (math.isfinite(self.adapt_leak) and self.adapt_leak >= 0.0):
            raise DesignError(f"adapt_leak must be >= 0, got {self.adapt_leak!r}")
        for nm in ("adapt_dead_zone", "adapt_dead_zone_alt_m"):
            v = getattr(self, nm)
            if not (math.isfinite(v) and v >= 0.0):
                raise DesignError(f"{nm} must be >= 0, got {v!r}")
        for nm in ("robust_gain_range", "robust_lag_range"):
            lo, hi = getattr(self, nm)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= 1.0 <= hi):
                raise DesignError(f"{nm} must be (lo <= 1 <= hi), positive, got {(lo, hi)!r}")
        radius = self.radius
        if not (0.0 < radius <= 1.0):
            raise DesignError(f"stability_radius must be in (0, 1], got {radius!r}")
        gains = (
            1.0 / self.inertia_kg_m2[0],
            1.0 / self.inertia_kg_m2[1],
            1.0 / self.inertia_kg_m2[2],
            1.0 / self.mass_kg,
        )
        if self.tau_yaw_s is not None:
            _finite_positive("tau_yaw_s", self.tau_yaw_s)
        taus = (self.tau_m_s, self.tau_m_s, self.tau_yaw, self.tau_m_s)
        chans = tuple(
            design_channel(
                n,
                k,
                tau,
                self.ts_s,
                self.poles_rad_s,
                self.observer_rad_s,
                self.model,
                self.integral,
                self.integral_observer_rad_s,
            )
            for n, k, tau in zip(CHANNELS, gains, taus, strict=True)
        )
        for ch in chans:
            rmax = float(np.max(np.abs(ch.poles())))
            if not rmax < radius:
                raise DesignError(
                    f"{ch.name}: designed poles reach |z| = {rmax:.3f} >= stability radius {radius}"
                )
        object.__setattr__(self, "channels", chans)

    @property
    def tau_yaw(self) -> float:
        """The yaw channel's actuator lag in force [s]."""
        return self.tau_m_s if self.tau_yaw_s is None else float(self.tau_yaw_s)

    @property
    def radius(self) -> float:
        """The stability radius in force (see ``stability_radius``)."""
        if self.stability_radius is not None:
            return float(self.stability_radius)
        return 0.95 if self.ts_s >= 0.05 else 0.995

    @classmethod
    def from_vehicle(
        cls,
        mass_kg: float,
        inertia_kg_m2: tuple[float, float, float] | np.ndarray,
        tau_m_s: float,
        ts_s: float = 0.01,
        poles_rad_s: tuple[float, float, float, float] | None = None,
        observer_rad_s: float | Literal["default"] | None = "default",
        **kw,
    ) -> ControlDesign:
        """Design for a vehicle. Default poles (CONTROL_SPEC §2): (6, 6, 20, 20) rad/s and
        ``A0 = q`` when Ts >= 0.1 s; (6, 6, 25, 25) rad/s and ``A0 = q - exp(-50 Ts)`` faster."""
        slow = ts_s >= 0.1
        if poles_rad_s is None:
            poles_rad_s = (6.0, 6.0, 20.0, 20.0) if slow else (6.0, 6.0, 25.0, 25.0)
        if observer_rad_s == "default":
            observer_rad_s = None if slow else 50.0
        return cls(
            ts_s=float(ts_s),
            mass_kg=float(mass_kg),
            inertia_kg_m2=tuple(float(x) for x in inertia_kg_m2),
            tau_m_s=float(tau_m_s),
            poles_rad_s=tuple(float(p) for p in poles_rad_s),
            observer_rad_s=None if observer_rad_s is None else float(observer_rad_s),
            **kw,
        )

    @classmethod
    def from_sim_params(cls, p, ts_s: float = 0.01, **kw) -> ControlDesign:
        """Design from a ``simulator.SimParams``-like object (nominal knowledge only).

        The yaw channel's lag is the tail servo's time constant (see ``tau_yaw_s``)."""
        kw.setdefault("tau_yaw_s", p.servo_tau_s)
        return cls.from_vehicle(
            mass_kg=p.mass_kg,
            inertia_kg_m2=tuple(p.inertia_kg_m2),
            tau_m_s=p.motor_time_constant_s,
            ts_s=ts_s,
            gravity_m_s2=p.gravity_m_s2,
            **kw,
        )

    def with_(self, **kw) -> ControlDesign:
        """A copy with some fields changed (channels are redesigned)."""
        return replace(self, channels=(), **kw)


def _finite_positive(name: str, v: float) -> None:
    if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
        raise DesignError(f"{name} must be a finite number > 0, got {v!r}")


def channel_vector(v, what: str) -> np.ndarray:
    """``v`` as the four channels (phi, theta, psi, h), finite; ValueError otherwise."""
    a = np.asarray(v, dtype=float)
    if a.shape != (4,):
        raise ValueError(f"{what} must have 4 entries (phi, theta, psi, h), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a.tolist()}")
    return a
