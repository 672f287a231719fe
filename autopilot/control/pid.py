"""Cascaded PID baseline: angle P -> rate PID, the structure of PX4's and ArduPilot's attitude
controllers, designed on the same nominal model and poles as the RST.

Per channel (roll, pitch, yaw: Euler angle and its rate; altitude: height and climb rate)::

    rate_sp = Ka (uc - y) + ff (uc(k) - uc(k-1)) / Ts          angle P + reference feed-forward
    e_r     = rate_sp - ydot
    u       = (1/K) [Kr e_r + Ki sum(e_r) Ts - Kd (ydot(k) - ydot(k-1)) / Ts]     rate PID

with ``K = 1/I`` (or ``1/m``) of the design model, so the gains are in 1/s whatever the axis.

Gains (stated, not tuned on any campaign): with the actuator lag neglected, the loop is state
feedback on (angle, rate) of the ZOH double integrator, ``v = -k1 y - k2 ydot``. ``k1, k2`` place
its two poles at the RST's dominant pair ``z0 = exp(-p Ts)`` (``p`` = the slow design pole, 6
rad/s): ``k1 = ((1 - z0)/Ts)^2``, ``k2 = (1 - z0)(3 + z0)/(2 Ts)``, i.e. ``Kr = k2`` and ``Ka =
k1/k2`` (``k1 -> p^2``, ``k2 -> 2p`` as Ts -> 0). The integrator's zero sits at ``p/4`` (``Ki =
Kr p/4``, close to PX4's I/P ratio of 1.3/s), ``Kd = Kr Td`` with PX4's D/P ratio ``Td = 0.02 s``
at fast rates and none at Ts >= 0.05 s (a difference of rates across a 0.2 s sample is no
derivative). Anti-windup: the integral term is clamped to ``int_limit`` (an acceleration, rad/s^2
or m/s^2, times 1/K).

Rates: :meth:`PIDController.step` takes them (``FlightControl`` converts the gyro's body rates
to Euler rates); without them it differentiates ``y``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.design import CHANNELS, ControlDesign, channel_vector
from trirotor_jit import cached_njit

# constants per channel row
PC_KINV = 0  # 1/K: inertia [kg m^2] or mass [kg]
PC_KA = 1  # angle P [1/s]
PC_KR = 2  # rate P [1/s]
PC_KI = 3  # rate I [1/s^2]
PC_KD = 4  # rate D [-]
PC_FF = 5  # reference-rate feed-forward weight
PC_ILIM = 6  # integral-term clamp [rad/s^2 or m/s^2]
PC_WRAP = 7  # 1.0: yaw (errors the short way round)
PC_NCP = 8
# state per channel row
PX_I = 0  # integral of the rate error
PX_UCPREV = 1  # previous reference (unwrapped)
PX_YPREV = 2  # previous output (for rates by differences)
PX_RPREV = 3  # previous rate (for D)
PX_FIRST = 4  # 1.0 until the first sample (no D, no feed-forward, no difference yet)
PX_RSP = 5  # last rate setpoint
PX_U = 6  # last output
PX_NX = 7


@dataclass(frozen=True)
class PIDGains:
    """Gains of one channel (see the module docstring)."""

    angle_p: float
    rate_p: float
    rate_i: float
    rate_d: float


def pid_gains(design: ControlDesign, td_s: float | None = None) -> PIDGains:
    """The stated derivation from the design's sample time and slow pole."""
    ts = design.ts_s
    p = float(design.poles_rad_s[0])
    z0 = math.exp(-p * ts)
    k1 = ((1.0 - z0) / ts) ** 2
    k2 = (1.0 - z0) * (3.0 + z0) / (2.0 * ts)
    if td_s is None:
        td_s = 0.02 if ts < 0.05 else 0.0
    return PIDGains(angle_p=k1 / k2, rate_p=k2, rate_i=k2 * p / 4.0, rate_d=k2 * td_s)


@cached_njit(inline="always")
def _wrap(a):  # pragma: no cover - compiled
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@cached_njit
def pid_step(cp, x, y, rates, have_rates, uc, ts, u_out):  # pragma: no cover - compiled
    """One sample of the cascaded PID for every channel. ``rates``: dy/dt (Euler rates [rad/s],
    climb [m/s]) if ``have_rates``, else estimated by backward differences. Returns False (and
    changes nothing) if an input is not finite."""
    n = cp.shape[0]
    for c in range(n):
        if not (math.isfinite(y[c]) and math.isfinite(uc[c])):
            return False
        if have_rates and not math.isfinite(rates[c]):
            return False
    for c in range(n):
        first = x[c, PX_FIRST] > 0.5
        wrap = cp[c, PC_WRAP] > 0.5
        if wrap:
            err = _wrap(uc[c] - y[c])
            duc = _wrap(uc[c] - x[c, PX_UCPREV])
            dy = _wrap(y[c] - x[c, PX_YPREV])
        else:
            err = uc[c] - y[c]
            duc = uc[c] - x[c, PX_UCPREV]
            dy = y[c] - x[c, PX_YPREV]
        if have_rates:
            rate = rates[c]
        else:
            rate = 0.0 if first else dy / ts
        ff = 0.0 if first else cp[c, PC_FF] * duc / ts
        rsp = cp[c, PC_KA] * err + ff
        er = rsp - rate
        # integrate, then clamp the integral term (anti-windup)
        ki = cp[c, PC_KI]
        integ = x[c, PX_I] + er * ts
        lim = cp[c, PC_ILIM]
        if ki > 0.0:
            if ki * integ > lim:
                integ = lim / ki
            elif ki * integ < -lim:
                integ = -lim / ki
        else:
            integ = 0.0
        d = 0.0 if first else (rate - x[c, PX_RPREV]) / ts
        acc = cp[c, PC_KR] * er + ki * integ - cp[c, PC_KD] * d
        u = cp[c, PC_KINV] * acc
        x[c, PX_I] = integ
        x[c, PX_UCPREV] = uc[c]
        x[c, PX_YPREV] = y[c]
        x[c, PX_RPREV] = rate
        x[c, PX_FIRST] = 0.0
        x[c, PX_RSP] = rsp
        x[c, PX_U] = u
        u_out[c] = u
    return True


class PIDController:
    """Cascaded angle-P -> rate-PID on all four channels (see the module docstring).

    ``int_limit``: clamp of the integral term [rad/s^2, m/s^2 for altitude]; ``ff``: weight of
    the reference-rate feed-forward (1 = PX4/ArduPilot style rate feed-forward, 0 = off)."""

    name = "pid"

    def __init__(
        self,
        design: ControlDesign,
        gains: PIDGains | None = None,
        int_limit: float = 5.0,
        ff: float = 1.0,
    ):
        if not (math.isfinite(int_limit) and int_limit >= 0.0):
            raise ValueError(f"int_limit must be >= 0, got {int_limit!r}")
        if not math.isfinite(ff):
            raise ValueError(f"ff must be finite, got {ff!r}")
        self.design = design
        self.gains = gains if gains is not None else pid_gains(design)
        g = self.gains
        for v in (g.angle_p, g.rate_p, g.rate_i, g.rate_d):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"PID gains must be finite and >= 0, got {g}")
        n = len(CHANNELS)
        cp = np.zeros((n, PC_NCP))
        for c, ch in enumerate(design.channels):
            cp[c, PC_KINV] = 1.0 / ch.gain_k
            cp[c, PC_KA] = g.angle_p
            cp[c, PC_KR] = g.rate_p
            cp[c, PC_KI] = g.rate_i
            cp[c, PC_KD] = g.rate_d
            cp[c, PC_FF] = ff
            cp[c, PC_ILIM] = int_limit
            cp[c, PC_WRAP] = 1.0 if ch.name == "psi" else 0.0
        self._cp = cp
        self._x = np.zeros((n, PX_NX))
        self._u = np.zeros(n)
        self._rates = np.zeros(n)
        self.frozen = False
        self.reset(np.zeros(n))

    def reset(self, y0, uc0=None) -> None:
        """Start every channel at ``y0`` with the integrators empty."""
        y0 = channel_vector(y0, "y0")
        uc0 = y0.copy() if uc0 is None else channel_vector(uc0, "uc0")
        for c in range(len(CHANNELS)):
            self.reset_channel(c, float(y0[c]), float(uc0[c]))

    def reset_channel(self, c: int, y0: float, uc0: float = 0.0) -> None:
        if not (math.isfinite(y0) and math.isfinite(uc0)):
            raise ValueError(f"reset values must be finite, got y0={y0}, uc0={uc0}")
        row = self._x[c]
        row[:] = 0.0
        row[PX_UCPREV] = uc0
        row[PX_YPREV] = y0
        row[PX_FIRST] = 1.0

    def freeze(self, frozen: bool) -> None:
        """Nothing adapts; kept for the common interface."""
        self.frozen = bool(frozen)

    def step(self, y, uc, rates=None) -> np.ndarray:
        """One sample: returns ``u`` (a view reused between calls; copy it to keep it)."""
        have = rates is not None
        r = np.asarray(rates, dtype=float) if have else self._rates
        y = np.asarray(y, dtype=float)
        uc = np.asarray(uc, dtype=float)
        if y.shape != (4,) or uc.shape != (4,) or r.shape != (4,):
            raise ValueError("y, uc and rates must have 4 entries (phi, theta, psi, h)")
        if not pid_step(self._cp, self._x, y, r, have, uc, self.design.ts_s, self._u):
            raise ValueError(f"controller input not finite: y={list(y)}, uc={list(uc)}")
        return self._u

    def internals(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for c, ch in enumerate(CHANNELS):
            row = self._x[c]
            out[f"{ch}.integral"] = float(row[PX_I] * self._cp[c, PC_KI])
            out[f"{ch}.rate_sp"] = float(row[PX_RSP])
        return out
