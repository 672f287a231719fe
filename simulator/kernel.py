"""The physics step: pure jitted functions of (state, inputs, params, dt).

Everything here takes flat float64 arrays laid out by simulator/layout.py and returns numbers
(or writes into a caller-given output array). No clock, no randomness, no Python objects, so
the same code serves the single-vehicle facade and the batch form.

Model (CONTROL_SPEC 1, with the physics it leaves out put back in):

* Rigid body, Newton-Euler in body FRD with world NED translation; quaternion attitude.
  Equivalent to the paper's Eqs (1)-(2) with Ixz = 0 (tests check the equivalence).
* Rotor i thrust ``T_i = eff_i kf w_i |w_i|`` along its axis ``u_i`` ("up" of the rotor):
  ``u_1 = u_2 = (0, 0, -1)``, ``u_3 = (0, sin alpha, -cos alpha)`` (tail tilted about body x).
* Moments: ``r_i x T_i u_i`` for the thrusts, plus the motor reaction: the stator pushes the
  rotor with ``Kt i - beta w`` about the spin vector ``s_i = d_i u_i``, so the frame gets the
  opposite. In steady state that is ``km w^2`` (CONTROL_SPEC's yaw term); during spin-up it
  also carries ``Jr dw/dt``, the physical reaction the quasi-static form drops. The tilted
  tail's reaction has a pitch component ``-d3 km w3^2 sin(alpha)`` that CONTROL_SPEC omits.
* Gyroscopic (optional, P_GYRO): the frame must turn each rotor's angular momentum
  ``h_i = Jr w_i s_i``, so it receives ``-omega x h_i``, and ``-dh_3/dt`` from the tilting tail.
  Note ``s_i = -d_i e_z`` for the front rotors: CONTROL_SPEC's printed
  ``-sum d_i Jr w_i (omega x e_z)`` has the opposite sign to this (checked by a conservation
  test of total angular momentum).
* BLDC motor, paper Eqs (5)-(10) with the load torque: ``L di/dt = V - R i - Ke w``,
  ``Jr dw/dt = Kt i - beta w - eff km w |w|`` (averaged model, F(theta_e) = 1: with ideal
  120-degree six-step commutation the line-to-line trapezoid is flat, so F_eff = 1).
* ESC: ``V = clip(Ke w_ref + R (beta w_ref + km w_ref^2)/Kt + Kp (w_ref - w), 0, V_batt)``.
  A lost motor (eff = 0) has its phases open: no current, it coasts.
* Battery: Thevenin cell (OCV(SoC) table, R0, R1 || C1), current from the ESC power balance.
* Linear drag ``-c_d (v - wind)`` (ArduPilot SITL style), gravity, ground plane at down = 0.

Integrators (P_MODE):

* MODE_FAST (default, 1 ms): the stiff electrical state (L/R ~ 0.75 ms) is advanced exactly
  (exponential solution with V and w held over the substep, i.e. an ESC updating once per
  substep); everything else by Kutta's third-order Runge-Kutta using the exact mean current
  over the substep (at 1 ms its truncation error, ~1e-11 relative over seconds, is far below
  the splitting error of holding V, so RK4's fourth stage would buy nothing). The current
  never limits the step; params validation keeps the step below a quarter of the rotor-speed
  lag and at most 5 ms. The error against the reference is measured in the tests.
* MODE_RK4 (reference, 1e-4 s): classic RK4 on the whole state, the ESC evaluated at every
  stage (a continuous speed loop).
"""

from __future__ import annotations

import math

import numpy as np

from simulator.layout import (
    NX,
    P_ARM,
    P_AVIONICS_A,
    P_BC1,
    P_BETA,
    P_BR0,
    P_BR1,
    P_CAP_C,
    P_CELLS,
    P_DRAG,
    P_ESC_KP,
    P_G,
    P_GYRO,
    P_IND,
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
    P_MASS,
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
    Y_EUL0,
    Y_FSB_X,
    Y_FSB_Y,
    Y_FSB_Z,
    Y_IBATT,
    Y_R00,
    Y_SOC,
    Y_T0,
    Y_VB0,
    Y_VBATT,
    Y_VM0,
)
from trirotor_jit import cached_njit

SIN60 = math.sin(math.pi / 3.0)
TWO_PI = 2.0 * math.pi
D1 = -1.0  # spin senses (layout.SPIN_DIRECTIONS), literals so numba folds them
D2 = 1.0
D3 = 1.0

# LiPo open-circuit voltage per cell [V] against state of charge (typical 0.5 C discharge
# curve of a LiCoO2 pouch cell: steep knee below 10 %, plateau 3.7-3.9 V, 4.20 V full).
OCV_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
OCV_CELL_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.06, 4.20])
# The same piecewise-linear curve on a uniform 0.05 grid (every breakpoint above is on it), so
# the hot path looks it up in O(1) instead of np.interp's search (which cost ~25 % of a step).
_OCV_N = 20
OVERDRAW_FRACTION = 0.02
OCV_UNIFORM_V = np.interp(np.linspace(0.0, 1.0, _OCV_N + 1), OCV_SOC, OCV_CELL_V)


@cached_njit(error_model="numpy")
def state_of_charge(x, p):
    """Remaining charge fraction 0..1 from the charge drawn so far."""
    s = 1.0 - x[X_BQ] / p[P_CAP_C]
    return min(max(s, 0.0), 1.0)


@cached_njit(error_model="numpy")
def terminal_voltage(x, p):
    """Battery terminal voltage [V]: OCV(SoC) - polarisation - R0 * last current.

    Drawn past its capacity the pack collapses: the OCV falls linearly from the empty-cell
    value to zero over a further OVERDRAW_FRACTION of the capacity (a flat LiPo cannot hold a
    load), so an empty battery ends a flight instead of flying on at 3.27 V per cell.
    """
    soc = 1.0 - x[X_BQ] / p[P_CAP_C]
    if soc >= 0.0:
        f = min(soc, 1.0) * _OCV_N
        k = min(int(f), _OCV_N - 1)
        cell = OCV_UNIFORM_V[k] + (f - k) * (OCV_UNIFORM_V[k + 1] - OCV_UNIFORM_V[k])
    else:
        cell = OCV_UNIFORM_V[0] * max(0.0, 1.0 + soc / OVERDRAW_FRACTION)
    ocv = p[P_CELLS] * cell
    v = ocv - x[X_BV1] - p[P_BR0] * x[X_BI]
    return max(v, 0.0)


@cached_njit(error_model="numpy")
def esc_voltage(p, w_ref, w, eff, v_batt):
    """ESC output voltage [V] for a commanded rotor speed w_ref [rad/s] at speed w [rad/s].

    Feedforward of the steady-state motor voltage plus a proportional speed loop, limited to
    [0, v_batt]. A lost motor (eff <= 0) gets no voltage.
    """
    if eff <= 0.0:
        return 0.0
    wr = min(max(w_ref, 0.0), p[P_WMAX])
    i_ss = (p[P_BETA] * wr + p[P_KM] * wr * wr) / p[P_KT]
    v = p[P_KE] * wr + p[P_RES] * i_ss + p[P_ESC_KP] * (wr - w)
    return min(max(v, 0.0), v_batt)


@cached_njit(error_model="numpy")
def _rotation(x, rm):
    """Rotation matrix body -> NED from the (normalised) quaternion in x, into rm (3x3)."""
    w = x[X_QW]
    a = x[X_QX]
    b = x[X_QY]
    c = x[X_QZ]
    rm[0, 0] = 1.0 - 2.0 * (b * b + c * c)
    rm[0, 1] = 2.0 * (a * b - w * c)
    rm[0, 2] = 2.0 * (a * c + w * b)
    rm[1, 0] = 2.0 * (a * b + w * c)
    rm[1, 1] = 1.0 - 2.0 * (a * a + c * c)
    rm[1, 2] = 2.0 * (b * c - w * a)
    rm[2, 0] = 2.0 * (a * c - w * b)
    rm[2, 1] = 2.0 * (b * c + w * a)
    rm[2, 2] = 1.0 - 2.0 * (a * a + b * b)


@cached_njit(error_model="numpy")
def body_force(x, u, p, fb):
    """Rotor thrust force on the frame, body FRD [N], into fb (3); returns nothing."""
    kf = p[P_KF]
    w1 = x[X_W0]
    w2 = x[X_W0 + 1]
    w3 = x[X_W0 + 2]
    t1 = u[U_EFF0] * kf * w1 * abs(w1)
    t2 = u[U_EFF0 + 1] * kf * w2 * abs(w2)
    t3 = u[U_EFF0 + 2] * kf * w3 * abs(w3)
    sa = math.sin(x[X_ALPHA])
    ca = math.cos(x[X_ALPHA])
    fb[0] = 0.0
    fb[1] = t3 * sa
    fb[2] = -(t1 + t2 + t3 * ca)


@cached_njit(error_model="numpy")
def _sincos_near(a, a0, s0, c0):
    """(sin a, cos a) from the known (s0, c0) = (sin a0, cos a0): angle addition with a
    Taylor series of the small increment (error < 1e-13 for |a - a0| < 0.05 rad, the most the
    servo moves in one 1 ms substep), exact trig otherwise. Saves 8 trig calls per step."""
    d = a - a0
    if abs(d) > 0.05:
        return math.sin(a), math.cos(a)
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@cached_njit(error_model="numpy")
def rhs(x, u, p, vm, v_batt, i_fixed, fast, dx, a0=0.0, s0=0.0, c0=1.0):
    """Time derivative of the state x, into dx.

    vm: ESC voltages [V] held over the substep (fast mode); in reference mode (fast = False)
    the ESC is re-evaluated here from the stage's rotor speed and v_batt.
    i_fixed: motor currents [A] to use in fast mode (the exact substep mean); ignored otherwise.
    a0, s0, c0: a nearby tail angle [rad] and its sine and cosine (see _sincos_near).
    """
    ix = p[P_IX]
    iy = p[P_IY]
    iz = p[P_IZ]
    l = p[P_ARM]
    b = l * SIN60
    kf = p[P_KF]
    km = p[P_KM]
    jr = p[P_JR]
    ijr = p[P_INV_JR]
    kt = p[P_KT]
    beta = p[P_BETA]

    # --- attitude: Runge-Kutta stages leave |q| slightly off 1; the rotation of q/|q| is the matrix
    # below with 2 replaced by 2/|q|^2 (no square root needed)
    qw = x[X_QW]
    qx = x[X_QX]
    qy = x[X_QY]
    qz = x[X_QZ]
    s2 = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    # only the columns that multiply the body force are needed (fbx = 0): r.1 and r.2
    r01 = s2 * (qx * qy - qw * qz)
    r02 = s2 * (qx * qz + qw * qy)
    r11 = 1.0 - s2 * (qx * qx + qz * qz)
    r12 = s2 * (qy * qz - qw * qx)
    r21 = s2 * (qy * qz + qw * qx)
    r22 = 1.0 - s2 * (qx * qx + qy * qy)

    pr = x[X_P]
    qr = x[X_Q]
    rr = x[X_R]
    alpha = x[X_ALPHA]
    sa, ca = _sincos_near(alpha, a0, s0, c0)

    # --- motors
    w1 = x[X_W0]
    w2 = x[X_W0 + 1]
    w3 = x[X_W0 + 2]
    e1 = u[U_EFF0]
    e2 = u[U_EFF0 + 1]
    e3 = u[U_EFF0 + 2]
    if fast:
        c1 = i_fixed[0]
        c2 = i_fixed[1]
        c3 = i_fixed[2]
        dx[X_I0] = 0.0
        dx[X_I0 + 1] = 0.0
        dx[X_I0 + 2] = 0.0
    else:
        c1 = x[X_I0]
        c2 = x[X_I0 + 1]
        c3 = x[X_I0 + 2]
        ind = p[P_IND]
        res = p[P_RES]
        ke = p[P_KE]
        for k in range(3):
            wk = x[X_W0 + k]
            ek = u[U_EFF0 + k]
            if ek <= 0.0:
                dx[X_I0 + k] = 0.0
            else:
                vk = esc_voltage(p, u[U_WREF0 + k], wk, ek, v_batt)
                dx[X_I0 + k] = (vk - res * x[X_I0 + k] - ke * wk) / ind
    tm1 = kt * c1 - beta * w1  # stator -> rotor torque about the spin vector [N m]
    tm2 = kt * c2 - beta * w2
    tm3 = kt * c3 - beta * w3
    dx[X_W0] = (tm1 - e1 * km * w1 * abs(w1)) * ijr
    dx[X_W0 + 1] = (tm2 - e2 * km * w2 * abs(w2)) * ijr
    dx[X_W0 + 2] = (tm3 - e3 * km * w3 * abs(w3)) * ijr
    dx[X_TH0] = w1
    dx[X_TH0 + 1] = w2
    dx[X_TH0 + 2] = w3

    # --- tail servo, first order towards the limited command (held if stuck)
    if u[U_SERVO_STUCK] > 0.5:
        dalpha = 0.0
    else:
        lim = p[P_SERVO_LIM]
        cmd = min(max(u[U_ALPHA_CMD], -lim), lim)
        dalpha = (cmd - alpha) * p[P_INV_SERVO_TAU]
    dx[X_ALPHA] = dalpha

    # --- forces
    t1 = e1 * kf * w1 * abs(w1)
    t2 = e2 * kf * w2 * abs(w2)
    t3 = e3 * kf * w3 * abs(w3)
    fby = t3 * sa  # body force (0, fby, fbz): the rotors push along the body y-z plane only
    fbz = -(t1 + t2 + t3 * ca)
    cd = p[P_DRAG]
    fn = r01 * fby + r02 * fbz - cd * (x[X_VN] - u[U_WIND_N])
    fe = r11 * fby + r12 * fbz - cd * (x[X_VE] - u[U_WIND_E])
    fd = r21 * fby + r22 * fbz - cd * (x[X_VD] - u[U_WIND_D])
    dx[X_PN] = x[X_VN]
    dx[X_PE] = x[X_VE]
    dx[X_PD] = x[X_VD]
    im = p[P_INV_MASS]
    dx[X_VN] = fn * im
    dx[X_VE] = fe * im
    dx[X_VD] = fd * im + p[P_G]

    # --- moments, body FRD [N m]
    # thrust: r1 = (l/2, -b, 0), r2 = (l/2, b, 0), r3 = (-l, 0, 0)
    mx = b * (t1 - t2)
    my = 0.5 * l * (t1 + t2) - l * t3 * ca
    mz = -l * t3 * sa
    # motor reaction: frame gets -tm_i * d_i * u_i
    mz += D1 * tm1 + D2 * tm2 + D3 * tm3 * ca
    my += -D3 * tm3 * sa
    # external disturbance
    mx += u[U_TAU_X]
    my += u[U_TAU_Y]
    mz += u[U_TAU_Z]
    if p[P_GYRO] > 0.5:
        # total rotor angular momentum h = sum Jr w_i d_i u_i, body frame
        hx = 0.0
        hy = jr * w3 * D3 * sa
        hz = -jr * (D1 * w1 + D2 * w2 + D3 * w3 * ca)
        mx -= qr * hz - rr * hy
        my -= rr * hx - pr * hz
        mz -= pr * hy - qr * hx
        # the tilting tail turns h_3: d u_3 / d alpha = (0, cos a, sin a)
        g3 = jr * w3 * D3 * dalpha
        my -= g3 * ca
        mz -= g3 * sa
    # Euler's equations (Ixz = 0)
    dx[X_P] = (mx - (iz - iy) * qr * rr) * p[P_INV_IX]
    dx[X_Q] = (my - (ix - iz) * rr * pr) * p[P_INV_IY]
    dx[X_R] = (mz - (iy - ix) * pr * qr) * p[P_INV_IZ]

    # --- quaternion kinematics q_dot = 0.5 q (x) (0, omega)
    dx[X_QW] = 0.5 * (-qx * pr - qy * qr - qz * rr)
    dx[X_QX] = 0.5 * (qw * pr + qy * rr - qz * qr)
    dx[X_QY] = 0.5 * (qw * qr + qz * pr - qx * rr)
    dx[X_QZ] = 0.5 * (qw * rr + qx * qr - qy * pr)

    # held over the substep, advanced outside Runge-Kutta (battery exactly, contact by constraint)
    dx[X_BQ] = 0.0
    dx[X_BV1] = 0.0
    dx[X_BI] = 0.0
    dx[X_GROUND] = 0.0


@cached_njit(error_model="numpy")
def rhs_ref(x, u, p, vm, v_batt, i_fixed, dx, a0, s0, c0):
    """rhs in reference mode (ESC and currents live)."""
    rhs(x, u, p, vm, v_batt, i_fixed, False, dx, a0, s0, c0)


@cached_njit(error_model="numpy")
def _ground_contact(x, u, p, rm):
    """Enforce the ground plane (down = 0) after a substep; update the contact flag.

    Resting contact is inelastic and level (the landing gear settles the frame flat, yaw kept):
    the vehicle stays while the thrust's upward part is below its weight and lifts off as soon
    as it exceeds it. It never passes below the plane, so a landing cannot bounce through.
    """
    if x[X_PD] < 0.0:
        x[X_GROUND] = 0.0
        return
    _rotation(x, rm)
    kf = p[P_KF]
    sa = math.sin(x[X_ALPHA])
    ca = math.cos(x[X_ALPHA])
    w1 = x[X_W0]
    w2 = x[X_W0 + 1]
    w3 = x[X_W0 + 2]
    t1 = u[U_EFF0] * kf * w1 * abs(w1)
    t2 = u[U_EFF0 + 1] * kf * w2 * abs(w2)
    t3 = u[U_EFF0 + 2] * kf * w3 * abs(w3)
    up = -(rm[2, 1] * t3 * sa - rm[2, 2] * (t1 + t2 + t3 * ca))  # upward thrust [N]
    x[X_PD] = 0.0
    if up < p[P_MASS] * p[P_G]:
        x[X_GROUND] = 1.0
        x[X_VN] = 0.0
        x[X_VE] = 0.0
        x[X_VD] = 0.0
        x[X_P] = 0.0
        x[X_Q] = 0.0
        x[X_R] = 0.0
        qw = x[X_QW]
        qx = x[X_QX]
        qy = x[X_QY]
        qz = x[X_QZ]
        psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[X_QW] = math.cos(0.5 * psi)
        x[X_QX] = 0.0
        x[X_QY] = 0.0
        x[X_QZ] = math.sin(0.5 * psi)
    else:
        x[X_GROUND] = 0.0
        if x[X_VD] > 0.0:
            x[X_VD] = 0.0


@cached_njit(error_model="numpy")
def step_constants(p, dt, c):
    """Per-(params, dt) constants of substep, into c (3): exp(-R dt/L), the exact mean-current
    factor (1 - exp(-R dt/L)) / (R dt/L), and the battery RC decay exp(-dt/(R1 C1))."""
    a = p[P_RES] * dt / p[P_IND]
    c[0] = math.exp(-a)
    c[1] = (1.0 - c[0]) / a
    c[2] = math.exp(-dt / (p[P_BR1] * p[P_BC1]))


@cached_njit(error_model="numpy")
def substep(x, u, p, dt, c, k1, k2, k3, k4, xt, vm, ifix, rm):
    """Advance x in place by one physics step dt [s]. c: step_constants(p, dt); k1..k4, xt
    (NX), vm, ifix (3), rm (3x3) are scratch arrays."""
    vb = terminal_voltage(x, p)
    for k in range(3):
        vm[k] = esc_voltage(p, u[U_WREF0 + k], x[X_W0 + k], u[U_EFF0 + k], vb)
    fast = p[P_MODE] < 0.5
    i_new0 = 0.0
    i_new1 = 0.0
    i_new2 = 0.0
    if fast:
        res = p[P_RES]
        ea = c[0]
        mean_fac = c[1]
        for k in range(3):
            if u[U_EFF0 + k] <= 0.0:
                ifix[k] = 0.0
                inew = 0.0
            else:
                i0 = x[X_I0 + k]
                iinf = (vm[k] - p[P_KE] * x[X_W0 + k]) / res
                inew = iinf + (i0 - iinf) * ea
                ifix[k] = iinf + (i0 - iinf) * mean_fac
            if k == 0:
                i_new0 = inew
            elif k == 1:
                i_new1 = inew
            else:
                i_new2 = inew
    else:
        for k in range(3):
            ifix[k] = x[X_I0 + k]

    a0 = x[X_ALPHA]
    s0 = math.sin(a0)
    c0 = math.cos(a0)
    if fast:
        # Kutta's third-order method (currents frozen at their exact substep mean). Its
        # truncation error at 1 ms is far below the splitting error of holding V over the
        # substep, and it needs one right-hand side less than RK4.
        rhs(x, u, p, vm, vb, ifix, True, k1, a0, s0, c0)
        for j in range(NX):
            xt[j] = x[j] + 0.5 * dt * k1[j]
        rhs(xt, u, p, vm, vb, ifix, True, k2, a0, s0, c0)
        for j in range(NX):
            xt[j] = x[j] + dt * (2.0 * k2[j] - k1[j])
        rhs(xt, u, p, vm, vb, ifix, True, k3, a0, s0, c0)
        for j in range(NX):
            x[j] += dt / 6.0 * (k1[j] + 4.0 * k2[j] + k3[j])
    else:
        # reference: classic RK4 on the whole state
        rhs_ref(x, u, p, vm, vb, ifix, k1, a0, s0, c0)
        for j in range(NX):
            xt[j] = x[j] + 0.5 * dt * k1[j]
        rhs_ref(xt, u, p, vm, vb, ifix, k2, a0, s0, c0)
        for j in range(NX):
            xt[j] = x[j] + 0.5 * dt * k2[j]
        rhs_ref(xt, u, p, vm, vb, ifix, k3, a0, s0, c0)
        for j in range(NX):
            xt[j] = x[j] + dt * k3[j]
        rhs_ref(xt, u, p, vm, vb, ifix, k4, a0, s0, c0)
        for j in range(NX):
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])

    if fast:
        x[X_I0] = i_new0
        x[X_I0 + 1] = i_new1
        x[X_I0 + 2] = i_new2
    else:
        for k in range(3):
            # the mean current over the step, for the battery's power balance
            ifix[k] = 0.5 * (ifix[k] + x[X_I0 + k])
            if u[U_EFF0 + k] <= 0.0:
                x[X_I0 + k] = 0.0

    # battery: ESC power balance (no regeneration into the pack), exact RC update
    power = 0.0
    for k in range(3):
        pk = vm[k] * ifix[k]
        if pk > 0.0:
            power += pk
    ib = p[P_AVIONICS_A]
    if vb > 0.5:
        ib += power / vb
    x[X_BQ] += ib * dt
    e1 = c[2]
    x[X_BV1] = x[X_BV1] * e1 + p[P_BR1] * ib * (1.0 - e1)
    x[X_BI] = ib

    # housekeeping: unit quaternion, wrapped rotor angles
    qn = 1.0 / math.sqrt(x[X_QW] ** 2 + x[X_QX] ** 2 + x[X_QY] ** 2 + x[X_QZ] ** 2)
    x[X_QW] *= qn
    x[X_QX] *= qn
    x[X_QY] *= qn
    x[X_QZ] *= qn
    for k in range(3):
        th = x[X_TH0 + k]
        if th >= TWO_PI or th < 0.0:
            x[X_TH0 + k] = th % TWO_PI
    if u[U_SERVO_STUCK] > 0.5:
        x[X_ALPHA] = u[U_SERVO_STUCK_RAD]
    if x[X_PD] >= 0.0:
        _ground_contact(x, u, p, rm)
    else:
        x[X_GROUND] = 0.0


@cached_njit(error_model="numpy")
def all_finite(x):
    """True if no entry of the 1-D array x is NaN or infinite."""
    for v in x:
        if not math.isfinite(v):
            return False
    return True


@cached_njit(error_model="numpy")
def advance(x, u, p, dt, n):
    """Advance one vehicle's state x in place by n physics steps of dt [s]; returns whether
    the resulting state is finite."""
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    vm = np.empty(3)
    ifix = np.empty(3)
    rm = np.empty((3, 3))
    c = np.empty(3)
    step_constants(p, dt, c)
    for _ in range(n):
        substep(x, u, p, dt, c, k1, k2, k3, k4, xt, vm, ifix, rm)
    return all_finite(x)


@cached_njit(error_model="numpy")
def advance_batch(xs, us, ps, dt, n):
    """Advance N vehicles in place: xs (N, NX), us (N, NU), ps (N, NP); n steps of dt [s].

    Runs exactly the single-vehicle substep on each row, so batch == N single runs bit for bit.
    """
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    vm = np.empty(3)
    ifix = np.empty(3)
    rm = np.empty((3, 3))
    c = np.empty(3)
    for v in range(xs.shape[0]):
        x = xs[v]
        u = us[v]
        p = ps[v]
        step_constants(p, dt, c)
        for _ in range(n):
            substep(x, u, p, dt, c, k1, k2, k3, k4, xt, vm, ifix, rm)


@cached_njit(error_model="numpy")
def outputs(x, u, p, y):
    """Derived quantities for Truth and the sensors, into y (NY)."""
    rm = np.empty((3, 3))
    _rotation(x, rm)
    kf = p[P_KF]
    for k in range(3):
        wk = x[X_W0 + k]
        y[Y_T0 + k] = u[U_EFF0 + k] * kf * wk * abs(wk)
    fb = np.empty(3)
    body_force(x, u, p, fb)
    cd = p[P_DRAG]
    m = p[P_MASS]
    g = p[P_G]
    if x[X_GROUND] > 0.5:
        # at rest: the ground's normal force cancels gravity, the accelerometer reads -g up
        fw0 = 0.0
        fw1 = 0.0
        fw2 = -g
    else:
        fw0 = (-cd * (x[X_VN] - u[U_WIND_N])) / m
        fw1 = (-cd * (x[X_VE] - u[U_WIND_E])) / m
        fw2 = (-cd * (x[X_VD] - u[U_WIND_D])) / m
        fw0 += (rm[0, 0] * fb[0] + rm[0, 1] * fb[1] + rm[0, 2] * fb[2]) / m
        fw1 += (rm[1, 0] * fb[0] + rm[1, 1] * fb[1] + rm[1, 2] * fb[2]) / m
        fw2 += (rm[2, 0] * fb[0] + rm[2, 1] * fb[1] + rm[2, 2] * fb[2]) / m
    # world -> body is the transpose
    y[Y_FSB_X] = rm[0, 0] * fw0 + rm[1, 0] * fw1 + rm[2, 0] * fw2
    y[Y_FSB_Y] = rm[0, 1] * fw0 + rm[1, 1] * fw1 + rm[2, 1] * fw2
    y[Y_FSB_Z] = rm[0, 2] * fw0 + rm[1, 2] * fw1 + rm[2, 2] * fw2
    vb = terminal_voltage(x, p)
    y[Y_VBATT] = vb
    y[Y_IBATT] = x[X_BI]
    y[Y_SOC] = state_of_charge(x, p)
    for k in range(3):
        y[Y_VM0 + k] = esc_voltage(p, u[U_WREF0 + k], x[X_W0 + k], u[U_EFF0 + k], vb)
    for r in range(3):
        for c in range(3):
            y[Y_R00 + 3 * r + c] = rm[r, c]
    vn = x[X_VN]
    ve = x[X_VE]
    vd = x[X_VD]
    for c in range(3):
        y[Y_VB0 + c] = rm[0, c] * vn + rm[1, c] * ve + rm[2, c] * vd
    # ZYX Euler angles of the quaternion
    qw = x[X_QW]
    qx = x[X_QX]
    qy = x[X_QY]
    qz = x[X_QZ]
    y[Y_EUL0] = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    y[Y_EUL0 + 1] = math.asin(min(1.0, max(-1.0, 2.0 * (qw * qy - qz * qx))))
    y[Y_EUL0 + 2] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@cached_njit(error_model="numpy")
def derivative(x, u, p, dx):
    """The reference-mode time derivative of x at its current value (for tests and trim
    checks): ESC evaluated from x, currents from the state."""
    vm = np.empty(3)
    ifix = np.empty(3)
    vb = terminal_voltage(x, p)
    a = x[X_ALPHA]
    rhs(x, u, p, vm, vb, ifix, False, dx, a, math.sin(a), math.cos(a))
