"""Per-step arithmetic of F-Hybrid and the adaptive-RST baseline, as numba kernels.

One call advances all four channels (phi, theta, psi, h) by one sample. The kernels read a
constant array ``cp`` (one row per channel) and update a state array ``x`` in place; the column
layouts are the module constants below (``FH_*`` for F-Hybrid, ``AR_*`` for the baseline).
Plain numpy on such tiny arrays costs about 1 us per operation, a full step here is a few us.

Conventions: histories hold the newest sample first, ``u(k-1), u(k-2), ...``. Polynomials
are monic in ``q`` with the leading 1 omitted: ``A = q^3 + a1 q^2 + a2 q + a3``.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.fuzzy import lookup_gains
from autopilot.control.polynomials import schur_stable
from trirotor_jit import cached_njit

# ---- F-Hybrid constants (per channel row) ----
# The RST may carry the fixed factor Hr = q - 1 (integral action); then deg R = deg S = deg T
# = 3 instead of 2, S has one more coefficient and the closed loop one more pole. ``n`` (FH_N)
# is that degree; slots are sized for n = 3 and the unused ones stay 0.
NTH = 8  # adapted-parameter slots: r0 r1 s0..s_n t0 t1 (7 used when n = 2)
NSIG = 6  # sensitivity-filter history (deg A0 Am <= 6)
NV = 9  # vertex plants of the robust stability projection
FH_A = 0  # a1 a2 a3 of the design model
FH_B = 3  # b0 b1 b2
FH_D = 6  # d1..d6 of A0 Am (sensitivity-filter denominator), deg n + 3
FH_A0 = 12  # a01 a02 with A0 = q^(n-1) + a01 q^(n-2) + a02 (a02 = 0 when n = 2)
FH_INT = 14  # 1.0: integral action (Hr = q - 1)
FH_N = 15  # n (2 or 3)
FH_THN = 16  # nominal theta (NTH)
FH_LO = 24  # projection box, lower (NTH)
FH_HI = 32  # projection box, upper (NTH)
FH_W = 40  # per-coefficient metric of the MIT step (NTH; 1 = plain; theta_nom^2 = relative)
FH_WRAP = 48  # 1.0: angle channel that wraps at +-pi (yaw)
FH_FSC = 49  # fuzzy input scale: deg per rad (angles) or 1 per m (altitude)
FH_RECENTRE = 50  # move the channel origin once |y - origin| exceeds this (inf = never)
FH_LEAK = 51  # sigma-modification: leakage rate toward the nominal theta [1/s] (0 = off)
FH_DZ = 52  # dead zone on |e| = |y - ym| [rad or m] (0 = off)
FH_NV = 53  # number of vertex plants checked by the projection (0 = design model only)
FH_VRAD = 54  # stability radius required of the vertex closed loops
FH_VA = 55  # vertex plants: a1 a2 a3 b0 b1 b2 each (6 * NV)
FH_TERMS = FH_VA + 6 * NV  # 1.0: the literal Eqs (17)-(19) ablation (fuzzy-scaled PID terms)
FH_KP = FH_TERMS + 1  # their gains in channel-input units: kp [per rad], ki, kd
FH_KI = FH_TERMS + 2
FH_KD = FH_TERMS + 3
FH_NCP = FH_TERMS + 4

# ---- F-Hybrid state (per channel row) ----
FX_TH = 0  # theta in use (NTH)
FX_UH = 8  # u(k-1..k-3)
FX_YH = 11  # y(k-1..k-3)   (unwrapped, in deviations from the origin)
FX_CH = 14  # uc(k-1..k-3)
FX_YMH = 17  # ym(k-1..k-3): reference model output
FX_UMH = 20  # um(k-1..k-3): reference model input
FX_SIG = 23  # sigma_i(k-1..k-6) per parameter i (NTH * NSIG): zero-state sensitivity filters
FX_G = FX_SIG + NTH * NSIG  # G_R, G_S, G_T for this step (computed one step earlier)
FX_EPREV = FX_G + 3  # previous fuzzy error (scaled units)
FX_YPREV = FX_G + 4  # previous unwrapped output
FX_PHI = FX_G + 5  # last sensitivity vector (NTH)
FX_E = FX_PHI + NTH  # last MIT error y - ym
FX_YM = FX_E + 1  # last reference-model output
FX_REJ = FX_E + 2  # number of updates refused by the projection
FX_U = FX_E + 3  # last control output
FX_ORG = FX_E + 4  # channel origin: y, uc enter the loop as deviations from it (yaw, altitude)
FX_SUME = FX_E + 5  # sum of (uc - y) Ts for the Eqs (17)-(19) ablation
FX_NX = FX_E + 6

G_NOMINAL = (2.0 / 3.0, 0.5, 0.5)
"""Supervisor output at e = de = 0 (interpretation A): the rates are scaled by G/G_NOMINAL."""


@cached_njit(inline="always")
def _wrap_pi(a):  # pragma: no cover - compiled
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@cached_njit
def _fh_shift(cp, x, c, delta):  # pragma: no cover - compiled
    """Move channel c's origin by ``delta``: every level state drops by delta (the sensitivity
    filters driven by y or uc by delta times their DC gain, as if the new origin had always
    been the level), so the control law's future is exactly as before (T(1) = S(1))."""
    n = int(cp[c, FH_N])
    x[c, FX_ORG] += delta
    for i in range(3):
        x[c, FX_YH + i] -= delta
        x[c, FX_CH + i] -= delta
        x[c, FX_YMH + i] -= delta
    d1 = 1.0
    for i in range(n + 3):
        d1 += cp[c, FH_D + i]
    a01 = 1.0 + cp[c, FH_A0] + cp[c, FH_A0 + 1]
    for j in range(n + 1):  # s_j: driven by y
        for i in range(NSIG):
            x[c, FX_SIG + NSIG * (2 + j) + i] -= delta / d1
    for j in range(2):  # t0, t1: driven by -A0 uc
        for i in range(NSIG):
            x[c, FX_SIG + NSIG * (3 + n + j) + i] += delta * a01 / d1


@cached_njit
def _closed_loop(a1, a2, a3, b0, b1, b2, rt, sv, n, poly):  # pragma: no cover - compiled
    """``A R + B S`` (monic, deg n + 3) into ``poly`` for R = rt (monic, deg n), S = sv."""
    av = (1.0, a1, a2, a3)
    bv = (0.0, b0, b1, b2)  # B padded to deg A
    for i in range(n + 4):
        poly[i] = 0.0
    for i in range(4):
        for j in range(n + 1):
            poly[i + j] += av[i] * rt[j] + bv[i] * sv[j]


@cached_njit
def fhybrid_step(
    cp, x, y, uc, gains, e0, e_step, d0, d_step, ts, alpha_n, radius, fuzzy_on, g0, u_out
):  # pragma: no cover - compiled
    """One F-Hybrid sample for every channel (RST + normalised MIT + fuzzy-scaled rates).

    ``y`` and ``uc`` are the measured outputs and references (rad or m); ``u_out`` receives the
    channel inputs (N m or N). ``g0 = 0`` is the fixed RST (nothing adapts). Returns False (and
    changes nothing) if an input is not finite.
    """
    nc = cp.shape[0]
    for c in range(nc):
        if not (math.isfinite(y[c]) and math.isfinite(uc[c])):
            return False
    g = np.empty(3)
    cand = np.empty(NTH)
    poly = np.empty(7)
    rt = np.empty(4)
    rtn = np.empty(4)
    sv = np.empty(4)
    tv = np.empty(4)
    yv4 = np.empty(4)  # y(k..k-3)
    uc4 = np.empty(4)  # uc(k..k-3)
    w = np.empty(NTH)
    for c in range(nc):
        n = int(cp[c, FH_N])
        nd = n + 3
        integ = cp[c, FH_INT] > 0.5
        it0 = 3 + n  # index of t0 (t1 follows)
        a1 = cp[c, FH_A]
        a2 = cp[c, FH_A + 1]
        a3 = cp[c, FH_A + 2]
        b0 = cp[c, FH_B]
        b1 = cp[c, FH_B + 1]
        b2 = cp[c, FH_B + 2]
        a01 = cp[c, FH_A0]
        a02 = cp[c, FH_A0 + 1]
        # Yaw: keep y continuous across +-pi and put the reference the short way round.
        if cp[c, FH_WRAP] > 0.5:
            ya = x[c, FX_YPREV] + _wrap_pi(y[c] - x[c, FX_YPREV])
            uca = ya + _wrap_pi(uc[c] - ya)
        else:
            ya = y[c]
            uca = uc[c]
        # Work in deviations from the channel origin so that adaptation does not depend on
        # the absolute heading or height; move the origin (and every level-carrying state
        # with it, which leaves the loop unchanged) when the deviation grows large.
        if abs(ya - x[c, FX_ORG]) > cp[c, FH_RECENTRE]:
            _fh_shift(cp, x, c, ya - x[c, FX_ORG])
        yv = ya - x[c, FX_ORG]
        ucv = uca - x[c, FX_ORG]
        yv4[0] = yv
        uc4[0] = ucv
        for i in range(3):
            yv4[i + 1] = x[c, FX_YH + i]
            uc4[i + 1] = x[c, FX_CH + i]

        # Reference model: design plant under the nominal RST, same initial condition.
        ym = (
            -a1 * x[c, FX_YMH]
            - a2 * x[c, FX_YMH + 1]
            - a3 * x[c, FX_YMH + 2]
            + b0 * x[c, FX_UMH]
            + b1 * x[c, FX_UMH + 1]
            + b2 * x[c, FX_UMH + 2]
        )
        _rst_polys(cp[c, FH_THN : FH_THN + NTH], n, integ, a01, a02, rtn, sv, tv)
        um = 0.0
        for i in range(1, n + 1):
            um -= rtn[i] * x[c, FX_UMH + i - 1]
        for j in range(n + 1):
            um += tv[j] * uc4[j]
        um -= sv[0] * ym
        for j in range(1, n + 1):
            um -= sv[j] * x[c, FX_YMH + j - 1]
        e = yv - ym

        # Sensitivities d y(k) / d theta_i of the design closed loop, exact for any initial
        # state: sigma_i = w_i / (A0 Am) from zero state, with w_i the signal theta_i
        # multiplies in the law (from the held pre-start histories on), and
        # phi_i(k) = -B q^-1 sigma_i = -(b0 sigma_i(k-1) + b1 sigma_i(k-2) + b2 sigma_i(k-3)).
        npar = 5 + n
        nrm = alpha_n
        for i in range(npar):
            o = FX_SIG + NSIG * i
            ph = -(b0 * x[c, o] + b1 * x[c, o + 1] + b2 * x[c, o + 2])
            x[c, FX_PHI + i] = ph
            nrm += cp[c, FH_W + i] * ph * ph
        for i in range(npar, NTH):
            x[c, FX_PHI + i] = 0.0

        # MIT step with fuzzy-scaled rates (+ leakage toward nominal, dead zone), then the
        # projection (box, S(1) band, stability of the design and vertex closed loops).
        if fuzzy_on:
            gr = g0 * x[c, FX_G] / G_NOMINAL[0]
            gs = g0 * x[c, FX_G + 1] / G_NOMINAL[1]
            gt = g0 * x[c, FX_G + 2] / G_NOMINAL[2]
        else:
            gr = g0
            gs = g0
            gt = g0
        if g0 > 0.0:
            ee = e
            dz = cp[c, FH_DZ]
            if dz > 0.0:
                # dead zone: no gradient while the model-following error is within the
                # noise (continuous at the edge)
                ee = 0.0 if abs(e) <= dz else (e - dz if e > 0.0 else e + dz)
            k = ts * ee / nrm
            leak = ts * cp[c, FH_LEAK]
            for i in range(npar):
                gam = gr if i < 2 else (gs if i < it0 else gt)
                v = x[c, FX_TH + i] - k * gam * cp[c, FH_W + i] * x[c, FX_PHI + i]
                if leak > 0.0:
                    v -= leak * (x[c, FX_TH + i] - cp[c, FH_THN + i])
                lo = cp[c, FH_LO + i]
                hi = cp[c, FH_HI + i]
                cand[i] = lo if v < lo else (hi if v > hi else v)
            # Unit DC gain by construction. Every channel's plant is a double integrator
            # (A(1) = 0), so the closed loop's steady gain is T(1)/S(1). Independent MIT steps
            # on S and t0 break T(1) = S(1), and S(1) is a small difference of large
            # coefficients that the per-coefficient box does not bound: in flight it drifted to
            # 2.5x nominal, a steady gain of 0.4, and setpoint steps crept in over seconds. So
            # t0 is derived: (t0 + t1) A0(1) = S(1), with t1 still adapted by its MIT gradient;
            # a step that would take the derived t0 out of its box is refused.
            d_s1 = 0.0
            s1n = 0.0
            s1c = 0.0
            for j in range(n + 1):
                d_s1 += cand[2 + j] - cp[c, FH_THN + 2 + j]
                s1n += cp[c, FH_THN + 2 + j]
                s1c += cand[2 + j]
            cand[it0] = (
                cp[c, FH_THN + it0]
                + d_s1 / (1.0 + a01 + a02)
                - (cand[it0 + 1] - cp[c, FH_THN + it0 + 1])
            )
            # The per-coefficient box leaves S(1) free (see above), so bound it too, with the
            # same relative band as the box: the loop's low-frequency gain stays near design.
            band = (cp[c, FH_HI + 2] - cp[c, FH_THN + 2]) / abs(cp[c, FH_THN + 2])
            t0c = cand[it0]
            ok = not (
                abs(s1c - s1n) > band * abs(s1n)
                or t0c < cp[c, FH_LO + it0]
                or t0c > cp[c, FH_HI + it0]
            )
            if ok:
                _rst_polys(cand, n, integ, a01, a02, rt, sv, tv)
                _closed_loop(a1, a2, a3, b0, b1, b2, rt, sv, n, poly)
                ok = schur_stable(poly[: n + 4], radius)
                # Robust projection: the closed loop with every vertex plant of the stated
                # uncertainty set must stay stable too, not only with the design model.
                vrad = cp[c, FH_VRAD]
                for v_ in range(int(cp[c, FH_NV])):
                    if not ok:
                        break
                    o = FH_VA + 6 * v_
                    _closed_loop(
                        cp[c, o], cp[c, o + 1], cp[c, o + 2], cp[c, o + 3], cp[c, o + 4],
                        cp[c, o + 5], rt, sv, n, poly,
                    )  # fmt: skip
                    ok = schur_stable(poly[: n + 4], vrad)
            if ok:
                for i in range(npar):
                    x[c, FX_TH + i] = cand[i]
            else:
                x[c, FX_REJ] += 1.0

        # RST law: R u = T uc - S y, R = Hr R', T = (t0 q + t1) A0 (deg R = deg S = deg T = n)
        _rst_polys(x[c, FX_TH : FX_TH + NTH], n, integ, a01, a02, rt, sv, tv)
        u = 0.0
        for i in range(1, n + 1):
            u -= rt[i] * x[c, FX_UH + i - 1]
        for j in range(n + 1):
            u += tv[j] * uc4[j]
        for j in range(n + 1):
            u -= sv[j] * yv4[j]

        # The paper's Eqs (17)-(19) read literally (an ablation, off by default): the fuzzy
        # gains multiply PID-like terms of e = uc - y added to the RST law, each normalised
        # to its value at e = de = 0, with this step's (delayed) gains.
        if cp[c, FH_TERMS] > 0.5:
            et = ucv - yv
            de_t = (et - (x[c, FX_CH] - x[c, FX_YH])) / ts
            x[c, FX_SUME] += et * ts
            u += (
                cp[c, FH_KP] * x[c, FX_G] / G_NOMINAL[0] * et
                + cp[c, FH_KI] * x[c, FX_G + 1] / G_NOMINAL[1] * x[c, FX_SUME]
                + cp[c, FH_KD] * x[c, FX_G + 2] / G_NOMINAL[2] * de_t
            )

        # Sensitivity filters: drive of each parameter at k (known before u(k) is fed back).
        uh1 = x[c, FX_UH]
        uh2 = x[c, FX_UH + 1]
        uh3 = x[c, FX_UH + 2]
        if integ:
            w[0] = uh1 - uh2  # Hr q^-1 u
            w[1] = uh2 - uh3
        else:
            w[0] = uh1
            w[1] = uh2
        for j in range(n + 1):
            w[2 + j] = yv4[j]
        w[it0] = -(uc4[0] + a01 * uc4[1] + a02 * uc4[2])  # -A0 uc
        w[it0 + 1] = -(uc4[1] + a01 * uc4[2] + a02 * uc4[3])
        for i in range(npar):
            o = FX_SIG + NSIG * i
            sig = w[i]
            for j in range(nd):
                sig -= cp[c, FH_D + j] * x[c, o + j]
            for j in range(NSIG - 1, 0, -1):
                x[c, o + j] = x[c, o + j - 1]
            x[c, o] = sig

        # Fuzzy supervisor for the next step: e = uc - y and its backward difference.
        ef = (ucv - yv) * cp[c, FH_FSC]
        def_ = (ef - x[c, FX_EPREV]) / ts
        x[c, FX_EPREV] = ef
        lookup_gains(gains, e0, e_step, d0, d_step, ef, def_, g)
        x[c, FX_G] = g[0]
        x[c, FX_G + 1] = g[1]
        x[c, FX_G + 2] = g[2]

        # Shift histories (newest first).
        for i in range(2, 0, -1):
            x[c, FX_YMH + i] = x[c, FX_YMH + i - 1]
            x[c, FX_UMH + i] = x[c, FX_UMH + i - 1]
            x[c, FX_UH + i] = x[c, FX_UH + i - 1]
            x[c, FX_YH + i] = x[c, FX_YH + i - 1]
            x[c, FX_CH + i] = x[c, FX_CH + i - 1]
        x[c, FX_YMH] = ym
        x[c, FX_UMH] = um
        x[c, FX_UH] = u
        x[c, FX_YH] = yv
        x[c, FX_CH] = ucv
        x[c, FX_YPREV] = ya
        x[c, FX_E] = e
        x[c, FX_YM] = ym + x[c, FX_ORG]
        x[c, FX_U] = u
        u_out[c] = u
    return True


@cached_njit
def _rst_polys(th, n, integ, a01, a02, rt, sv, tv):  # pragma: no cover - compiled
    """R = Hr R' (monic, deg n), S (deg n) and T = (t0 q + t1) A0 (deg n) from theta."""
    r0 = th[0]
    r1 = th[1]
    rt[0] = 1.0
    if integ:  # (q - 1)(q^2 + r0 q + r1)
        rt[1] = r0 - 1.0
        rt[2] = r1 - r0
        rt[3] = -r1
    else:
        rt[1] = r0
        rt[2] = r1
        rt[3] = 0.0
    for j in range(4):
        sv[j] = th[2 + j] if j <= n else 0.0
    t0 = th[3 + n]
    t1 = th[4 + n]
    # (t0 q + t1)(q^(n-1) + a01 q^(n-2) + a02), a02 = 0 when n = 2
    tv[0] = t0
    tv[1] = t0 * a01 + t1
    tv[2] = t0 * a02 + t1 * a01
    tv[3] = t1 * a02
    if n == 2:
        tv[3] = 0.0


# ---- adaptive RST baseline: constants ----
AR_D = 0  # d1..d5 of A0 Am
AR_AM1 = 5  # Am(1)
AR_A0 = 6  # a0c, A0 = q + a0c
AR_AFIX = 7  # design a1 a2 a3 (used when structured)
AR_WRAP = 10
AR_RECENTRE = 11
AR_D6 = 12  # d6 of A0 Am (integral action: deg A0 Am = 6)
AR_A02 = 13  # a02, A0 = q^2 + a0c q + a02 (integral action)
AR_INT = 14  # 1.0: integral action, the fixed factor Hr = q - 1 in R
AR_NCP = 15

# ---- adaptive RST baseline: state ----
AX_TH = 0  # estimates a1 a2 a3 b0 b1 b2
AX_P = 6  # covariance, 6x6 row-major
AX_RS = 42  # r0 r1 s0 s1 s2 t0 t1 in use
AX_UH = 49  # u(k-1..k-3)
AX_YH = 52  # y(k-1..k-3)
AX_CH = 55  # uc(k-1..k-2)
AX_YPREV = 57
AX_EPS = 58  # last prediction error
AX_COND = 59  # last Sylvester condition number (1-norm)
AX_KEPT = 60  # re-solves refused (ill-conditioned or no DC gain)
AX_U = 61
AX_ORG = 62
AX_S3 = 63  # s3 in use (integral action: deg S = 3)
AX_CH3 = 64  # uc(k-3) (integral action)
AX_NX = 65


@cached_njit
def _inverse_cond(m):  # pragma: no cover - compiled
    """``(inverse, 1-norm condition number)`` of the Sylvester matrix ``m``; the condition is
    inf when ``m`` is singular (A and B share a root) or its determinant is not finite, and the
    caller then keeps the previous controller."""
    n = m.shape[0]
    det = np.linalg.det(m)
    if det == 0.0 or not math.isfinite(det):
        # same array type as inv()'s (Fortran order): one layout, so the caller's product
        # compiles to the same BLAS call as when the inverse was computed inline
        return np.asfortranarray(m), np.inf
    minv = np.linalg.inv(m)
    n1 = 0.0
    ni = 0.0
    for j in range(n):
        s = 0.0
        si = 0.0
        for i in range(n):
            s += abs(m[i, j])
            si += abs(minv[i, j])
        n1 = max(n1, s)
        ni = max(ni, si)
    return minv, n1 * ni


@cached_njit
def _resolve_rst(a1, a2, a3, b0, b1, b2, cp_row, rs):  # pragma: no cover - compiled
    """Diophantine A R + B S = A0 Am by the 5x5 Sylvester system; returns cond_1 (inf if
    refused). ``rs`` is only overwritten on success."""
    m = np.zeros((5, 5))
    m[0, 0] = 1.0
    m[0, 2] = b0
    m[1, 0] = a1
    m[1, 1] = 1.0
    m[1, 2] = b1
    m[1, 3] = b0
    m[2, 0] = a2
    m[2, 1] = a1
    m[2, 2] = b2
    m[2, 3] = b1
    m[2, 4] = b0
    m[3, 0] = a3
    m[3, 1] = a2
    m[3, 3] = b2
    m[3, 4] = b1
    m[4, 1] = a3
    m[4, 4] = b2
    bsum = b0 + b1 + b2
    if not (abs(bsum) > 1e-300) or not np.all(np.isfinite(m)):
        return np.inf
    minv, cond = _inverse_cond(m)
    if not (cond < 1e8):
        return cond
    rhs = np.empty(5)
    rhs[0] = cp_row[AR_D] - a1
    rhs[1] = cp_row[AR_D + 1] - a2
    rhs[2] = cp_row[AR_D + 2] - a3
    rhs[3] = cp_row[AR_D + 3]
    rhs[4] = cp_row[AR_D + 4]
    sol = minv @ rhs
    for i in range(5):
        if not math.isfinite(sol[i]):
            return np.inf
    for i in range(5):
        rs[i] = sol[i]
    rs[5] = cp_row[AR_AM1] / bsum
    rs[6] = 0.0
    return cond


@cached_njit
def _resolve_rst_integral(a1, a2, a3, b0, b1, b2, cp_row, rs):  # pragma: no cover - compiled
    """With integral action: ``A Hr R' + B S = A0 Am`` (Hr = q - 1, R' monic deg 2, S deg 3,
    deg A0 Am = 6) by the 6x6 Sylvester system; ``rs`` = r0 r1 s0 s1 s2 t0 t1 s3 (r0, r1 of
    R'). Returns cond_1 (inf if refused); ``rs`` is only overwritten on success."""
    # A' = A (q - 1) = q^4 + c1 q^3 + c2 q^2 + c3 q + c4
    c1 = a1 - 1.0
    c2 = a2 - a1
    c3 = a3 - a2
    c4 = -a3
    m = np.zeros((6, 6))
    ap = (1.0, c1, c2, c3, c4)
    for j in range(2):  # r_j multiplies A' q^(1 - j): row i + j (below the leading power)
        for i in range(5):
            m[i + j, j] = ap[i]
    bb = (b0, b1, b2)
    for j in range(4):  # s_j multiplies B q^(3 - j): row i + j
        for i in range(3):
            m[i + j, 2 + j] = bb[i]
    bsum = b0 + b1 + b2
    if not (abs(bsum) > 1e-300) or not np.all(np.isfinite(m)):
        return np.inf
    minv, cond = _inverse_cond(m)
    if not (cond < 1e8):
        return cond
    rhs = np.empty(6)
    rhs[0] = cp_row[AR_D] - c1
    rhs[1] = cp_row[AR_D + 1] - c2
    rhs[2] = cp_row[AR_D + 2] - c3
    rhs[3] = cp_row[AR_D + 3] - c4
    rhs[4] = cp_row[AR_D + 4]
    rhs[5] = cp_row[AR_D6]
    sol = minv @ rhs
    for i in range(6):
        if not math.isfinite(sol[i]):
            return np.inf
    for i in range(5):
        rs[i] = sol[i]
    rs[5] = cp_row[AR_AM1] / bsum
    rs[6] = 0.0
    rs[7] = sol[5]
    return cond


@cached_njit
def arst_step(
    cp, x, y, uc, lam, dead_zone, trace_max, structured, adapt, u_out
):  # pragma: no cover
    """One sample of the indirect self-tuning regulator for every channel.

    RLS with forgetting ``lam`` on ``y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3) + b0 u(k-1) +
    b1 u(k-2) + b2 u(k-3)``, then the Diophantine is re-solved with the estimates (the old
    R, S are kept when the solve is ill-conditioned). Returns False if an input is not finite.
    """
    n = cp.shape[0]
    for c in range(n):
        if not (math.isfinite(y[c]) and math.isfinite(uc[c])):
            return False
    phi = np.empty(6)
    pphi = np.empty(6)
    rs = np.empty(8)
    for c in range(n):
        if cp[c, AR_WRAP] > 0.5:
            ya = x[c, AX_YPREV] + _wrap_pi(y[c] - x[c, AX_YPREV])
            uca = ya + _wrap_pi(uc[c] - ya)
        else:
            ya = y[c]
            uca = uc[c]
        if abs(ya - x[c, AX_ORG]) > cp[c, AR_RECENTRE]:
            delta = ya - x[c, AX_ORG]
            x[c, AX_ORG] += delta
            for i in range(3):
                x[c, AX_YH + i] -= delta
            for i in range(2):
                x[c, AX_CH + i] -= delta
            x[c, AX_CH3] -= delta
        yv = ya - x[c, AX_ORG]
        ucv = uca - x[c, AX_ORG]
        phi[0] = -x[c, AX_YH]
        phi[1] = -x[c, AX_YH + 1]
        phi[2] = -x[c, AX_YH + 2]
        phi[3] = x[c, AX_UH]
        phi[4] = x[c, AX_UH + 1]
        phi[5] = x[c, AX_UH + 2]
        target = yv
        i0 = 0
        if structured:
            # A fixed: regress y + a1 y(k-1) + ... on the u history only.
            target = yv - (
                phi[0] * cp[c, AR_AFIX] + phi[1] * cp[c, AR_AFIX + 1] + phi[2] * cp[c, AR_AFIX + 2]
            )
            i0 = 3
        pred = 0.0
        for i in range(i0, 6):
            pred += phi[i] * x[c, AX_TH + i]
        eps = target - pred
        x[c, AX_EPS] = eps
        updated = adapt and abs(eps) > dead_zone
        if updated:
            den = lam
            for i in range(i0, 6):
                s = 0.0
                for j in range(i0, 6):
                    s += x[c, AX_P + 6 * i + j] * phi[j]
                pphi[i] = s
                den += phi[i] * s
            tr = 0.0
            for i in range(i0, 6):
                x[c, AX_TH + i] += pphi[i] * eps / den
                for j in range(i0, 6):
                    v = (x[c, AX_P + 6 * i + j] - pphi[i] * pphi[j] / den) / lam
                    x[c, AX_P + 6 * i + j] = v
                tr += x[c, AX_P + 7 * i]
            if tr > trace_max:
                f = trace_max / tr
                for i in range(i0, 6):
                    for j in range(i0, 6):
                        x[c, AX_P + 6 * i + j] *= f
        if structured:
            a1 = cp[c, AR_AFIX]
            a2 = cp[c, AR_AFIX + 1]
            a3 = cp[c, AR_AFIX + 2]
        else:
            a1 = x[c, AX_TH]
            a2 = x[c, AX_TH + 1]
            a3 = x[c, AX_TH + 2]
        # Re-solve the Diophantine for the new estimates (unchanged estimates, same answer).
        integral = cp[c, AR_INT] > 0.5
        if updated:
            for i in range(7):
                rs[i] = x[c, AX_RS + i]
            rs[7] = x[c, AX_S3]
            if integral:
                cond = _resolve_rst_integral(
                    a1, a2, a3, x[c, AX_TH + 3], x[c, AX_TH + 4], x[c, AX_TH + 5], cp[c], rs
                )
            else:
                cond = _resolve_rst(
                    a1, a2, a3, x[c, AX_TH + 3], x[c, AX_TH + 4], x[c, AX_TH + 5], cp[c], rs
                )
            x[c, AX_COND] = cond
            if cond < 1e8:
                for i in range(7):
                    x[c, AX_RS + i] = rs[i]
                x[c, AX_S3] = rs[7]
            else:
                x[c, AX_KEPT] += 1.0
        r0 = x[c, AX_RS]
        r1 = x[c, AX_RS + 1]
        s0 = x[c, AX_RS + 2]
        s1 = x[c, AX_RS + 3]
        s2 = x[c, AX_RS + 4]
        t0 = x[c, AX_RS + 5]
        t1 = x[c, AX_RS + 6]
        a0c = cp[c, AR_A0]
        if integral:
            # R = (q - 1) R' = q^3 + (r0 - 1) q^2 + (r1 - r0) q - r1, S deg 3,
            # T = (t0 q + t1)(q^2 + a0c q + a02)
            a02 = cp[c, AR_A02]
            s3 = x[c, AX_S3]
            u = (
                -(r0 - 1.0) * x[c, AX_UH]
                - (r1 - r0) * x[c, AX_UH + 1]
                + r1 * x[c, AX_UH + 2]
                + t0 * ucv
                + (t0 * a0c + t1) * x[c, AX_CH]
                + (t0 * a02 + t1 * a0c) * x[c, AX_CH + 1]
                + t1 * a02 * x[c, AX_CH3]
                - s0 * yv
                - s1 * x[c, AX_YH]
                - s2 * x[c, AX_YH + 1]
                - s3 * x[c, AX_YH + 2]
            )
        else:
            u = (
                -r0 * x[c, AX_UH]
                - r1 * x[c, AX_UH + 1]
                + t0 * ucv
                + (t0 * a0c + t1) * x[c, AX_CH]
                + t1 * a0c * x[c, AX_CH + 1]
                - s0 * yv
                - s1 * x[c, AX_YH]
                - s2 * x[c, AX_YH + 1]
            )
        x[c, AX_UH + 2] = x[c, AX_UH + 1]
        x[c, AX_UH + 1] = x[c, AX_UH]
        x[c, AX_UH] = u
        x[c, AX_YH + 2] = x[c, AX_YH + 1]
        x[c, AX_YH + 1] = x[c, AX_YH]
        x[c, AX_YH] = yv
        x[c, AX_CH3] = x[c, AX_CH + 1]
        x[c, AX_CH + 1] = x[c, AX_CH]
        x[c, AX_CH] = ucv
        x[c, AX_YPREV] = ya
        x[c, AX_U] = u
        u_out[c] = u
    return True
