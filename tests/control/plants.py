"""Linear test plants written independently of the controller kernels."""

from __future__ import annotations

import numpy as np


class LinearPlant:
    """``A(q) y = B(q) u`` for each of n channels, started at rest at y0 (u history 0).

    ``A`` are monic degree-3 polynomials, ``B`` degree <= 2 (highest power first).
    """

    def __init__(self, A: list[np.ndarray], B: list[np.ndarray], y0: np.ndarray):
        self.A = [np.asarray(a, float) for a in A]
        self.B = [np.asarray(b, float) for b in B]
        n = len(A)
        self.yh = np.tile(np.asarray(y0, float), (3, 1))  # y(k-1), y(k-2), y(k-3)
        self.uh = np.zeros((3, n))

    def output(self) -> np.ndarray:
        """y(k) from the histories (the plant is strictly proper)."""
        n = len(self.A)
        y = np.empty(n)
        for c in range(n):
            a, b = self.A[c], self.B[c]
            y[c] = -(a[1] * self.yh[0, c] + a[2] * self.yh[1, c] + a[3] * self.yh[2, c]) + (
                b[0] * self.uh[0, c] + b[1] * self.uh[1, c] + b[2] * self.uh[2, c]
            )
        return y

    def push(self, y: np.ndarray, u: np.ndarray) -> None:
        self.yh = np.vstack([y, self.yh[:2]])
        self.uh = np.vstack([u, self.uh[:2]])


def rst_closed_loop(A, B, theta, a0c, y0, uc, n):
    """Closed loop of one channel with a frozen RST ``theta = (r0 r1 s0 s1 s2 t0 t1)``.

    Written from the control law R u = T uc - S y, T = (t0 q + t1)(q + a0c); returns y(0..n-1).
    """
    r0, r1, s0, s1, s2, t0, t1 = theta
    T = np.polymul([t0, t1], [1.0, a0c])
    plant = LinearPlant([A], [B], np.array([y0]))
    uh = [0.0, 0.0]
    yh = [y0, y0]
    ch = [0.0, 0.0]
    ys = np.empty(n)
    for k in range(n):
        y = plant.output()[0]
        u = (
            -r0 * uh[0]
            - r1 * uh[1]
            + T[0] * uc[k]
            + T[1] * ch[0]
            + T[2] * ch[1]
            - s0 * y
            - s1 * yh[0]
            - s2 * yh[1]
        )
        plant.push(np.array([y]), np.array([u]))
        uh = [u, uh[0]]
        yh = [y, yh[0]]
        ch = [uc[k], ch[0]]
        ys[k] = y
    return ys


def rst_loop_poly(A, B, R, S, T, y0, uc0, uc, n):
    """Closed loop of the plant ``A y = B u`` and the law ``R u = T uc - S y`` (any monic R with
    deg R = deg S = deg T), started at rest: y held at y0, u at 0, uc at uc0 before k = 0.

    Written from the difference equations alone (no filters, no kernel); returns y(0..n-1).
    """
    A, B, R, S, T = (np.asarray(p, float) for p in (A, B, R, S, T))
    nr = R.shape[0] - 1
    assert S.shape[0] == T.shape[0] == nr + 1
    pad = nr + 4
    ys = [float(y0)] * pad
    us = [0.0] * pad
    cs = [float(uc0)] * pad
    out = np.empty(n)
    for k in range(n):
        # plant: y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3) + b0 u(k-1) + b1 u(k-2) + b2 u(k-3)
        y = -sum(A[i] * ys[-i] for i in range(1, 4)) + sum(B[i] * us[-1 - i] for i in range(3))
        ys.append(y)
        cs.append(float(uc[k]))
        u = -sum(R[i] * us[-i] for i in range(1, nr + 1))
        u += sum(T[j] * cs[-1 - j] for j in range(nr + 1))
        u -= sum(S[j] * ys[-1 - j] for j in range(nr + 1))
        us.append(u)
        out[k] = y
    return out


def theta_polys(theta, A0, integral):
    """(R, S, T) of ``theta = (r0, r1, s0..s_n, t0, t1)``: R = Hr (q^2 + r0 q + r1)."""
    theta = np.asarray(theta, float)
    Rp = np.array([1.0, theta[0], theta[1]])
    R = np.polymul([1.0, -1.0], Rp) if integral else Rp
    S = theta[2:-2]
    T = np.polymul(theta[-2:], A0)
    return R, S, T
