"""Polynomial tools for the pole-placement design (CONTROL_SPEC §2).

Polynomials in the forward shift operator ``q`` are numpy arrays of coefficients, highest power
first (``np.polyval`` order), e.g. ``A = [1, a1, a2, a3]``.
"""

from __future__ import annotations

import math

import numpy as np

from trirotor_jit import cached_njit

COND_LIMIT = 1e8
"""A Sylvester matrix worse conditioned than this is rejected (CONTROL_SPEC §2)."""


class DesignError(ValueError):
    """A design that cannot be carried out (ill-conditioned Diophantine, bad parameters)."""


def zoh_axis_model(gain_k: float, tau_m_s: float, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation of ``G(s) = K / (s^2 (tau_m s + 1))`` at sample time ``ts_s``.

    ``K`` is 1/I [1/(kg m^2)] for an attitude axis (input N m, output rad) or 1/m [1/kg] for
    altitude (input N, output m). Returns ``(A, B)`` with ``A = (q-1)^2 (q-p)``, ``p =
    exp(-Ts/tau_m)``, ``B = b0 q^2 + b1 q + b2`` (deg B = 2), computed in closed form.
    """
    _check_positive(gain_k=gain_k, tau_m_s=tau_m_s, ts_s=ts_s)
    T, tau, K = ts_s, tau_m_s, gain_k
    p = math.exp(-T / tau)
    # Sampled step response of G: y(t) = K (t^2/2 - tau t + tau^2 (1 - e^{-t/tau})). The ZOH
    # pulse response is h(k) = y(kT) - y((k-1)T), and B = A * (h1 q^-1 + h2 q^-2 + ...)
    # truncated to non-negative powers (the rest vanishes exactly because A is the true
    # denominator).
    y = [
        K * (t * t / 2.0 - tau * t + tau * tau * (1.0 - math.exp(-t / tau)))
        for t in (T, 2 * T, 3 * T)
    ]
    h1, h2, h3 = y[0], y[1] - y[0], y[2] - y[1]
    A = np.poly([1.0, 1.0, p])
    a1, a2 = A[1], A[2]
    b0 = h1
    b1 = h2 + a1 * h1
    b2 = h3 + a1 * h2 + a2 * h1
    return A, np.array([b0, b1, b2])


def literal_axis_model(gain_k: float, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The paper's deg A = 3, deg B = 1 reading: a double integrator plus one-sample delay.

    ``A = q (q-1)^2``, ``B = (K Ts^2 / 2)(q + 1)`` (returned with a leading zero, deg B = 1).
    The plant must then delay its input by one sample (CONTROL_SPEC §2, "paper_literal").
    """
    _check_positive(gain_k=gain_k, ts_s=ts_s)
    g = gain_k * ts_s * ts_s / 2.0
    return np.poly([0.0, 1.0, 1.0]), np.array([0.0, g, g])


def desired_polynomials(
    poles_rad_s: tuple[float, ...], observer_rad_s: float | None, ts_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(Am, A0)`` from continuous pole locations [rad/s] mapped by ``z = exp(-p Ts)``.

    ``Am`` has degree 4; ``A0 = q`` if ``observer_rad_s`` is None, else ``q - exp(-p0 Ts)``.
    """
    if len(poles_rad_s) != 4:
        raise DesignError(f"need 4 model poles (deg Am = 4), got {len(poles_rad_s)}")
    for p in (*poles_rad_s, *(() if observer_rad_s is None else (observer_rad_s,))):
        if not (math.isfinite(p) and p > 0.0):
            raise DesignError(f"poles must be finite and > 0 rad/s, got {p!r}")
    Am = np.poly([math.exp(-p * ts_s) for p in poles_rad_s])
    A0 = (
        np.array([1.0, 0.0])
        if observer_rad_s is None
        else np.poly([math.exp(-observer_rad_s * ts_s)])
    )
    return Am, A0


def sylvester_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The 5x5 matrix M with ``M [r0 r1 s0 s1 s2]' = Ac[1:] - [a1 a2 a3 0 0]'``."""
    _, a1, a2, a3 = A
    b0, b1, b2 = B
    return np.array(
        [
            [1.0, 0.0, b0, 0.0, 0.0],
            [a1, 1.0, b1, b0, 0.0],
            [a2, a1, b2, b1, b0],
            [a3, a2, 0.0, b2, b1],
            [0.0, a3, 0.0, 0.0, b2],
        ]
    )


def solve_diophantine(
    A: np.ndarray, B: np.ndarray, Ac: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``A R + B S = Ac`` for monic ``R`` (deg 2) and ``S`` (deg 2), deg Ac = 5.

    Raises :class:`DesignError` if the Sylvester matrix is ill-conditioned (A and B nearly
    share a root) or any input is not finite.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Ac = np.asarray(Ac, dtype=float)
    if A.shape != (4,) or B.shape != (3,) or Ac.shape != (6,):
        raise DesignError(f"need deg A = 3, deg B <= 2, deg Ac = 5; got {A}, {B}, {Ac}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(Ac))):
        raise DesignError("Diophantine inputs must be finite")
    if A[0] != 1.0 or Ac[0] != 1.0:
        raise DesignError("A and Ac must be monic")
    M = sylvester_matrix(A, B)
    cond = np.linalg.cond(M)
    if not cond < COND_LIMIT:
        raise DesignError(f"Sylvester matrix ill-conditioned (cond = {cond:.3g} > {COND_LIMIT:g})")
    rhs = Ac[1:] - np.array([A[1], A[2], A[3], 0.0, 0.0])
    x = np.linalg.solve(M, rhs)
    return np.array([1.0, x[0], x[1]]), x[2:].copy()


def solve_diophantine_fixed(
    A: np.ndarray, B: np.ndarray, Ac: np.ndarray, Hr: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve ``A Hr R' + B S = Ac`` with a fixed factor ``Hr`` of the input polynomial.

    ``R'`` is monic of degree 2 (its two free coefficients are the adapted ``r0, r1``), ``S``
    has degree ``2 + deg Hr`` and ``Ac`` degree ``5 + deg Hr``. With ``Hr = q - 1`` the
    controller has a pole at z = 1: integral action (Landau's fixed part; Landau writes the
    input polynomial S, here it is R). Returns ``(R = Hr R', S, R')``. ``Hr = [1]`` is the
    plain design (:func:`solve_diophantine`).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Ac = np.asarray(Ac, dtype=float)
    Hr = np.asarray(Hr, dtype=float)
    if Hr.shape == (1,):
        R, S = solve_diophantine(A, B, Ac)
        return R, S, R
    h = Hr.shape[0] - 1
    if Hr[0] != 1.0 or A.shape != (4,) or B.shape != (3,) or Ac.shape != (6 + h,):
        raise DesignError(f"need monic Hr, deg A = 3, deg B <= 2, deg Ac = {5 + h}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(Ac))):
        raise DesignError("Diophantine inputs must be finite")
    Ap = np.polymul(A, Hr)  # deg 3 + h
    ns = 3 + h  # coefficients of S
    nu = 2 + ns  # unknowns r0, r1, s0..s_{2+h}
    # column j of M: the coefficients (powers below the leading one) that unknown j adds
    M = np.zeros((nu, nu))
    for j in range(2):  # r_j multiplies q^(1-j) in R'
        col = np.zeros(6 + h)
        col[1 + j : 1 + j + Ap.shape[0]] = Ap
        M[:, j] = col[1:]
    for j in range(ns):  # s_j multiplies q^(ns-1-j) in S
        col = np.zeros(6 + h)
        col[6 + h - B.shape[0] - (ns - 1 - j) : 6 + h - (ns - 1 - j)] = B
        M[:, 2 + j] = col[1:]
    cond = np.linalg.cond(M)
    if not cond < COND_LIMIT:
        raise DesignError(f"Sylvester matrix ill-conditioned (cond = {cond:.3g} > {COND_LIMIT:g})")
    lead = np.zeros(6 + h)
    lead[: Ap.shape[0]] = Ap  # A Hr q^2 (R' = q^2 + ...)
    x = np.linalg.solve(M, Ac[1:] - lead[1:])
    Rp = np.array([1.0, x[0], x[1]])
    return pmul(Hr, Rp), x[2:].copy(), Rp


def pmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a b``: the values ``np.polymul`` gives (it also strips leading zeros, which
    :func:`padd` and ``np.roots`` make irrelevant) at a fraction of its cost (numpy 2's
    ``poly1d`` round trip costs ~0.4 ms a product; a controller redesign makes ~80)."""
    return np.convolve(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def padd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a + b`` aligned on the constant term, as ``np.polyadd``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape[0] < b.shape[0]:
        a, b = b, a
    out = a.copy()
    out[a.shape[0] - b.shape[0] :] += b
    return out


def closed_loop_poles(A: np.ndarray, B: np.ndarray, R: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Roots of ``A R + B S`` (design-time only; the loop uses :func:`schur_stable`)."""
    return np.roots(padd(pmul(A, R), pmul(B, S)))


def spectral_radius(A: np.ndarray, B: np.ndarray, R: np.ndarray, S: np.ndarray) -> float:
    """The largest root modulus of ``A R + B S`` (< 1: the closed loop is stable)."""
    return float(np.max(np.abs(closed_loop_poles(A, B, R, S))))


@cached_njit
def schur_stable(c, radius):  # pragma: no cover - compiled
    """True if every root of ``c`` (highest power first) has modulus < ``radius``.

    Schur-Cohn recursion on ``c(radius*z)``, no root finding: each step removes one degree
    with the reflection coefficient ``k = c_0 / c_n`` and fails as soon as ``|k| >= 1``.
    """
    n = c.shape[0] - 1
    work = np.empty(n + 1)
    # ascending order, scaled: w[i] = c_i * radius^i where c_i multiplies z^i
    scale = 1.0
    for i in range(n + 1):
        work[i] = c[n - i] * scale
        scale *= radius
    tmp = np.empty(n + 1)
    m = n
    while m > 0:
        lead = work[m]
        if lead == 0.0 or not np.isfinite(lead):
            return False
        k = work[0] / lead
        if not (abs(k) < 1.0):
            return False
        for i in range(m):
            tmp[i] = work[i + 1] - k * work[m - 1 - i]
        for i in range(m):
            work[i] = tmp[i]
        m -= 1
    return True


def _check_positive(**kw: float) -> None:
    for name, v in kw.items():
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
            raise DesignError(f"{name} must be a finite number > 0, got {v!r}")
