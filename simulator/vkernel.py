"""The physics step for many vehicles at once, vectorised across vehicles (SIMD lanes).

The same arithmetic as :func:`simulator.kernel.substep`, operation for operation and in the same
order, so every vehicle's result is bit-identical to a single run (tests compare them). What
differs is the layout and the loop order: vehicles sit in *blocks* of ``W`` lanes, and a block
is one flat float64 array of ``ROWS`` rows of ``W`` values (structure of arrays), holding the
state, the inputs, the parameters and the scratch of the step. Every loop over lanes touches
rows of that one array at compile-time offsets, so LLVM can prove the lanes independent and
vectorise the loop (AVX2/AVX-512: 4 or 8 vehicles per instruction) without runtime alias
checks.

The common path (fast integrator, tail moving less than 0.05 rad in a substep, airborne) runs
vectorised. The rare paths run the scalar kernel itself on that lane, so they cannot drift from
it: a lane in RK4 mode or whose tail moves more than 0.05 rad within a substep (where
``_sincos_near`` takes exact trig) is redone from its saved state with ``kernel.substep``; a
lane at or below the ground plane gets ``kernel._ground_contact``; rotor-angle wrapping uses
the same expression as the kernel.

IEEE arithmetic is the same in a SIMD lane as in a scalar register (no fast-math: numba does
not contract or reassociate floating point unless asked), and the transcendental calls (sin,
cos of the tail angle, exp in the step constants) are the same libm calls. With Intel SVML
enabled numba would map vectorised sin/cos to SVML, whose last bits differ from libm's:
:data:`EXACT` is False then and :mod:`simulator.batch` uses the scalar kernel instead.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from simulator import kernel as K
from simulator.layout import (
    NP,
    NU,
    NX,
    P_ARM,
    P_AVIONICS_A,
    P_BETA,
    P_BR0,
    P_BR1,
    P_CAP_C,
    P_CELLS,
    P_DRAG,
    P_ESC_KP,
    P_G,
    P_GYRO,
    P_INV_IX,
    P_INV_IY,
    P_INV_IZ,
    P_INV_JR,
    P_INV_MASS,
    P_INV_SERVO_TAU,
    P_IX,
    P_IY,
    P_IZ,
    P_JR,
    P_KE,
    P_KF,
    P_KM,
    P_KT,
    P_MODE,
    P_RES,
    P_SERVO_LIM,
    P_WMAX,
    U_ALPHA_CMD,
    U_EFF0,
    U_SERVO_STUCK,
    U_SERVO_STUCK_RAD,
    U_TAU_X,
    U_TAU_Y,
    U_TAU_Z,
    U_WIND_D,
    U_WIND_E,
    U_WIND_N,
    U_WREF0,
    X_ALPHA,
    X_BI,
    X_BQ,
    X_BV1,
    X_GROUND,
    X_I0,
    X_P,
    X_PD,
    X_PE,
    X_PN,
    X_Q,
    X_QW,
    X_QX,
    X_QY,
    X_QZ,
    X_R,
    X_TH0,
    X_VD,
    X_VE,
    X_VN,
    X_W0,
)
from trirotor_jit import cached_njit

EXACT = not bool(getattr(numba.config, "USING_SVML", False))
"""True when vectorised code calls the same libm as scalar code (no SVML): batch == single."""

W = 32
"""Lanes (vehicles) per block. A block's rows fit in the L1/L2 cache for all substeps of a
call; a multiple of 8 so AVX-512 and AVX2 both fill whole registers."""

# --- rows of a block (each row holds one quantity for the W lanes)
R_X = 0  # state, NX rows (layout.X_*)
R_X0 = R_X + NX  # the state at the start of the substep (a redone lane starts from it)
R_K1 = R_X0 + NX  # Runge-Kutta stages, NX rows each
R_K2 = R_K1 + NX
R_XT = R_K2 + NX  # the stage argument
R_KS = R_XT + NX  # the stage result
R_U = R_KS + NX  # inputs, NU rows (layout.U_*)
R_P = R_U + NU  # parameters, NP rows (layout.P_*)
R_C = R_P + NP  # step constants (kernel.step_constants), 3 rows
R_VB = R_C + 3  # battery terminal voltage at the substep start
R_VM = R_VB + 1  # ESC voltages, 3 rows
R_IF = R_VM + 3  # exact mean currents over the substep, 3 rows
R_IN = R_IF + 3  # currents at the end of the substep, 3 rows
R_A0 = R_IN + 3  # tail angle at the substep start and its sine and cosine
R_S0 = R_A0 + 1
R_C0 = R_S0 + 1
R_REDO = R_C0 + 1  # > 0.5: this lane leaves the vector path; redo it with kernel.substep
ROWS = R_REDO + 1

SIN60 = K.SIN60
TWO_PI = K.TWO_PI
D1 = -1.0  # spin senses, as in simulator.kernel
D2 = 1.0
D3 = 1.0
_OCV_N = 20
OCV_UNIFORM_V = K.OCV_UNIFORM_V
OVERDRAW_FRACTION = K.OVERDRAW_FRACTION


def new_blocks(n: int) -> np.ndarray:
    """Zeroed storage for n vehicles: (ceil(n / W), ROWS * W)."""
    return np.zeros(((n + W - 1) // W, ROWS * W))


@cached_njit(error_model="numpy")
def _stage(b, nl):
    """One Runge-Kutta stage for lanes 0..nl-1: kernel.rhs (fast mode) of the state in rows
    R_XT into rows R_KS, with kernel._sincos_near's series for the tail angle. A lane whose
    tail moved more than 0.05 rad from the substep start (where the kernel takes exact trig)
    is flagged for a redo. Fixed rows, so LLVM sees every lane independent and vectorises
    (a helper function taking the array would bring reference counting into the loop)."""
    for v in range(nl):
        s = R_XT * W + v
        p0 = R_P * W + v
        u0 = R_U * W + v
        vn = b[s + X_VN * W]
        ve = b[s + X_VE * W]
        vd = b[s + X_VD * W]
        qw = b[s + X_QW * W]
        qx = b[s + X_QX * W]
        qy = b[s + X_QY * W]
        qz = b[s + X_QZ * W]
        pr = b[s + X_P * W]
        qr = b[s + X_Q * W]
        rr = b[s + X_R * W]
        w1 = b[s + X_W0 * W]
        w2 = b[s + (X_W0 + 1) * W]
        w3 = b[s + (X_W0 + 2) * W]
        alpha = b[s + X_ALPHA * W]
        c1 = b[R_IF * W + v]
        c2 = b[(R_IF + 1) * W + v]
        c3 = b[(R_IF + 2) * W + v]
        e1 = b[u0 + U_EFF0 * W]
        e2 = b[u0 + (U_EFF0 + 1) * W]
        e3 = b[u0 + (U_EFF0 + 2) * W]
        ix = b[p0 + P_IX * W]
        iy = b[p0 + P_IY * W]
        iz = b[p0 + P_IZ * W]
        l = b[p0 + P_ARM * W]
        kf = b[p0 + P_KF * W]
        km = b[p0 + P_KM * W]
        jr = b[p0 + P_JR * W]
        ijr = b[p0 + P_INV_JR * W]
        kt = b[p0 + P_KT * W]
        beta = b[p0 + P_BETA * W]

        # _sincos_near(alpha, a0, s0, c0)
        a0 = b[R_A0 * W + v]
        s0 = b[R_S0 * W + v]
        c0 = b[R_C0 * W + v]
        dd = alpha - a0
        r = R_REDO * W + v
        b[r] = 1.0 if abs(dd) > 0.05 else b[r]
        d2 = dd * dd
        sd = dd * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
        sa = s0 * cd + c0 * sd
        ca = c0 * cd - s0 * sd

        bb = l * SIN60
        s2 = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
        r01 = s2 * (qx * qy - qw * qz)
        r02 = s2 * (qx * qz + qw * qy)
        r11 = 1.0 - s2 * (qx * qx + qz * qz)
        r12 = s2 * (qy * qz - qw * qx)
        r21 = s2 * (qy * qz + qw * qx)
        r22 = 1.0 - s2 * (qx * qx + qy * qy)
        tm1 = kt * c1 - beta * w1
        tm2 = kt * c2 - beta * w2
        tm3 = kt * c3 - beta * w3
        lim = b[p0 + P_SERVO_LIM * W]
        cmd = min(max(b[u0 + U_ALPHA_CMD * W], -lim), lim)
        dfree = (cmd - alpha) * b[p0 + P_INV_SERVO_TAU * W]
        dalpha = 0.0 if b[u0 + U_SERVO_STUCK * W] > 0.5 else dfree
        t1 = e1 * kf * w1 * abs(w1)
        t2 = e2 * kf * w2 * abs(w2)
        t3 = e3 * kf * w3 * abs(w3)
        fby = t3 * sa
        fbz = -(t1 + t2 + t3 * ca)
        cdr = b[p0 + P_DRAG * W]
        fn = r01 * fby + r02 * fbz - cdr * (vn - b[u0 + U_WIND_N * W])
        fe = r11 * fby + r12 * fbz - cdr * (ve - b[u0 + U_WIND_E * W])
        fd = r21 * fby + r22 * fbz - cdr * (vd - b[u0 + U_WIND_D * W])
        mx = bb * (t1 - t2)
        my = 0.5 * l * (t1 + t2) - l * t3 * ca
        mz = -l * t3 * sa
        mz += D1 * tm1 + D2 * tm2 + D3 * tm3 * ca
        my += -D3 * tm3 * sa
        mx += b[u0 + U_TAU_X * W]
        my += b[u0 + U_TAU_Y * W]
        mz += b[u0 + U_TAU_Z * W]
        # gyroscopic terms, selected per lane (the same operations as the kernel's branch)
        hx = 0.0
        hy = jr * w3 * D3 * sa
        hz = -jr * (D1 * w1 + D2 * w2 + D3 * w3 * ca)
        mxg = mx - (qr * hz - rr * hy)
        myg = my - (rr * hx - pr * hz)
        mzg = mz - (pr * hy - qr * hx)
        g3 = jr * w3 * D3 * dalpha
        myg -= g3 * ca
        mzg -= g3 * sa
        gyro = b[p0 + P_GYRO * W] > 0.5
        mx = mxg if gyro else mx
        my = myg if gyro else my
        mz = mzg if gyro else mz

        im = b[p0 + P_INV_MASS * W]
        k = R_KS * W + v
        b[k + X_PN * W] = vn
        b[k + X_PE * W] = ve
        b[k + X_PD * W] = vd
        b[k + X_VN * W] = fn * im
        b[k + X_VE * W] = fe * im
        b[k + X_VD * W] = fd * im + b[p0 + P_G * W]
        b[k + X_QW * W] = 0.5 * (-qx * pr - qy * qr - qz * rr)
        b[k + X_QX * W] = 0.5 * (qw * pr + qy * rr - qz * qr)
        b[k + X_QY * W] = 0.5 * (qw * qr + qz * pr - qx * rr)
        b[k + X_QZ * W] = 0.5 * (qw * rr + qx * qr - qy * pr)
        b[k + X_P * W] = (mx - (iz - iy) * qr * rr) * b[p0 + P_INV_IX * W]
        b[k + X_Q * W] = (my - (ix - iz) * rr * pr) * b[p0 + P_INV_IY * W]
        b[k + X_R * W] = (mz - (iy - ix) * pr * qr) * b[p0 + P_INV_IZ * W]
        b[k + X_W0 * W] = (tm1 - e1 * km * w1 * abs(w1)) * ijr
        b[k + (X_W0 + 1) * W] = (tm2 - e2 * km * w2 * abs(w2)) * ijr
        b[k + (X_W0 + 2) * W] = (tm3 - e3 * km * w3 * abs(w3)) * ijr
        b[k + X_TH0 * W] = w1
        b[k + (X_TH0 + 1) * W] = w2
        b[k + (X_TH0 + 2) * W] = w3
        b[k + X_ALPHA * W] = dalpha
        b[k + X_I0 * W] = 0.0
        b[k + (X_I0 + 1) * W] = 0.0
        b[k + (X_I0 + 2) * W] = 0.0
        b[k + X_BQ * W] = 0.0
        b[k + X_BV1 * W] = 0.0
        b[k + X_BI * W] = 0.0
        b[k + X_GROUND * W] = 0.0


@cached_njit(error_model="numpy")
def _runge_kutta(b, nl, dt):
    """Kutta's third-order method over the three stages, as kernel.substep (fast mode).

    The stage combinations run over whole row ranges (NX rows of W lanes are contiguous):
    one long loop each, which LLVM vectorises, instead of NX short ones."""
    xs = R_X * W
    xt = R_XT * W
    ks = R_KS * W
    k1 = R_K1 * W
    k2 = R_K2 * W
    for i in range(NX * W):
        b[xt + i] = b[xs + i]
    _stage(b, nl)
    for i in range(NX * W):
        kv1 = b[ks + i]
        b[k1 + i] = kv1
        b[xt + i] = b[xs + i] + 0.5 * dt * kv1
    _stage(b, nl)
    for i in range(NX * W):
        kv2 = b[ks + i]
        b[k2 + i] = kv2
        b[xt + i] = b[xs + i] + dt * (2.0 * kv2 - b[k1 + i])
    _stage(b, nl)
    for i in range(NX * W):
        b[xs + i] += dt / 6.0 * (b[k1 + i] + 4.0 * b[k2 + i] + b[ks + i])


@cached_njit(error_model="numpy")
def _prologue(b, nl):
    """Save the state (a redone lane starts from it); battery voltage, ESC voltages, exact
    currents and the tail angle's sine and cosine (kernel.substep before Runge-Kutta)."""
    for i in range(NX * W):
        b[R_X0 * W + i] = b[R_X * W + i]
    for v in range(nl):
        p0 = R_P * W + v
        u0 = R_U * W + v
        # terminal_voltage, both branches computed and one selected
        soc = 1.0 - b[X_BQ * W + v] / b[p0 + P_CAP_C * W]
        f = min(soc, 1.0) * _OCV_N
        fk = f if f > 0.0 else 0.0  # the index of the soc >= 0 branch (f >= 0 there)
        k = min(int(fk), _OCV_N - 1)
        cell_hi = OCV_UNIFORM_V[k] + (f - k) * (OCV_UNIFORM_V[k + 1] - OCV_UNIFORM_V[k])
        cell_lo = OCV_UNIFORM_V[0] * max(0.0, 1.0 + soc / OVERDRAW_FRACTION)
        cell = cell_hi if soc >= 0.0 else cell_lo
        ocv = b[p0 + P_CELLS * W] * cell
        vt = ocv - b[X_BV1 * W + v] - b[p0 + P_BR0 * W] * b[X_BI * W + v]
        vb = max(vt, 0.0)
        b[R_VB * W + v] = vb
        wmax = b[p0 + P_WMAX * W]
        beta = b[p0 + P_BETA * W]
        kmm = b[p0 + P_KM * W]
        kt = b[p0 + P_KT * W]
        ke = b[p0 + P_KE * W]
        res = b[p0 + P_RES * W]
        kp = b[p0 + P_ESC_KP * W]
        ea = b[R_C * W + v]
        mean_fac = b[(R_C + 1) * W + v]
        for m in range(3):
            w = b[(X_W0 + m) * W + v]
            eff = b[u0 + (U_EFF0 + m) * W]
            wr = min(max(b[u0 + (U_WREF0 + m) * W], 0.0), wmax)
            i_ss = (beta * wr + kmm * wr * wr) / kt
            vv = ke * wr + res * i_ss + kp * (wr - w)
            vesc = min(max(vv, 0.0), vb)
            vesc = 0.0 if eff <= 0.0 else vesc
            b[(R_VM + m) * W + v] = vesc
            i0 = b[(X_I0 + m) * W + v]
            iinf = (vesc - ke * w) / res
            inew = iinf + (i0 - iinf) * ea
            imean = iinf + (i0 - iinf) * mean_fac
            b[(R_IF + m) * W + v] = 0.0 if eff <= 0.0 else imean
            b[(R_IN + m) * W + v] = 0.0 if eff <= 0.0 else inew
        a0 = b[X_ALPHA * W + v]
        b[R_A0 * W + v] = a0
        b[R_S0 * W + v] = math.sin(a0)
        b[R_C0 * W + v] = math.cos(a0)
        b[R_REDO * W + v] = 1.0 if b[p0 + P_MODE * W] >= 0.5 else 0.0


@cached_njit(error_model="numpy")
def _epilogue(b, nl, dt):
    """Currents, battery, unit quaternion, stuck tail (kernel.substep after Runge-Kutta)."""
    for v in range(nl):
        p0 = R_P * W + v
        u0 = R_U * W + v
        b[X_I0 * W + v] = b[R_IN * W + v]
        b[(X_I0 + 1) * W + v] = b[(R_IN + 1) * W + v]
        b[(X_I0 + 2) * W + v] = b[(R_IN + 2) * W + v]
        power = 0.0
        for m in range(3):
            pk = b[(R_VM + m) * W + v] * b[(R_IF + m) * W + v]
            power = power + pk if pk > 0.0 else power
        vb = b[R_VB * W + v]
        av = b[p0 + P_AVIONICS_A * W]
        ib = av + power / vb if vb > 0.5 else av
        b[X_BQ * W + v] += ib * dt
        e1 = b[(R_C + 2) * W + v]
        b[X_BV1 * W + v] = b[X_BV1 * W + v] * e1 + b[p0 + P_BR1 * W] * ib * (1.0 - e1)
        b[X_BI * W + v] = ib
        qw = b[X_QW * W + v]
        qx = b[X_QX * W + v]
        qy = b[X_QY * W + v]
        qz = b[X_QZ * W + v]
        qn = 1.0 / math.sqrt(qw**2 + qx**2 + qy**2 + qz**2)
        b[X_QW * W + v] = qw * qn
        b[X_QX * W + v] = qx * qn
        b[X_QY * W + v] = qy * qn
        b[X_QZ * W + v] = qz * qn
        stuck = b[u0 + U_SERVO_STUCK * W] > 0.5
        b[X_ALPHA * W + v] = b[u0 + U_SERVO_STUCK_RAD * W] if stuck else b[X_ALPHA * W + v]
        b[X_GROUND * W + v] = b[X_GROUND * W + v] if b[X_PD * W + v] >= 0.0 else 0.0


@cached_njit(error_model="numpy")
def _scalar_rest(b, nl, dt, x, u, p, c, k1, k2, k3, k4, xt, vm, ifix, rm):
    """Per lane, scalar: redo flagged lanes with kernel.substep from the saved state; else
    wrap the rotor angles and apply kernel._ground_contact at or below the ground plane."""
    for v in range(nl):
        if b[R_REDO * W + v] > 0.5:
            for j in range(NX):
                x[j] = b[(R_X0 + j) * W + v]
            for j in range(NU):
                u[j] = b[(R_U + j) * W + v]
            for j in range(NP):
                p[j] = b[(R_P + j) * W + v]
            K.step_constants(p, dt, c)
            K.substep(x, u, p, dt, c, k1, k2, k3, k4, xt, vm, ifix, rm)
            for j in range(NX):
                b[(R_X + j) * W + v] = x[j]
            continue
        for m in range(3):
            th = b[(X_TH0 + m) * W + v]
            if th >= TWO_PI or th < 0.0:
                b[(X_TH0 + m) * W + v] = th % TWO_PI
        if b[X_PD * W + v] >= 0.0:
            for j in range(NX):
                x[j] = b[(R_X + j) * W + v]
            for j in range(NU):
                u[j] = b[(R_U + j) * W + v]
            for j in range(NP):
                p[j] = b[(R_P + j) * W + v]
            K._ground_contact(x, u, p, rm)
            for j in range(NX):
                b[(R_X + j) * W + v] = x[j]


@cached_njit(error_model="numpy")
def _substep_block(b, nl, dt, x, u, p, c, k1, k2, k3, k4, xt, vm, ifix, rm):
    """One physics substep for lanes 0..nl-1 of block b; x..rm: scratch for the scalar path."""
    _prologue(b, nl)
    _runge_kutta(b, nl, dt)
    _epilogue(b, nl, dt)
    _scalar_rest(b, nl, dt, x, u, p, c, k1, k2, k3, k4, xt, vm, ifix, rm)


@cached_njit(error_model="numpy")
def prepare(blocks, dt):
    """Step constants of every lane for physics step dt [s] (kernel.step_constants)."""
    p = np.empty(NP)
    c = np.empty(3)
    for i in range(blocks.shape[0]):
        b = blocks[i]
        for v in range(W):
            for j in range(NP):
                p[j] = b[(R_P + j) * W + v]
            K.step_constants(p, dt, c)
            for j in range(3):
                b[(R_C + j) * W + v] = c[j]


@cached_njit(error_model="numpy")
def advance_blocks(blocks, dt, n):
    """Advance every lane of every block by n physics steps of dt [s], in place.

    ``prepare(blocks, dt)`` must have filled the step constants for this dt. Returns True if
    every state is finite afterwards (padding lanes included: they copy a real vehicle)."""
    x = np.empty(NX)
    u = np.empty(NU)
    p = np.empty(NP)
    c = np.empty(3)
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    vm = np.empty(3)
    ifix = np.empty(3)
    rm = np.empty((3, 3))
    ok = True
    nl = blocks.shape[1] // ROWS  # == W, as a runtime value: keeps LLVM from unrolling lanes
    for i in range(blocks.shape[0]):
        b = blocks[i]
        for _ in range(n):
            _substep_block(b, nl, dt, x, u, p, c, k1, k2, k3, k4, xt, vm, ifix, rm)
        for j in range(NX * W):
            if not math.isfinite(b[j]):
                ok = False
    return ok
