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

import numba
import numpy as np

from autopilot.control.fuzzy import lookup_gains
from autopilot.control.polynomials import schur_stable

# ---- F-Hybrid constants (per channel row) ----
FH_A = 0  # a1 a2 a3 of the design model
FH_B = 3  # b0 b1 b2
FH_D = 6  # d1..d5 of A0 Am (sensitivity-filter denominator of u and y)
FH_M = 11  # m1..m4 of Am (sensitivity-filter denominator of uc)
FH_A0 = 15  # a0c with A0 = q + a0c
FH_THN = 16  # nominal (r0 r1 s0 s1 s2 t0 t1)
FH_LO = 23  # projection box, lower
FH_HI = 30  # projection box, upper
FH_WRAP = 37  # 1.0: angle channel that wraps at +-pi (yaw)
FH_FSC = 38  # fuzzy input scale: deg per rad (angles) or 1 per m (altitude)
FH_RECENTRE = 39  # move the channel origin once |y - origin| exceeds this (inf = never)
FH_W = 40  # per-coefficient metric of the MIT step (1 = plain; theta_nom^2 = relative)
FH_NCP = 47

# ---- F-Hybrid state (per channel row) ----
FX_TH = 0  # (r0 r1 s0 s1 s2 t0 t1) in use
FX_UH = 7  # u(k-1), u(k-2)
FX_YH = 9  # y(k-1), y(k-2)   (unwrapped)
FX_CH = 11  # uc(k-1), uc(k-2)
FX_YMH = 13  # ym(k-1..k-3): reference model output
FX_UMH = 16  # um(k-1..k-3): reference model input
FX_ZU = 19  # z_u(k-1..k-5), z = x / (A0 Am) shifted so phi(k) needs no future input
FX_ZY = 24  # z_y(k-1..k-5)
FX_ZC = 29  # z_c(k-1..k-4), z = uc / Am shifted
FX_G = 33  # G_R, G_S, G_T for this step (computed one step earlier: "delayed gains")
FX_EPREV = 36  # previous fuzzy error (scaled units)
FX_YPREV = 37  # previous unwrapped output
FX_PHI = 38  # last sensitivity vector (7)
FX_E = 45  # last MIT error y - ym
FX_YM = 46  # last reference-model output
FX_REJ = 47  # number of updates refused by the stability projection
FX_U = 48  # last control output
FX_ORG = 49  # channel origin: y, uc enter the loop as deviations from it (yaw, altitude)
FX_NX = 50

G_NOMINAL = (2.0 / 3.0, 0.5, 0.5)
"""Supervisor output at e = de = 0 (interpretation A): the rates are scaled by G/G_NOMINAL."""


@numba.njit(cache=True, inline="always")
def _wrap_pi(a):  # pragma: no cover - compiled
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _fh_shift(cp, x, c, delta):  # pragma: no cover - compiled
    """Move channel c's origin by ``delta``: every level state drops by delta (filters by
    delta times their DC gain), so the loop's future is exactly as before."""
    x[c, FX_ORG] += delta
    for i in range(2):
        x[c, FX_YH + i] -= delta
        x[c, FX_CH + i] -= delta
    for i in range(3):
        x[c, FX_YMH + i] -= delta
    d1 = 1.0
    for i in range(5):
        d1 += cp[c, FH_D + i]
    m1 = 1.0
    for i in range(4):
        m1 += cp[c, FH_M + i]
    for i in range(5):
        x[c, FX_ZY + i] -= delta / d1
    for i in range(4):
        x[c, FX_ZC + i] -= delta / m1


@numba.njit(cache=True)
def fhybrid_step(
    cp, x, y, uc, gains, e0, e_step, d0, d_step, ts, alpha_n, radius, fuzzy_on, g0, u_out
):  # pragma: no cover - compiled
    """One F-Hybrid sample for every channel (RST + normalised MIT + fuzzy-scaled rates).

    ``y`` and ``uc`` are the measured outputs and references (rad or m); ``u_out`` receives the
    channel inputs (N m or N). Returns False (and changes nothing) if an input is not finite.
    """
    n = cp.shape[0]
    for c in range(n):
        if not (math.isfinite(y[c]) and math.isfinite(uc[c])):
            return False
    g = np.empty(3)
    cand = np.empty(7)
    poly = np.empty(6)
    for c in range(n):
        a1 = cp[c, FH_A]
        a2 = cp[c, FH_A + 1]
        a3 = cp[c, FH_A + 2]
        b0 = cp[c, FH_B]
        b1 = cp[c, FH_B + 1]
        b2 = cp[c, FH_B + 2]
        a0c = cp[c, FH_A0]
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

        # Reference model: design plant under the nominal RST, same initial condition.
        ym = (
            -a1 * x[c, FX_YMH]
            - a2 * x[c, FX_YMH + 1]
            - a3 * x[c, FX_YMH + 2]
            + b0 * x[c, FX_UMH]
            + b1 * x[c, FX_UMH + 1]
            + b2 * x[c, FX_UMH + 2]
        )
        tn0 = cp[c, FH_THN + 5]
        tn1 = cp[c, FH_THN + 6]
        um = (
            -cp[c, FH_THN] * x[c, FX_UMH]
            - cp[c, FH_THN + 1] * x[c, FX_UMH + 1]
            + tn0 * ucv
            + (tn0 * a0c + tn1) * x[c, FX_CH]
            + tn1 * a0c * x[c, FX_CH + 1]
            - cp[c, FH_THN + 2] * ym
            - cp[c, FH_THN + 3] * x[c, FX_YMH]
            - cp[c, FH_THN + 4] * x[c, FX_YMH + 1]
        )
        e = yv - ym

        # Sensitivity filters (strictly proper: z(k) needs inputs up to k-1 only).
        zu0 = x[c, FX_UH]
        zy0 = x[c, FX_YH]
        for i in range(5):
            zu0 -= cp[c, FH_D + i] * x[c, FX_ZU + i]
            zy0 -= cp[c, FH_D + i] * x[c, FX_ZY + i]
        zc0 = x[c, FX_CH]
        for i in range(4):
            zc0 -= cp[c, FH_M + i] * x[c, FX_ZC + i]
        zu1 = x[c, FX_ZU]
        zu2 = x[c, FX_ZU + 1]
        zu3 = x[c, FX_ZU + 2]
        zu4 = x[c, FX_ZU + 3]
        zy1 = x[c, FX_ZY]
        zy2 = x[c, FX_ZY + 1]
        zy3 = x[c, FX_ZY + 2]
        zy4 = x[c, FX_ZY + 3]
        zc1 = x[c, FX_ZC]
        zc2 = x[c, FX_ZC + 1]
        zc3 = x[c, FX_ZC + 2]
        p0 = -(b0 * zu1 + b1 * zu2 + b2 * zu3)  # -B q / (A0 Am) u
        p1 = -(b0 * zu2 + b1 * zu3 + b2 * zu4)  # -B / (A0 Am) u
        p2 = -(b0 * zy0 + b1 * zy1 + b2 * zy2)  # -B q^2 / (A0 Am) y
        p3 = -(b0 * zy1 + b1 * zy2 + b2 * zy3)  # -B q / (A0 Am) y
        p4 = -(b0 * zy2 + b1 * zy3 + b2 * zy4)  # -B / (A0 Am) y
        p5 = b0 * zc0 + b1 * zc1 + b2 * zc2  # B q / Am uc
        p6 = b0 * zc1 + b1 * zc2 + b2 * zc3  # B / Am uc
        x[c, FX_PHI] = p0
        x[c, FX_PHI + 1] = p1
        x[c, FX_PHI + 2] = p2
        x[c, FX_PHI + 3] = p3
        x[c, FX_PHI + 4] = p4
        x[c, FX_PHI + 5] = p5
        x[c, FX_PHI + 6] = p6
        nrm = alpha_n
        for i in range(7):
            nrm += cp[c, FH_W + i] * x[c, FX_PHI + i] * x[c, FX_PHI + i]

        # MIT step with fuzzy-scaled rates, then projection (box + stability).
        if fuzzy_on:
            gr = g0 * x[c, FX_G] / G_NOMINAL[0]
            gs = g0 * x[c, FX_G + 1] / G_NOMINAL[1]
            gt = g0 * x[c, FX_G + 2] / G_NOMINAL[2]
        else:
            gr = g0
            gs = g0
            gt = g0
        k = ts * e / nrm
        for i in range(7):
            gam = gr if i < 2 else (gs if i < 5 else gt)
            v = x[c, FX_TH + i] - k * gam * cp[c, FH_W + i] * x[c, FX_PHI + i]
            lo = cp[c, FH_LO + i]
            hi = cp[c, FH_HI + i]
            cand[i] = lo if v < lo else (hi if v > hi else v)
        # Unit DC gain by construction. Every channel's plant is a double integrator
        # (A(1) = 0), so the closed loop's steady gain is T(1)/S(1). Independent MIT steps on
        # s0..s2 and t0 break T(1) = S(1), and S(1) is a small difference of large
        # coefficients that the per-coefficient box does not bound: in flight it drifted to
        # 2.5x nominal, a steady gain of 0.4, and setpoint steps crept in over seconds. So t0
        # is derived: (t0 + t1) A0(1) = S(1), with t1 still adapted by its MIT gradient; a
        # step that would take the derived t0 out of its box is refused like an unstable one.
        # (in deviations from the nominal design, which has T(1) = S(1), so that a step that
        # moves nothing leaves t0 exactly nominal)
        d_s1 = (
            (cand[2] - cp[c, FH_THN + 2])
            + (cand[3] - cp[c, FH_THN + 3])
            + (cand[4] - cp[c, FH_THN + 4])
        )
        cand[5] = cp[c, FH_THN + 5] + d_s1 / (1.0 + a0c) - (cand[6] - cp[c, FH_THN + 6])
        r0 = cand[0]
        r1 = cand[1]
        s0 = cand[2]
        s1 = cand[3]
        s2 = cand[4]
        # A R + B S with the design A, B (deg 5, monic)
        poly[0] = 1.0
        poly[1] = a1 + r0 + b0 * s0
        poly[2] = a2 + a1 * r0 + r1 + b0 * s1 + b1 * s0
        poly[3] = a3 + a2 * r0 + a1 * r1 + b0 * s2 + b1 * s1 + b2 * s0
        poly[4] = a3 * r0 + a2 * r1 + b1 * s2 + b2 * s1
        poly[5] = a3 * r1 + b2 * s2
        # The per-coefficient box leaves S(1) free (see above), so bound it too, with the
        # same relative band as the box: the loop's low-frequency gain stays near its design.
        s1n = cp[c, FH_THN + 2] + cp[c, FH_THN + 3] + cp[c, FH_THN + 4]
        s1c = s0 + s1 + s2
        band = (cp[c, FH_HI + 2] - cp[c, FH_THN + 2]) / abs(cp[c, FH_THN + 2])
        t0c = cand[5]
        if abs(s1c - s1n) > band * abs(s1n) or t0c < cp[c, FH_LO + 5] or t0c > cp[c, FH_HI + 5]:
            x[c, FX_REJ] += 1.0
        elif schur_stable(poly, radius):
            for i in range(7):
                x[c, FX_TH + i] = cand[i]
        else:
            x[c, FX_REJ] += 1.0

        # RST law: R u = T uc - S y, T = (t0 q + t1) A0
        r0 = x[c, FX_TH]
        r1 = x[c, FX_TH + 1]
        s0 = x[c, FX_TH + 2]
        s1 = x[c, FX_TH + 3]
        s2 = x[c, FX_TH + 4]
        t0 = x[c, FX_TH + 5]
        t1 = x[c, FX_TH + 6]
        u = (
            -r0 * x[c, FX_UH]
            - r1 * x[c, FX_UH + 1]
            + t0 * ucv
            + (t0 * a0c + t1) * x[c, FX_CH]
            + t1 * a0c * x[c, FX_CH + 1]
            - s0 * yv
            - s1 * x[c, FX_YH]
            - s2 * x[c, FX_YH + 1]
        )

        # Fuzzy supervisor for the next step: e = uc - y and its backward difference.
        ef = (ucv - yv) * cp[c, FH_FSC]
        def_ = (ef - x[c, FX_EPREV]) / ts
        x[c, FX_EPREV] = ef
        lookup_gains(gains, e0, e_step, d0, d_step, ef, def_, g)
        x[c, FX_G] = g[0]
        x[c, FX_G + 1] = g[1]
        x[c, FX_G + 2] = g[2]

        # Shift histories (newest first).
        for i in range(4, 0, -1):
            x[c, FX_ZU + i] = x[c, FX_ZU + i - 1]
            x[c, FX_ZY + i] = x[c, FX_ZY + i - 1]
        x[c, FX_ZU] = zu0
        x[c, FX_ZY] = zy0
        for i in range(3, 0, -1):
            x[c, FX_ZC + i] = x[c, FX_ZC + i - 1]
        x[c, FX_ZC] = zc0
        x[c, FX_YMH + 2] = x[c, FX_YMH + 1]
        x[c, FX_YMH + 1] = x[c, FX_YMH]
        x[c, FX_YMH] = ym
        x[c, FX_UMH + 2] = x[c, FX_UMH + 1]
        x[c, FX_UMH + 1] = x[c, FX_UMH]
        x[c, FX_UMH] = um
        x[c, FX_UH + 1] = x[c, FX_UH]
        x[c, FX_UH] = u
        x[c, FX_YH + 1] = x[c, FX_YH]
        x[c, FX_YH] = yv
        x[c, FX_CH + 1] = x[c, FX_CH]
        x[c, FX_CH] = ucv
        x[c, FX_YPREV] = ya
        x[c, FX_E] = e
        x[c, FX_YM] = ym + x[c, FX_ORG]
        x[c, FX_U] = u
        u_out[c] = u
    return True


# ---- adaptive RST baseline: constants ----
AR_D = 0  # d1..d5 of A0 Am
AR_AM1 = 5  # Am(1)
AR_A0 = 6  # a0c, A0 = q + a0c
AR_AFIX = 7  # design a1 a2 a3 (used when structured)
AR_WRAP = 10
AR_RECENTRE = 11
AR_NCP = 12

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
AX_NX = 63


@numba.njit(cache=True)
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
    # Singular (A and B share a root) or nearly so: keep the previous controller.
    det = np.linalg.det(m)
    if det == 0.0 or not math.isfinite(det):
        return np.inf
    minv = np.linalg.inv(m)
    n1 = 0.0
    ni = 0.0
    for j in range(5):
        s = 0.0
        si = 0.0
        for i in range(5):
            s += abs(m[i, j])
            si += abs(minv[i, j])
        n1 = max(n1, s)
        ni = max(ni, si)
    cond = n1 * ni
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


@numba.njit(cache=True)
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
    rs = np.empty(7)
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
        if updated:
            for i in range(7):
                rs[i] = x[c, AX_RS + i]
            cond = _resolve_rst(
                a1, a2, a3, x[c, AX_TH + 3], x[c, AX_TH + 4], x[c, AX_TH + 5], cp[c], rs
            )
            x[c, AX_COND] = cond
            if cond < 1e8:
                for i in range(7):
                    x[c, AX_RS + i] = rs[i]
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
        x[c, AX_CH + 1] = x[c, AX_CH]
        x[c, AX_CH] = ucv
        x[c, AX_YPREV] = ya
        x[c, AX_U] = u
        u_out[c] = u
    return True
