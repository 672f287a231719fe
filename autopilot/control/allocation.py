"""Control allocation: (Col, Lat, Lon, Ped) -> three rotor speeds and the tail angle.

Closed form of CONTROL_SPEC §1 for the Y3 layout (rotor 1 front-left, rotor 2 front-right,
rotor 3 rear on a tail tilting by ``alpha`` about body x; spins d = (-1, +1, +1)):

    F3c = Col/3 - Lon/(1.5 l);  F12 = Col - F3c;  F1 = (F12 + Lat/b)/2;  F2 = (F12 - Lat/b)/2
    F3s = (km/kf (d1 F1 + d2 F2 + d3 F3c) - Ped)/l;  alpha = atan2(F3s, F3c);  F3 = |(F3c, F3s)|

with one addition the simulator's physics has and CONTROL_SPEC's M omits: the tilted tail's
reaction torque ``-d3 km w3^2 sin(alpha) = -d3 (km/kf) F3s`` about body y. With it, pitch and
yaw are still linear in (F3c, F3s) and solve in closed form:

    F3s = (kq (-Lat/b + d3 Col/3 - d3 Lon/(1.5 l)) - Ped) / (l + kq^2/(1.5 l)),  kq = km/kf
    F3c = Col/3 - (Lon + d3 kq F3s)/(1.5 l)

``Col`` is the total thrust [N] along -z body (up-positive), ``Lat, Lon, Ped`` the body
moments L, M, N [N m] (FRD).

Saturation, by priority. 1) Roll and pitch moments are kept whole if some collective makes
F1, F2, F3c feasible (0 <= F <= F_max); otherwise both are scaled down together (direction
kept) by the largest factor that fits. 2) The collective is clipped into the band that keeps
those moments. 3) Yaw gets what is left: |F3s| is limited by the servo (|alpha| <= limit)
and the rear rotor's headroom; if the headroom is what limits yaw, the collective is lowered
within its band to free it (yaw before thrust), but never below the point where rotor 3 sits at
``F_max cos(alpha_max)`` (lower buys no yaw, the servo limit binds there). Before all that,
inputs beyond anything the airframe can make (collective outside 0..3 F_max, moments beyond the
rotors' and tail's reach; roll and pitch scaled together) are brought into that box, so that
huge but finite commands (1e52 N, up to the float maximum) saturate instead of overflowing.
The result is never NaN: non-finite commands are refused with ValueError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trirotor_jit import cached_njit

SPIN = (-1.0, 1.0, 1.0)
"""d_i: -1 = clockwise seen from above (CONTROL_SPEC §1)."""
D1, D2, D3 = SPIN


@dataclass(frozen=True)
class Geometry:
    """What allocation needs to know about the airframe (nominal values)."""

    arm_length_m: float
    kf: float
    """Thrust coefficient [N/(rad/s)^2]."""
    km: float
    """Drag-torque coefficient [N m/(rad/s)^2]."""
    max_rotor_speed_rad_s: float
    servo_limit_rad: float
    rotor_inertia_kg_m2: float = 0.0
    """Rotor + propeller inertia Jr, for the gyroscopic feedforward (0 = none)."""
    servo_tau_s: float = 0.0
    """Tail servo time constant [s] (0 = ideal servo), for the tail-gyroscopic feedforward and
    the optional lag-aware thrust split."""

    def __post_init__(self) -> None:
        for name in ("arm_length_m", "kf", "km", "max_rotor_speed_rad_s", "servo_limit_rad"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"Geometry.{name} must be a finite number > 0, got {v!r}")
        for name in ("rotor_inertia_kg_m2", "servo_tau_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"Geometry.{name} must be finite and >= 0, got {v!r}")
        if self.servo_limit_rad >= math.pi / 2:
            raise ValueError("Geometry.servo_limit_rad must be below 90 deg")

    @classmethod
    def from_sim_params(cls, p) -> Geometry:
        """From a ``simulator.SimParams``-like object (duck-typed: no simulator import)."""
        return cls(
            arm_length_m=float(p.arm_length_m),
            kf=float(p.kf),
            km=float(p.km),
            max_rotor_speed_rad_s=float(p.max_rotor_speed_rad_s),
            servo_limit_rad=float(p.servo_limit_rad),
            rotor_inertia_kg_m2=float(p.motor.rotor_inertia_kg_m2),
            servo_tau_s=float(p.servo_tau_s),
        )

    @property
    def max_thrust_n(self) -> float:
        """Largest thrust of one rotor [N]."""
        return self.kf * self.max_rotor_speed_rad_s**2

    def packed(self) -> np.ndarray:
        return np.array(
            [self.arm_length_m, self.kf, self.km, self.max_rotor_speed_rad_s, self.servo_limit_rad]
        )


@dataclass(frozen=True)
class Allocation:
    w_ref_rad_s: np.ndarray
    """Commanded rotor speeds (3) [rad/s], in [0, max]."""
    alpha_rad: float
    """Commanded tail tilt [rad] about body x, within the servo limit."""
    saturated: bool
    """True if any of Col, Lat, Lon, Ped could not be delivered in full."""
    delivered: np.ndarray
    """(Col, Lat, Lon, Ped) actually produced by the commands (model of CONTROL_SPEC §1)."""


@cached_njit
def _band(col_lo, col_hi, lat, lon, l, b, fmax):  # pragma: no cover - compiled
    """Collective band [lo, hi] that keeps F1, F2, F3c in [0, fmax] for moments (lat, lon)."""
    lo = col_lo
    hi = col_hi
    # F3c = C/3 - lon/(1.5 l)
    k3 = lon / (1.5 * l)
    lo = max(lo, 3.0 * k3)
    hi = min(hi, 3.0 * (fmax + k3))
    # F1,2 = (2C/3 + k3 +- lat/b)/2
    for sgn in (1.0, -1.0):
        off = k3 + sgn * lat / b
        lo = max(lo, -1.5 * off)
        hi = min(hi, 1.5 * (2.0 * fmax - off))
    return lo, hi


@cached_njit
def _tail_side(c, lat, lon, ped, l, b, kq):  # pragma: no cover - compiled
    """F3s solving the yaw and pitch equations together (the tilted tail's reaction torque
    ``-d3 km w3^2 sin(alpha)`` couples them): see the module docstring."""
    return (kq * (-lat / b + D3 * c / 3.0 - D3 * lon / (1.5 * l)) - ped) / (l + kq * kq / (1.5 * l))


@cached_njit
def allocate_kernel(col, lat, lon, ped, g, alpha_now, lag_frac, out):  # pragma: no cover
    """Allocation into ``out = (w1, w2, w3, alpha, sat, Col, Lat, Lon, Ped delivered)``.

    ``g = (l, kf, km, w_max, alpha_max)``. The servo lags: ``alpha_now`` is the tail angle at
    the start of the sample [rad] and ``lag_frac`` = (tau_s/Ts)(1 - exp(-Ts/tau_s)) the weight
    of ``alpha_now`` in the angle's mean over the sample (0 = ideal servo). The rotor thrusts
    are split for that mean angle, so that thrust and pitch come out right while the tail is
    still moving; yaw follows the servo, whose lag is in the yaw channel's design model.
    Returns False for non-finite input.
    """
    if not (
        math.isfinite(col) and math.isfinite(lat) and math.isfinite(lon) and math.isfinite(ped)
    ):
        return False
    l = g[0]
    kf = g[1]
    km = g[2]
    wmax = g[3]
    amax = g[4]
    kq = km / kf
    b = l * math.sin(math.pi / 3.0)
    fmax = kf * wmax * wmax
    sat = False
    # 0) Inputs into the physically reachable box first (a diverging controller asks 1e52 N
    # and more; squares and sums of such numbers overflow to inf - inf = NaN below). The
    # box holds everything the rotors and tail can make, so a reachable command is untouched:
    # collective 0..3 F_max, |L| <= b F_max, |M| <= (1.5 l + kq) F_max, |N| <= (l + 3 kq)
    # F_max. Roll and pitch are scaled together (their direction is kept, as step 1 does).
    if col < 0.0:
        col = 0.0
        sat = True
    elif col > 3.0 * fmax:
        col = 3.0 * fmax
        sat = True
    rp = max(abs(lat) / (b * fmax), abs(lon) / ((1.5 * l + kq) * fmax))
    if rp > 1.0:
        lat /= rp
        lon /= rp
        sat = True
    nmax = (l + 3.0 * kq) * fmax
    if ped > nmax:
        ped = nmax
        sat = True
    elif ped < -nmax:
        ped = -nmax
        sat = True
    # The pitch equation sees the tail's reaction torque: M_eff = M + d3 kq F3s.
    f3s = _tail_side(col, lat, lon, ped, l, b, kq)
    meff = lon + D3 * kq * f3s
    # 1) roll/pitch moments whole if any collective admits them, else scaled down together.
    lo, hi = _band(0.0, 3.0 * fmax, lat, meff, l, b, fmax)
    if lo > hi:
        sat = True
        s_ok = 0.0
        s_bad = 1.0
        for _ in range(40):
            s = 0.5 * (s_ok + s_bad)
            lo_s, hi_s = _band(0.0, 3.0 * fmax, s * lat, s * meff, l, b, fmax)
            if lo_s <= hi_s:
                s_ok = s
            else:
                s_bad = s
        lat *= s_ok
        lon = s_ok * meff - D3 * kq * f3s
        meff = s_ok * meff
        lo, hi = _band(0.0, 3.0 * fmax, lat, meff, l, b, fmax)
        if lo > hi:
            hi = lo
    # 2) collective into the band.
    c = col
    if c < lo:
        c = lo
        sat = True
    elif c > hi:
        c = hi
        sat = True
    # 3) yaw with what is left; lower the collective (within the band) if rotor 3 lacks
    # headroom, but not below F3c = fmax cos(alpha_max): lower buys no yaw (servo limit).
    for _ in range(2):
        f3s = _tail_side(c, lat, lon, ped, l, b, kq)
        k3 = (lon + D3 * kq * f3s) / (1.5 * l)
        f3c = c / 3.0 - k3
        if f3c * f3c + f3s * f3s > fmax * fmax:
            c_new = 3.0 * (math.sqrt(max(fmax * fmax - f3s * f3s, 0.0)) + k3)
            c_floor = 3.0 * (fmax * math.cos(amax) + k3)
            c_new = max(lo, min(c, max(c_new, c_floor)))
            if c_new < c:
                c = c_new
                sat = True
    f3s = _tail_side(c, lat, lon, ped, l, b, kq)
    f3c = c / 3.0 - (lon + D3 * kq * f3s) / (1.5 * l)
    f3c = min(max(f3c, 0.0), fmax)
    lim = min(f3c * math.tan(amax), math.sqrt(max(fmax * fmax - f3c * f3c, 0.0)))
    if f3s > lim:
        f3s = lim
        sat = True
    elif f3s < -lim:
        f3s = -lim
        sat = True
    # rotors 1, 2 from the collective and pitch with the final tail force
    f3c = c / 3.0 - (lon + D3 * kq * f3s) / (1.5 * l)
    f12 = c - f3c
    f1 = min(max(0.5 * (f12 + lat / b), 0.0), fmax)
    f2 = min(max(0.5 * (f12 - lat / b), 0.0), fmax)
    f3c = min(max(f3c, 0.0), fmax)
    # F3c moved with the final F3s (the pitch coupling): hold the servo and rotor limits again.
    lim = min(f3c * math.tan(amax), math.sqrt(max(fmax * fmax - f3c * f3c, 0.0)))
    if abs(f3s) > lim * (1.0 + 1e-12):
        sat = True
    f3s = min(max(f3s, -lim), lim)
    f3 = min(math.sqrt(f3c * f3c + f3s * f3s), fmax)
    alpha = math.atan2(f3s, f3c) if f3 > 0.0 else 0.0
    ae = alpha
    if lag_frac > 0.0 and math.isfinite(alpha_now) and abs(alpha_now) < 0.5 * math.pi:
        # Thrust split for the tail angle the servo will really have: with F3s = F3c tan(ae)
        # the pitch equation gives F3c directly.
        ae = alpha + (alpha_now - alpha) * min(lag_frac, 1.0)
        f3c = (0.5 * l * c - lon) / (1.5 * l + D3 * kq * math.tan(ae))
        f3c = min(max(f3c, 0.0), fmax * math.cos(ae))
        f12 = c - f3c
        f1 = min(max(0.5 * (f12 + lat / b), 0.0), fmax)
        f2 = min(max(0.5 * (f12 - lat / b), 0.0), fmax)
        f3 = f3c / math.cos(ae)
    f3c = f3 * math.cos(ae)
    f3s = f3 * math.sin(ae)
    out[0] = math.sqrt(f1 / kf)
    out[1] = math.sqrt(f2 / kf)
    out[2] = math.sqrt(f3 / kf)
    out[3] = alpha
    out[4] = 1.0 if sat else 0.0
    # What these commands produce (for telemetry and tests).
    out[5] = f1 + f2 + f3c
    out[6] = b * (f1 - f2)
    out[7] = 0.5 * l * (f1 + f2) - l * f3c - D3 * kq * f3s
    out[8] = -l * f3s + kq * (D1 * f1 + D2 * f2 + D3 * f3c)
    return True


def allocate(
    col_n: float,
    lat_nm: float,
    lon_nm: float,
    ped_nm: float,
    geometry: Geometry,
    alpha_now_rad: float = 0.0,
    lag_frac: float = 0.0,
) -> Allocation:
    """Rotor speeds and tail angle for thrust ``col_n`` [N] and moments (L, M, N) [N m].

    ``alpha_now_rad`` and ``lag_frac`` describe a lagging servo (see :func:`allocate_kernel`;
    the default is an ideal servo); ``delivered`` is computed at the servo's mean angle.
    """
    out = np.empty(9)
    ok = allocate_kernel(
        float(col_n),
        float(lat_nm),
        float(lon_nm),
        float(ped_nm),
        geometry.packed(),
        float(alpha_now_rad),
        float(lag_frac),
        out,
    )
    if not ok:
        raise ValueError(
            f"allocation input not finite: Col={col_n}, Lat={lat_nm}, Lon={lon_nm}, Ped={ped_nm}"
        )
    return Allocation(out[:3].copy(), float(out[3]), bool(out[4] > 0.5), out[5:].copy())
