"""Stability margins of the sampled attitude loops, broken at the plant input.

For an RST controller ``R u = T uc - S y`` on the sampled plant ``A y = B u`` the loop gain is
``L(z) = B S / (A R)``; for the cascaded PID (:mod:`autopilot.control.pid`) it is built from the
ZOH state-space model of ``K / (s^2 (tau s + 1))`` with both measured outputs (angle and rate).
On ``z = exp(j w Ts)``, ``0 < w <= pi / Ts``:

* ``gain_margin_db``: the smallest gain increase that puts ``L`` on -1 (``-20 log10 |L|`` at a
  phase crossover with ``|L| < 1``; None if the locus never crosses the negative real axis
  inside the unit circle), ``gain_margin_low_db`` the smallest reduction (crossings with
  ``|L| > 1``, present on these integrating plants);
* ``phase_margin_deg``: ``180 - |arg L|`` at the gain crossovers, the smallest;
* ``delay_margin_s``: ``PM / w_c`` (rad, rad/s), the smallest over the gain crossovers: the
  extra pure delay the loop tolerates;
* ``ms``: ``max |1 / (1 + L)|``, the peak sensitivity (1/ms is the distance of the locus to -1);
* ``spectral_radius``: the largest closed-loop pole modulus (>= 1: unstable; then the margins
  describe an unstable loop and mean little).

The "true linearised plant" of a scenario is the per-axis ZOH model with the simulated
vehicle's inertia (or mass) and actuator lag; the rigid-body coupling is what the decoupling
feedforward cancels, and is left out.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from autopilot.control.polynomials import spectral_radius

N_FREQ = 20000


def frequency_grid(ts_s: float, n: int = N_FREQ) -> np.ndarray:
    """Log-spaced angular frequencies [rad/s] from 1e-3 rad/s to the Nyquist frequency."""
    return np.geomspace(1e-3, math.pi / ts_s, n)


def rst_loop(A, B, R, S, ts_s: float, w: np.ndarray | None = None):
    """``(w, L(e^{j w Ts}))`` of the RST loop ``B S / (A R)``."""
    w = frequency_grid(ts_s) if w is None else w
    z = np.exp(1j * w * ts_s)
    return w, np.polyval(B, z) * np.polyval(S, z) / (np.polyval(A, z) * np.polyval(R, z))


def rst_spectral_radius(A, B, R, S) -> float:
    return spectral_radius(A, B, R, S)


def axis_state_space(gain_k: float, tau_s: float, ts_s: float):
    """ZOH model of ``K / (s^2 (tau s + 1))``: (Phi, Gamma, C_angle, C_rate)."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, gain_k], [0.0, 0.0, -1.0 / tau_s]])
    b = np.array([0.0, 0.0, 1.0 / tau_s])
    m = np.zeros((4, 4))
    m[:3, :3] = a * ts_s
    m[:3, 3] = b * ts_s
    e = expm(m)
    return e[:3, :3], e[:3, 3], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def pid_loop(gains, kinv: float, gain_k: float, tau_s: float, ts_s: float, w=None):
    """``(w, L)`` of the cascaded PID at the plant input (angle and rate both fed back)::

    u = -kinv [(Kr + Ki Ts / (1 - z^-1)) (Ka y + ydot) + Kd (1 - z^-1) / Ts ydot]
    """
    w = frequency_grid(ts_s) if w is None else w
    phi, gam, c1, c2 = axis_state_space(gain_k, tau_s, ts_s)
    z = np.exp(1j * w * ts_s)
    eye = np.eye(3)
    gy = np.empty(len(w), complex)
    gr = np.empty(len(w), complex)
    for i, zi in enumerate(z):
        x = np.linalg.solve(zi * eye - phi, gam)
        gy[i] = c1 @ x
        gr[i] = c2 @ x
    zi = 1.0 / z
    ci = gains.rate_p + gains.rate_i * ts_s / (1.0 - zi)
    L = kinv * (ci * (gains.angle_p * gy + gr) + gains.rate_d * (1.0 - zi) / ts_s * gr)
    return w, L


def pid_spectral_radius(gains, kinv: float, gain_k: float, tau_s: float, ts_s: float) -> float:
    """Largest closed-loop pole modulus of the PID loop (states: plant 3, integral, last rate)."""
    phi, gam, c1, c2 = axis_state_space(gain_k, tau_s, ts_s)
    ka, kr, ki, kd = gains.angle_p, gains.rate_p, gains.rate_i, gains.rate_d
    # er = -ka y - r; I' = I + er Ts; u = kinv (kr er + ki I' - kd (r - rp) / Ts)
    er = -ka * c1 - c2  # row over x
    u_x = kinv * ((kr + ki * ts_s) * er - kd / ts_s * c2)
    u_i = kinv * ki
    u_rp = kinv * kd / ts_s
    m = np.zeros((5, 5))
    m[:3, :3] = phi + np.outer(gam, u_x)
    m[:3, 3] = gam * u_i
    m[:3, 4] = gam * u_rp
    if ki != 0.0:  # without an integrator its state acts on nothing: leave it out
        m[3, :3] = er * ts_s
        m[3, 3] = 1.0
    m[4, :3] = c2
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def margins(w: np.ndarray, L: np.ndarray, spectral_radius: float | None = None) -> dict:
    """Gain, phase and delay margins and Ms of the loop ``L`` sampled on ``w`` (see module)."""
    mag = np.abs(L)
    out: dict = {
        "gain_margin_db": None,
        "gain_margin_low_db": None,
        "phase_margin_deg": None,
        "crossover_rad_s": None,
        "delay_margin_s": None,
        "ms": float(np.max(1.0 / np.abs(1.0 + L))),
        "spectral_radius": spectral_radius,
    }
    # phase crossovers: L crosses the negative real axis (Im changes sign with Re < 0)
    im = L.imag
    gm_up, gm_low = [], []
    for i in np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))[0]:
        f = im[i] / (im[i] - im[i + 1])
        re = L.real[i] + f * (L.real[i + 1] - L.real[i])
        if re < 0.0:
            g = -20.0 * math.log10(-re)
            (gm_up if -re < 1.0 else gm_low).append(g)
    # at the Nyquist frequency (z = -1) a real-coefficient loop is real: a crossing if < 0
    if L.real[-1] < 0.0 and abs(im[-1]) <= 1e-9 * mag[-1]:
        re = -L.real[-1]
        (gm_up if re < 1.0 else gm_low).append(-20.0 * math.log10(re))
    if gm_up:
        out["gain_margin_db"] = float(min(gm_up))
    if gm_low:
        out["gain_margin_low_db"] = float(max(gm_low))  # the least negative (closest) one
    # gain crossovers
    lm = np.log(mag)
    pms, dms, wcs = [], [], []
    for i in np.nonzero(np.signbit(lm[:-1]) != np.signbit(lm[1:]))[0]:
        f = lm[i] / (lm[i] - lm[i + 1])
        wc = w[i] + f * (w[i + 1] - w[i])
        # interpolate the phase on the unit circle
        zc = L[i] / mag[i] + f * (L[i + 1] / mag[i + 1] - L[i] / mag[i])
        pm = math.pi - abs(math.atan2(zc.imag, zc.real))
        pms.append(pm)
        dms.append(pm / wc)
        wcs.append(wc)
    if pms:
        j = int(np.argmin(pms))
        out["phase_margin_deg"] = float(math.degrees(pms[j]))
        out["crossover_rad_s"] = float(wcs[j])
        out["delay_margin_s"] = float(min(dms))
    return out


def rst_margins(A, B, R, S, ts_s: float) -> dict:
    w, L = rst_loop(A, B, R, S, ts_s)
    return margins(w, L, rst_spectral_radius(A, B, R, S))


def pid_margins(gains, kinv, gain_k, tau_s, ts_s) -> dict:
    w, L = pid_loop(gains, kinv, gain_k, tau_s, ts_s)
    return margins(w, L, pid_spectral_radius(gains, kinv, gain_k, tau_s, ts_s))
