"""Hover equilibrium and linearised motor figures derived from SimParams.

The full hover equilibrium of the tri-rotor (body FRD, theta = 0, omega = 0, level yaw free):

* N = 0 with F1 = F2 (roll balance, d1 = -d2): ``tan(alpha) = d3 km / (kf l)``, CONTROL_SPEC's
  alpha_trim.
* M = 0 including the tilted tail's reaction-torque pitch component ``-d3 km w3^2 sin(alpha)``:
  ``F1 + F2 = 2 F3 (cos(alpha) + tan(alpha) sin(alpha)) = 2 F3 / cos(alpha)``.
* Body y: the tail's side force ``F3 sin(alpha)`` is balanced by gravity through a trim roll,
  ``F3 sin(alpha) + m g sin(phi) = 0``; body z: ``F1 + F2 + F3 cos(alpha) = m g cos(phi)``.
  Together ``tan(phi) = -sin(alpha) / (2 / cos(alpha) + cos(alpha))``: a few degrees of roll
  to the left for a CCW tail. Without it the vehicle drifts sideways at hover.

Everything is closed form; tests check that the kernel's derivative vanishes at the trim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simulator.layout import SPIN_DIRECTIONS


@dataclass(frozen=True)
class Trim:
    """Hover equilibrium.

    w_rad_s: rotor speeds (3) [rad/s]; alpha_rad: tail tilt [rad]; thrust_n: rotor thrusts (3)
    [N]; roll_rad: trim roll angle phi [rad] (pitch is 0); motor_current_a (3) [A] and
    motor_voltage_v (3) [V]: the motors' steady state at those speeds.
    """

    w_rad_s: np.ndarray
    alpha_rad: float
    thrust_n: np.ndarray
    roll_rad: float
    motor_current_a: np.ndarray
    motor_voltage_v: np.ndarray


def _steady_current(p, w: float | np.ndarray) -> float | np.ndarray:
    m = p.motor
    return (m.friction_nm_s_rad * w + p.km * w * w) / m.kt_nm_a


def hover_trim(p) -> Trim:
    """The hover equilibrium of SimParams p (see module docstring). Raises ValueError if the
    trim needs more than the servo limit or the rotor speed limit."""
    d3 = SPIN_DIRECTIONS[2]
    l = p.arm_length_m
    alpha = math.atan(d3 * p.km / (p.kf * l))
    if abs(alpha) > p.servo_limit_rad:
        raise ValueError(
            f"hover trim needs alpha = {math.degrees(alpha):.1f} deg, beyond the servo limit"
        )
    ca = math.cos(alpha)
    c = 2.0 / ca + ca
    phi = math.atan(-math.sin(alpha) / c)
    weight = p.mass_kg * p.gravity_m_s2
    f3 = weight * math.cos(phi) / c
    f12 = f3 / ca
    thrust = np.array([f12, f12, f3])
    w = np.sqrt(thrust / p.kf)
    if np.any(w > p.max_rotor_speed_rad_s):
        raise ValueError(
            f"hover needs rotor speeds {w.max():.0f} rad/s above max_rotor_speed_rad_s"
        )
    cur = np.asarray(_steady_current(p, w), dtype=float)
    volt = p.motor.resistance_ohm * cur + p.motor.ke_v_s_rad * w
    return Trim(
        w_rad_s=w,
        alpha_rad=alpha,
        thrust_n=thrust,
        roll_rad=phi,
        motor_current_a=cur,
        motor_voltage_v=volt,
    )


def motor_time_constant(p, w0: float | None = None) -> float:
    """Linearised rotor-speed lag [s] of motor + ESC around speed w0 (default: mean hover).

    States (i, w): L di/dt = V - R i - Ke w, Jr dw/dt = Kt i - beta w - km w^2, with the ESC
    V = V_ff(w_ref) + Kp (w_ref - w). The Jacobian is
    [[-R/L, -(Ke + Kp)/L], [Kt/Jr, -(beta + 2 km w0)/Jr]]; tau is -1/(slow eigenvalue) (its
    real part if the pair is complex).
    """
    m = p.motor
    if w0 is None:
        w0 = math.sqrt(p.mass_kg * p.gravity_m_s2 / (3.0 * p.kf))
    a = np.array(
        [
            [
                -m.resistance_ohm / m.inductance_h,
                -(m.ke_v_s_rad + m.esc_kp_v_s_rad) / m.inductance_h,
            ],
            [
                m.kt_nm_a / m.rotor_inertia_kg_m2,
                -(m.friction_nm_s_rad + 2.0 * p.km * w0) / m.rotor_inertia_kg_m2,
            ],
        ]
    )
    ev = np.linalg.eigvals(a)
    slow = float(np.max(ev.real))
    return -1.0 / slow


def max_steady_speed(p, v_batt: float) -> float:
    """Steady rotor speed [rad/s] at full voltage v_batt [V]: solve
    Ke w + R (beta w + km w^2) / Kt = V for w >= 0."""
    m = p.motor
    qa = m.resistance_ohm * p.km / m.kt_nm_a
    qb = m.ke_v_s_rad + m.resistance_ohm * m.friction_nm_s_rad / m.kt_nm_a
    return (-qb + math.sqrt(qb * qb + 4.0 * qa * v_batt)) / (2.0 * qa)


def hover_thrust_ratio(p) -> float:
    """Hover thrust over the maximum thrust (all rotors at max_rotor_speed_rad_s)."""
    return p.mass_kg * p.gravity_m_s2 / (3.0 * p.kf * p.max_rotor_speed_rad_s**2)
