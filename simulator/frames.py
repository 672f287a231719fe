"""Frames and attitude conversions (numpy, scalar code).

Body FRD, world NED. Quaternions are scalar-first ``(w, x, y, z)`` and rotate body vectors
into NED. Euler angles are ZYX (yaw psi, then pitch theta, then roll phi) in radians, the
paper's (phi, theta, psi).
"""

from __future__ import annotations

import math

import numpy as np


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of ZYX Euler angles [rad]."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) [rad] of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    theta = math.asin(s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([phi, theta, psi])


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """3x3 rotation body -> NED of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_rates(euler_rad: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
    """(phi_dot, theta_dot, psi_dot) [rad/s] from body rates (p, q, r): the paper's Eq (4)
    with CONTROL_SPEC's fix theta_dot = q cos(phi) - r sin(phi)."""
    phi, theta, _ = (float(v) for v in euler_rad)
    p, q, r = (float(v) for v in omega_body_rad_s)
    sf, cf = math.sin(phi), math.cos(phi)
    return np.array(
        [
            p + q * sf * math.tan(theta) + r * cf * math.tan(theta),
            q * cf - r * sf,
            (q * sf + r * cf) / math.cos(theta),
        ]
    )


def body_rates(euler_rad: np.ndarray, euler_rates_rad_s: np.ndarray) -> np.ndarray:
    """(p, q, r) [rad/s] from Euler rates: the paper's Eq (3), the inverse of Eq (4)."""
    phi, theta, _ = (float(v) for v in euler_rad)
    dphi, dtheta, dpsi = (float(v) for v in euler_rates_rad_s)
    sf, cf = math.sin(phi), math.cos(phi)
    return np.array(
        [
            dphi - dpsi * math.sin(theta),
            dtheta * cf + dpsi * math.cos(theta) * sf,
            dpsi * math.cos(theta) * cf - dtheta * sf,
        ]
    )
