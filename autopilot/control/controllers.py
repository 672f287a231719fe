"""The four-channel controllers behind one interface: ``fhybrid`` (F-Hybrid), ``arst`` (the
adaptive RST of ref [20]), ``rst`` (the fixed pole-placement RST, no adaptation) and ``pid``
(the cascaded angle-P -> rate-PID baseline, :mod:`autopilot.control.pid`).

Both take the measured outputs ``y = (phi, theta, psi [rad], h [m])`` and references ``uc``
(same units) once per sample and return ``u = (L, M, N [N m], dF [N, up-positive])``. They are
pure discrete-time systems: no clock, no I/O; ``step`` is one sample of ``ControlDesign.ts_s``.
"""

from __future__ import annotations

import abc
import math
from typing import Protocol

import numpy as np

from autopilot.control import kernels as K
from autopilot.control.design import CHANNELS, ControlDesign, channel_vector
from autopilot.control.fuzzy import FuzzySurface, load_surface
from autopilot.control.pid import PIDController
from autopilot.control.polynomials import spectral_radius, zoh_axis_model

DEG = 180.0 / math.pi
RECENTRE = {"phi": math.inf, "theta": math.inf, "psi": math.pi, "h": 2.0}
"""Yaw [rad] and height [m] run as deviations from an origin that is moved once the
deviation exceeds this; roll and pitch are measured from level, which is their origin."""
ORIGIN_AT_RESET = {"phi": False, "theta": False, "psi": True, "h": True}


class Controller(Protocol):
    """Interface shared by every four-channel controller."""

    name: str
    design: ControlDesign

    def reset(self, y0, uc0=None) -> None: ...
    def reset_channel(self, c: int, y0: float, uc0: float = 0.0) -> None: ...
    def freeze(self, frozen: bool) -> None: ...
    def step(self, y, uc) -> np.ndarray: ...
    def internals(self) -> dict[str, float]: ...


class _ChannelBank(abc.ABC):
    """What both controllers share: one state row per channel, reset from rest."""

    design: ControlDesign
    _x: np.ndarray

    def reset(self, y0, uc0=None) -> None:
        """Start every channel from rest at ``y0`` (histories held at y = y0, u = 0,
        uc = uc0, default 0)."""
        y0 = channel_vector(y0, "y0")
        uc0 = np.zeros(4) if uc0 is None else channel_vector(uc0, "uc0")
        for c in range(len(CHANNELS)):
            self.reset_channel(c, float(y0[c]), float(uc0[c]))

    def reset_channel(self, c: int, y0: float, uc0: float = 0.0) -> None:
        """Reset channel ``c`` (index into CHANNELS) alone, as :meth:`reset` does."""
        if not (math.isfinite(y0) and math.isfinite(uc0)):
            raise ValueError(f"reset values must be finite, got y0={y0}, uc0={uc0}")
        row = self._x[c]
        row[:] = 0.0
        self._reset_row(c, self.design.channels[c], row, y0, uc0)

    @abc.abstractmethod
    def _reset_row(self, c: int, ch, row: np.ndarray, y0: float, uc0: float) -> None:
        """Fill the zeroed state ``row`` of channel ``c`` (design ``ch``) for a start at rest."""


def _vertex_plants(design: ControlDesign, ch) -> list[tuple[np.ndarray, np.ndarray]]:
    """The robust projection's vertex plants of channel ``ch``: the design model with the plant
    gain and the actuator lag at the corners of the stated ranges (the centre is the design
    model itself, checked anyway)."""
    c = CHANNELS.index(ch.name)
    tau = (design.tau_m_s, design.tau_m_s, design.tau_yaw, design.tau_m_s)[c]
    out = []
    for fk in sorted(set(design.robust_gain_range) | {1.0}):
        for fl in sorted(set(design.robust_lag_range) | {1.0}):
            if fk == 1.0 and fl == 1.0:
                continue
            out.append(zoh_axis_model(ch.gain_k * fk, tau * fl, design.ts_s))
    return out


class FHybridController(_ChannelBank):
    """F-Hybrid: RST pole placement + normalised MIT-rule MRAC + Mamdani supervisor.

    ``theta = (r0, r1, s0, .., s_n, t0, t1)`` per channel starts at the nominal design and
    adapts against the nominal closed loop (the reference model); G_R, G_S, G_T scale the
    adaptation rates (CONTROL_SPEC §2). The projection keeps each coefficient within
    ``adapt_band`` of nominal (t1, nominally 0, within ``adapt_band * |t0|``) and refuses any
    step after which the design closed loop has a root outside ``design.radius`` (and, with
    ``design.adapt_robust``, any step after which a vertex plant's closed loop decays slower
    than the nominal design's slowest vertex loop). ``design.adapt_leak`` and
    ``design.adapt_dead_zone`` are the sigma-modification and the dead zone (docs/CONTROL.md).
    """

    name = "fhybrid"

    def __init__(self, design: ControlDesign, surface: FuzzySurface | None = None):
        self.design = design
        self.surface = surface if surface is not None else load_surface()
        n = len(CHANNELS)
        cp = np.zeros((n, K.FH_NCP))
        band = design.adapt_band
        self.vertex_radius = np.zeros(n)
        for c, ch in enumerate(design.channels):
            deg = ch.S.shape[0] - 1  # n = 2, or 3 with integral action
            npar = 5 + deg
            it0 = 3 + deg
            cp[c, K.FH_A : K.FH_A + 3] = ch.A[1:]
            cp[c, K.FH_B : K.FH_B + 3] = ch.B
            cp[c, K.FH_D : K.FH_D + deg + 3] = ch.Ac[1:]
            cp[c, K.FH_A0 : K.FH_A0 + deg - 1] = ch.A0[1:]
            cp[c, K.FH_INT] = 1.0 if ch.integral else 0.0
            cp[c, K.FH_N] = float(deg)
            th = ch.theta
            cp[c, K.FH_THN : K.FH_THN + npar] = th
            width = band * np.abs(th)
            width[it0 + 1] = band * abs(th[it0])  # t1 is nominally 0: bound it relative to t0
            cp[c, K.FH_LO : K.FH_LO + npar] = th - width
            cp[c, K.FH_HI : K.FH_HI + npar] = th + width
            cp[c, K.FH_WRAP] = 1.0 if ch.name == "psi" else 0.0
            cp[c, K.FH_FSC] = 1.0 if ch.name == "h" else DEG
            cp[c, K.FH_RECENTRE] = RECENTRE[ch.name]
            if design.adapt_metric == "relative":
                # gradient in relative (log) coordinates: every coefficient moves by a similar
                # fraction of itself; t1 (nominally 0) is measured against t0
                scale = np.abs(th)
                scale[it0 + 1] = abs(th[it0])
                cp[c, K.FH_W : K.FH_W + npar] = scale**2
            else:
                cp[c, K.FH_W : K.FH_W + npar] = 1.0
            if design.fuzzy == "terms":
                from autopilot.control.pid import pid_gains

                g = pid_gains(design)
                k1 = g.angle_p * g.rate_p
                cp[c, K.FH_TERMS] = 1.0
                cp[c, K.FH_KP] = k1 / ch.gain_k
                cp[c, K.FH_KI] = k1 * design.poles_rad_s[0] / 4.0 / ch.gain_k
                cp[c, K.FH_KD] = g.rate_p / ch.gain_k
            cp[c, K.FH_LEAK] = design.adapt_leak
            cp[c, K.FH_DZ] = (
                design.adapt_dead_zone_alt_m if ch.name == "h" else design.adapt_dead_zone
            )
            if design.adapt_robust:
                kept = []
                worst = spectral_radius(ch.A, ch.B, ch.R, ch.S)
                for A, B in _vertex_plants(design, ch):
                    rho = spectral_radius(A, B, ch.R, ch.S)
                    if rho < 1.0:  # a vertex the nominal design itself loses is not a guard
                        kept.append((A, B))
                        worst = max(worst, rho)
                for v, (A, B) in enumerate(kept):
                    o = K.FH_VA + 6 * v
                    cp[c, o : o + 3] = A[1:]
                    cp[c, o + 3 : o + 6] = B
                cp[c, K.FH_NV] = float(len(kept))
                # adaptation may not make any vertex's closed loop decay slower than the
                # nominal design's slowest vertex decays (the worst case may not get worse)
                cp[c, K.FH_VRAD] = min(worst + 1e-9, 1.0)
                self.vertex_radius[c] = cp[c, K.FH_VRAD]
        self._cp = cp
        self._x = np.zeros((n, K.FX_NX))
        self._u = np.zeros(n)
        self._args = (
            self.surface.gains,
            self.surface.e0,
            self.surface.e_step,
            self.surface.d0,
            self.surface.d_step,
            design.ts_s,
            design.adapt_norm,
            design.radius,
            design.fuzzy in ("rates", "terms"),
        )
        self.frozen = False
        self._gain = self._base_gain()
        self.reset(np.zeros(n))

    def _base_gain(self) -> float:
        return self.design.adapt_gain

    def _reset_row(self, c: int, ch, row: np.ndarray, y0: float, uc0: float) -> None:
        """Histories held at y = y0, u = 0, uc = uc0; the sensitivity filters start from zero
        (theta has not acted yet: d y / d theta = 0 before the first sample, whatever y0)."""
        org = y0 if ORIGIN_AT_RESET[ch.name] else 0.0
        row[K.FX_ORG] = org
        npar = ch.theta.shape[0]
        row[K.FX_TH : K.FX_TH + npar] = ch.theta
        row[K.FX_YH : K.FX_YH + 3] = y0 - org
        row[K.FX_CH : K.FX_CH + 3] = uc0 - org
        row[K.FX_YMH : K.FX_YMH + 3] = y0 - org
        row[K.FX_EPREV] = (uc0 - y0) * self._cp[c, K.FH_FSC]
        row[K.FX_YPREV] = y0
        row[K.FX_YM] = y0
        # The first fuzzy gains are the supervisor's answer at the starting error (de = 0).
        g = np.empty(3)
        s = self.surface
        K.lookup_gains(s.gains, s.e0, s.e_step, s.d0, s.d_step, row[K.FX_EPREV], 0.0, g)
        row[K.FX_G : K.FX_G + 3] = g

    def freeze(self, frozen: bool) -> None:
        """Stop (True) or resume (False) adaptation; the control law keeps running with the
        parameters it has. For the runtime: freeze on the ground and at idle thrust, where
        the plant is not the flying vehicle the reference model describes."""
        self.frozen = bool(frozen)
        self._gain = 0.0 if self.frozen else self._base_gain()

    def step(self, y, uc) -> np.ndarray:
        """One sample: returns ``u`` (a view reused between calls; copy it to keep it)."""
        ok = K.fhybrid_step(self._cp, self._x, y, uc, *self._args, self._gain, self._u)
        if not ok:
            raise ValueError(f"controller input not finite: y={list(y)}, uc={list(uc)}")
        return self._u

    def internals(self) -> dict[str, float]:
        """Adaptive parameters, fuzzy gains and errors per channel, e.g. ``phi.r0``."""
        out: dict[str, float] = {}
        for c, ch in enumerate(CHANNELS):
            row = self._x[c]
            for i, nm in enumerate(self.design.channels[c].theta_names):
                out[f"{ch}.{nm}"] = float(row[K.FX_TH + i])
            out[f"{ch}.G_R"] = float(row[K.FX_G])
            out[f"{ch}.G_S"] = float(row[K.FX_G + 1])
            out[f"{ch}.G_T"] = float(row[K.FX_G + 2])
            out[f"{ch}.e_mit"] = float(row[K.FX_E])
            out[f"{ch}.ym"] = float(row[K.FX_YM])
            out[f"{ch}.rejected"] = float(row[K.FX_REJ])
        return out

    def _npar(self) -> int:
        return self.design.channels[0].theta.shape[0]

    def sensitivities(self) -> np.ndarray:
        """The last sensitivity vectors ``d y / d theta`` (4 x 7, or 4 x 8 with integral
        action), as used by the MIT step."""
        return self._x[:, K.FX_PHI : K.FX_PHI + self._npar()].copy()

    def parameters(self) -> np.ndarray:
        """Current ``theta`` (4 x 7, or 4 x 8 with integral action)."""
        return self._x[:, K.FX_TH : K.FX_TH + self._npar()].copy()


class RSTController(FHybridController):
    """The fixed pole-placement RST: F-Hybrid's design, law and safety layers, no adaptation
    (the MIT gain is 0 whatever ``freeze`` says; the reference model still runs, so
    ``internals()`` reports the model-following error)."""

    name = "rst"

    def _base_gain(self) -> float:
        return 0.0


class ARSTController(_ChannelBank):
    """Adaptive RST of ref [20] as an indirect self-tuning regulator (CONTROL_SPEC §3).

    RLS (forgetting, dead zone, trace cap) estimates ``A, B`` of every channel from the same
    starting model as F-Hybrid; the Diophantine is re-solved each step with the same ``Am``
    and ``A0``; ``t0 = Am(1) / B_hat(1)``. No MIT rule, no fuzzy layer.
    """

    name = "arst"

    def __init__(self, design: ControlDesign):
        self.design = design
        n = len(CHANNELS)
        cp = np.zeros((n, K.AR_NCP))
        for c, ch in enumerate(design.channels):
            cp[c, K.AR_D : K.AR_D + 5] = ch.Ac[1:6]
            cp[c, K.AR_AM1] = float(np.sum(ch.Am))
            cp[c, K.AR_A0] = ch.A0[1]
            if ch.integral:  # the same fixed part Hr = q - 1; A0 and A0 Am one degree up
                cp[c, K.AR_D6] = ch.Ac[6]
                cp[c, K.AR_A02] = ch.A0[2]
                cp[c, K.AR_INT] = 1.0
            cp[c, K.AR_AFIX : K.AR_AFIX + 3] = ch.A[1:]
            cp[c, K.AR_WRAP] = 1.0 if ch.name == "psi" else 0.0
            cp[c, K.AR_RECENTRE] = RECENTRE[ch.name]
        # The RLS prior (see ControlDesign.rls_prior): the spread of each coefficient over
        # the uncertainty set's vertex plants, or CONTROL_SPEC's scalar.
        self._p0_diag = np.full((n, 6), float(design.rls_p0))
        if design.rls_prior == "uncertainty":
            for c, ch in enumerate(design.channels):
                nom = np.r_[ch.A[1:], ch.B]
                dev = [np.abs(np.r_[A[1:], B] - nom) for A, B in _vertex_plants(design, ch)]
                sig = np.max(dev, axis=0)
                self._p0_diag[c] = np.maximum(sig, 1e-12 * np.abs(nom).max()) ** 2
        self._cp = cp
        self._x = np.zeros((n, K.AX_NX))
        self._u = np.zeros(n)
        self._args = (
            design.rls_forgetting,
            design.rls_dead_zone,
            design.rls_trace_max,
            design.rls_structured,
        )
        self.frozen = False
        self.reset(np.zeros(n))

    def _reset_row(self, c: int, ch, row: np.ndarray, y0: float, uc0: float) -> None:
        """The design model as the first estimate, P = P0 I; histories held at y0, uc0."""
        row[K.AX_TH : K.AX_TH + 3] = ch.A[1:]
        row[K.AX_TH + 3 : K.AX_TH + 6] = ch.B
        p0 = np.zeros((6, 6))
        first = 3 if self.design.rls_structured else 0
        for i in range(first, 6):
            p0[i, i] = self._p0_diag[c, i]
        row[K.AX_P : K.AX_P + 36] = p0.ravel()
        th = ch.theta  # r0 r1 s0 .. s_n t0 t1
        if ch.integral:  # in use: r0 r1 s0 s1 s2 t0 t1, and s3 in its own slot
            row[K.AX_RS : K.AX_RS + 7] = np.r_[th[:5], th[6:]]
            row[K.AX_S3] = th[5]
        else:
            row[K.AX_RS : K.AX_RS + 7] = th
        org = y0 if ORIGIN_AT_RESET[ch.name] else 0.0
        row[K.AX_ORG] = org
        row[K.AX_YH : K.AX_YH + 3] = y0 - org
        row[K.AX_CH : K.AX_CH + 2] = uc0 - org
        row[K.AX_CH3] = uc0 - org
        row[K.AX_YPREV] = y0

    def freeze(self, frozen: bool) -> None:
        """Stop (True) or resume (False) the estimator; the last controller stays in use."""
        self.frozen = bool(frozen)

    def step(self, y, uc) -> np.ndarray:
        """One sample: returns ``u`` (a view reused between calls; copy it to keep it)."""
        ok = K.arst_step(self._cp, self._x, y, uc, *self._args, not self.frozen, self._u)
        if not ok:
            raise ValueError(f"controller input not finite: y={list(y)}, uc={list(uc)}")
        return self._u

    def internals(self) -> dict[str, float]:
        """Estimates ``a1..b2``, the controller in use and the last prediction error."""
        out: dict[str, float] = {}
        est = ("a1", "a2", "a3", "b0", "b1", "b2")
        names = ("r0", "r1", "s0", "s1", "s2", "t0", "t1")
        for c, ch in enumerate(CHANNELS):
            row = self._x[c]
            for i, nm in enumerate(est):
                out[f"{ch}.{nm}"] = float(row[K.AX_TH + i])
            for i, nm in enumerate(names):
                out[f"{ch}.{nm}"] = float(row[K.AX_RS + i])
            if self.design.integral:
                out[f"{ch}.s3"] = float(row[K.AX_S3])
            out[f"{ch}.eps"] = float(row[K.AX_EPS])
            out[f"{ch}.cond"] = float(row[K.AX_COND])
            out[f"{ch}.kept"] = float(row[K.AX_KEPT])
        return out

    def estimates(self) -> np.ndarray:
        """Current ``(a1, a2, a3, b0, b1, b2)`` per channel (4 x 6)."""
        return self._x[:, K.AX_TH : K.AX_TH + 6].copy()


CONTROLLERS = {
    "fhybrid": FHybridController,
    "arst": ARSTController,
    "rst": RSTController,
    "pid": PIDController,
}
CONTROLLER_NAMES = ("fhybrid", "arst", "rst", "pid")
"""Every controller, in the order of the CTL_TYPE parameter (0 = fhybrid ... 3 = pid)."""


def make_controller(
    name: str, design: ControlDesign
) -> FHybridController | ARSTController | PIDController:
    """The controller called ``name`` (one of :data:`CONTROLLER_NAMES`) for ``design``."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(
            f"unknown controller {name!r}; choose from {sorted(CONTROLLERS)}"
        ) from None
    return cls(design)
