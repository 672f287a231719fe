"""Control allocation: (Col, Lat, Lon, Ped) -> three rotor speeds and the tail angle.

Closed form of CONTROL_SPEC §1 for the Y3 layout (rotor 1 front-left, rotor 2 front-right,
rotor 3 rear on a tail tilting by ``alpha`` about body x; spins d = (-1, +1, +1)):

    F3c = Col/3 - Lon/(1.5 l);  F12 = Col - F3c;  F1 = (F12 + Lat/b)/2;  F2 = (F12 - Lat/b)/2
    F3s = (km/kf (d1 F1 + d2 F2 + d3 F3c) - Ped)/l;  alpha = atan2(F3s, F3c);  F3 = |(F3c, F3s)|

``Col`` is the total thrust [N] along -z body (up-positive), ``Lat, Lon, Ped`` the body
moments L, M, N [N m] (FRD).

Saturation, by priority. 1) Roll and pitch moments are kept whole if some collective makes
F1, F2, F3c feasible (0 <= F <= F_max); otherwise both are scaled down together (direction
kept) by the largest factor that fits. 2) The collective is clipped into the band that keeps
those moments. 3) Yaw gets what is left: |F3s| is limited by the servo (|alpha| <= limit)
and the rear rotor's headroom; if the headroom is what limits yaw, the collective is lowered
within its band to free it (yaw before thrust), but never below the point where rotor 3 sits at
``F_max cos(alpha_max)`` (lower buys no yaw, the servo limit binds there). The result is never
NaN: non-finite commands are refused with ValueError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

SPIN = (-1.0, 1.0, 1.0)
"""d_i: -1 = clockwise seen from above (CONTROL_SPEC §1)."""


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

    def __post_init__(self) -> None:
        for name in ("arm_length_m", "kf", "km", "max_rotor_speed_rad_s", "servo_limit_rad"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"Geometry.{name} must be a finite number > 0, got {v!r}")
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def allocate_kernel(col, lat, lon, ped, g, out):  # pragma: no cover - compiled
    """Allocation into ``out = (w1, w2, w3, alpha, sat, Col, Lat, Lon, Ped delivered)``.

    ``g = (l, kf, km, w_max, alpha_max)``. Returns False for non-finite input.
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
    b = l * math.sin(math.pi / 3.0)
    fmax = kf * wmax * wmax
    sat = False
    # 1) roll/pitch moments whole if any collective admits them, else scaled down together.
    lo, hi = _band(0.0, 3.0 * fmax, lat, lon, l, b, fmax)
    if lo > hi:
        sat = True
        s_ok = 0.0
        s_bad = 1.0
        for _ in range(40):
            s = 0.5 * (s_ok + s_bad)
            lo_s, hi_s = _band(0.0, 3.0 * fmax, s * lat, s * lon, l, b, fmax)
            if lo_s <= hi_s:
                s_ok = s
            else:
                s_bad = s
        lat *= s_ok
        lon *= s_ok
        lo, hi = _band(0.0, 3.0 * fmax, lat, lon, l, b, fmax)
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
    # headroom. Two passes settle it: F3s depends on F1, F2 only through the small km term.
    kq = km / kf
    f1 = 0.0
    f2 = 0.0
    f3c = 0.0
    f3s = 0.0
    for _ in range(2):
        f3c = c / 3.0 - lon / (1.5 * l)
        f12 = c - f3c
        f1 = 0.5 * (f12 + lat / b)
        f2 = 0.5 * (f12 - lat / b)
        f3s = (kq * (-f1 + f2 + f3c) - ped) / l
        need = f3c * f3c + f3s * f3s
        if need > fmax * fmax:
            c_new = 3.0 * (math.sqrt(max(fmax * fmax - f3s * f3s, 0.0)) + lon / (1.5 * l))
            # Below F3c = fmax cos(alpha_max) the servo limit binds and lowering the
            # collective buys no more yaw, so never go under that.
            c_floor = 3.0 * (fmax * math.cos(amax) + lon / (1.5 * l))
            c_new = max(lo, min(c, max(c_new, c_floor)))
            if c_new < c:
                c = c_new
                sat = True
    f1 = min(max(f1, 0.0), fmax)
    f2 = min(max(f2, 0.0), fmax)
    f3c = min(max(f3c, 0.0), fmax)
    lim = f3c * math.tan(amax)
    room = math.sqrt(max(fmax * fmax - f3c * f3c, 0.0))
    if room < lim:
        lim = room
    if f3s > lim:
        f3s = lim
        sat = True
    elif f3s < -lim:
        f3s = -lim
        sat = True
    f3 = math.sqrt(f3c * f3c + f3s * f3s)
    alpha = math.atan2(f3s, f3c) if f3 > 0.0 else 0.0
    out[0] = math.sqrt(f1 / kf)
    out[1] = math.sqrt(f2 / kf)
    out[2] = math.sqrt(min(f3, fmax) / kf)
    out[3] = alpha
    out[4] = 1.0 if sat else 0.0
    # What these commands produce (for telemetry and tests).
    out[5] = f1 + f2 + f3c
    out[6] = b * (f1 - f2)
    out[7] = 0.5 * l * (f1 + f2) - l * f3c
    out[8] = -l * f3s + kq * (-f1 + f2 + f3c)
    return True


def allocate(
    col_n: float, lat_nm: float, lon_nm: float, ped_nm: float, geometry: Geometry
) -> Allocation:
    """Rotor speeds and tail angle for thrust ``col_n`` [N] and moments (L, M, N) [N m]."""
    out = np.empty(9)
    ok = allocate_kernel(
        float(col_n), float(lat_nm), float(lon_nm), float(ped_nm), geometry.packed(), out
    )
    if not ok:
        raise ValueError(
            f"allocation input not finite: Col={col_n}, Lat={lat_nm}, Lon={lon_nm}, Ped={ped_nm}"
        )
    return Allocation(out[:3].copy(), float(out[3]), bool(out[4] > 0.5), out[5:].copy())
