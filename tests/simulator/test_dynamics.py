"""Rigid-body physics: free fall, conservation laws, and agreement with the paper's Eqs (1)-(4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simulator import Simulation, load_params
from simulator import layout as L
from simulator.frames import (
    body_rates,
    euler_from_quat,
    euler_rates,
    quat_from_euler,
    rotation_matrix,
)
from simulator.kernel import advance, derivative
from simulator.params import pack

from .conftest import inputs, steady_state


def test_free_fall_without_drag_follows_half_g_t_squared():
    p = load_params("realistic", overrides={"drag_coeff_n_s_m": 0.0})
    sim = Simulation(p, noise=False)
    sim.reset(position_ned_m=(0.0, 0.0, -100.0), on_ground=False)
    for _ in range(200):
        sim.step((0.0, 0.0, 0.0), 0.0, 0.01)
    tr = sim.truth()
    g = p.gravity_m_s2
    assert tr.position_ned_m[2] == pytest.approx(-100.0 + 0.5 * g * 2.0**2, rel=1e-12)
    assert tr.velocity_ned_m_s[2] == pytest.approx(g * 2.0, rel=1e-12)
    # a falling accelerometer reads zero specific force
    np.testing.assert_allclose(tr.specific_force_body_m_s2, 0.0, atol=1e-12)


def test_free_fall_with_linear_drag_approaches_terminal_speed(realistic):
    sim = Simulation(realistic, noise=False)
    sim.reset(position_ned_m=(0.0, 0.0, -1000.0), on_ground=False)
    for _ in range(100):
        sim.step((0.0, 0.0, 0.0), 0.0, 0.1)
    # v(t) = v_term (1 - exp(-t/tau)), v_term = m g / c_d = 15 m/s, tau = m / c_d
    tau = realistic.mass_kg / realistic.drag_coeff_n_s_m
    v_term = realistic.mass_kg * realistic.gravity_m_s2 / realistic.drag_coeff_n_s_m
    assert v_term == pytest.approx(15.0)
    assert sim.truth().velocity_ned_m_s[2] == pytest.approx(
        v_term * (1.0 - math.exp(-10.0 / tau)), rel=1e-9
    )


def _world_angular_momentum(x, p):
    i = np.diag(p.inertia_kg_m2)
    rm = rotation_matrix(x[L.X_QW : L.X_QZ + 1])
    return rm @ (i @ x[L.X_P : L.X_R + 1])


def test_torque_free_rotation_conserves_angular_momentum_and_energy(paper):
    # Table-5 inertias are all different: a tumbling asymmetric body, no rotors spinning
    x = steady_state(paper, np.zeros(3), 0.0, euler=(0.3, -0.2, 1.0), omega=(1.5, -2.0, 0.7))
    x[L.X_PD] = -1e4
    u = inputs()
    pk = pack(paper)
    h0 = _world_angular_momentum(x, paper)
    i = np.diag(paper.inertia_kg_m2)
    e0 = 0.5 * x[L.X_P : L.X_R + 1] @ i @ x[L.X_P : L.X_R + 1]
    advance(x, u, pk, 1e-3, 3000)
    h1 = _world_angular_momentum(x, paper)
    e1 = 0.5 * x[L.X_P : L.X_R + 1] @ i @ x[L.X_P : L.X_R + 1]
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-8
    assert abs(e1 - e0) / e0 < 1e-8
    # and it really tumbled
    assert np.linalg.norm(x[L.X_P : L.X_R + 1] - [1.5, -2.0, 0.7]) > 0.5


def test_gyroscopic_torques_conserve_total_angular_momentum_with_spinning_rotors(paper):
    # Rotors coasting without friction, drag or current (phases open): no torque acts on the
    # body-rotor system, so body + rotor angular momentum is constant in the world frame.
    # This pins the sign of the gyroscopic term (CONTROL_SPEC prints the opposite one).
    pk = pack(paper)
    pk[L.P_KF] = 0.0
    pk[L.P_KM] = 0.0
    pk[L.P_BETA] = 0.0
    w = np.array([400.0, 450.0, 500.0])
    alpha = 0.2
    x = steady_state(paper, w, alpha, euler=(0.1, 0.2, 0.3), omega=(0.8, -0.5, 0.3))
    x[L.X_I0 : L.X_I0 + 3] = 0.0
    u = inputs(eff=(0.0, 0.0, 0.0))
    u[L.U_SERVO_STUCK] = 1.0
    u[L.U_SERVO_STUCK_RAD] = alpha
    jr = paper.motor.rotor_inertia_kg_m2

    def total(xv):
        rm = rotation_matrix(xv[L.X_QW : L.X_QZ + 1])
        d = np.array(paper.spin_directions)
        a = xv[L.X_ALPHA]
        axes = np.array([[0, 0, -1.0], [0, 0, -1.0], [0, math.sin(a), -math.cos(a)]])
        h_rot = sum(jr * xv[L.X_W0 + k] * d[k] * axes[k] for k in range(3))
        return rm @ (np.diag(paper.inertia_kg_m2) @ xv[L.X_P : L.X_R + 1] + h_rot)

    h0 = total(x)
    advance(x, u, pk, 1e-3, 2000)
    np.testing.assert_allclose(x[L.X_W0 : L.X_W0 + 3], w)  # rotors keep spinning
    assert np.linalg.norm(total(x) - h0) / np.linalg.norm(h0) < 1e-8
    # with the opposite gyroscopic sign the same check fails by orders of magnitude
    rotor_share = np.linalg.norm(jr * w)
    assert rotor_share / np.linalg.norm(h0) > 1e-3


def test_translational_acceleration_matches_paper_eq1(paper):
    # Eq (1): F - m g_b = m (v_b_dot + omega x v_b), g_b = g (-sin th, cos th sin ph, cos th cos ph)
    phi, th, psi = 0.2, -0.15, 0.7
    w = np.array([470.0, 500.0, 480.0])
    x = steady_state(paper, w, 0.1, euler=(phi, th, psi), omega=(0.3, -0.4, 0.2))
    q = x[L.X_QW : L.X_QZ + 1]
    rm = rotation_matrix(q)
    v_b = np.array([2.0, -1.0, 0.5])
    x[L.X_VN : L.X_VD + 1] = rm @ v_b
    pk = pack(paper)
    dx = np.empty(L.NX)
    derivative(x, inputs(w, 0.1), pk, dx)
    om = x[L.X_P : L.X_R + 1]
    vdot_b = rm.T @ dx[L.X_VN : L.X_VD + 1] - np.cross(om, v_b)
    kf = paper.kf
    t = kf * w**2
    a = x[L.X_ALPHA]
    f_b = np.array([0.0, t[2] * math.sin(a), -(t[0] + t[1] + t[2] * math.cos(a))])
    f_b += -paper.drag_coeff_n_s_m * v_b
    m, g = paper.mass_kg, paper.gravity_m_s2
    g_b = g * np.array([-math.sin(th), math.cos(th) * math.sin(phi), math.cos(th) * math.cos(phi)])
    u_, v_, w_ = v_b
    p_, q_, r_ = om
    lhs = f_b + m * g_b
    rhs = m * (vdot_b + np.array([q_ * w_ - r_ * v_, r_ * u_ - p_ * w_, p_ * v_ - q_ * u_]))
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


def test_rotational_acceleration_matches_paper_eq2_with_control_spec_moments():
    # Eq (2) with Ixz = 0 and CONTROL_SPEC's L, M, N (motors at steady state, no gyro),
    # plus the tilted tail's reaction pitch term -d3 km w3^2 sin(alpha) CONTROL_SPEC omits.
    p = load_params("paper", overrides={"gyroscopic": False})
    w = np.array([470.0, 500.0, 480.0])
    alpha = 0.15
    x = steady_state(p, w, alpha, euler=(0.1, 0.05, 0.0), omega=(0.4, -0.3, 0.6))
    dx = np.empty(L.NX)
    derivative(x, inputs(w, alpha), pack(p), dx)
    ix, iy, iz = p.inertia_kg_m2
    l, kf, km = p.arm_length_m, p.kf, p.km
    b = l * math.sin(math.pi / 3)
    f = kf * w**2
    d1, d2, d3 = p.spin_directions
    lm = b * (f[0] - f[1])
    mm = (
        0.5 * l * (f[0] + f[1]) - l * f[2] * math.cos(alpha) - d3 * km * w[2] ** 2 * math.sin(alpha)
    )
    nm = -l * f[2] * math.sin(alpha) + km * (
        d1 * w[0] ** 2 + d2 * w[1] ** 2 + d3 * w[2] ** 2 * math.cos(alpha)
    )
    pr, qr, rr = x[L.X_P : L.X_R + 1]
    pd, qd, rd = dx[L.X_P : L.X_R + 1]
    assert lm == pytest.approx(ix * pd + qr * rr * (iz - iy), rel=1e-12)
    assert mm == pytest.approx(iy * qd + rr * pr * (ix - iz), rel=1e-12)
    assert nm == pytest.approx(iz * rd + pr * qr * (iy - ix), rel=1e-12)


def test_quaternion_kinematics_agree_with_paper_eq4_and_eq3():
    p = load_params("realistic")
    rng = np.random.default_rng(7)
    for _ in range(20):
        eul = rng.uniform([-1.2, -1.2, -3.0], [1.2, 1.2, 3.0])
        om = rng.uniform(-2.0, 2.0, 3)
        x = steady_state(p, np.zeros(3), 0.0, euler=tuple(eul), omega=tuple(om))
        dx = np.empty(L.NX)
        derivative(x, inputs(), pack(p), dx)
        # Euler rates by differentiating euler_from_quat along q_dot
        h = 1e-7
        q = x[L.X_QW : L.X_QZ + 1]
        qd = dx[L.X_QW : L.X_QZ + 1]
        e_plus = euler_from_quat((q + h * qd) / np.linalg.norm(q + h * qd))
        e_minus = euler_from_quat((q - h * qd) / np.linalg.norm(q - h * qd))
        numeric = (e_plus - e_minus) / (2 * h)
        np.testing.assert_allclose(numeric, euler_rates(eul, om), rtol=1e-5, atol=1e-6)
        # Eq (3) is Eq (4)'s inverse
        np.testing.assert_allclose(body_rates(eul, euler_rates(eul, om)), om, atol=1e-12)


def test_paper_eq4_as_printed_disagrees_with_the_kinematics():
    # The paper prints theta_dot = q cos(phi) - r sin(theta); CONTROL_SPEC fixes it to sin(phi).
    eul = np.array([0.5, 0.1, 0.0])
    om = np.array([0.0, 0.3, 0.8])
    printed = om[1] * math.cos(eul[0]) - om[2] * math.sin(eul[1])
    assert abs(printed - euler_rates(eul, om)[1]) > 0.3


def test_euler_quaternion_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(50):
        e = rng.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1])
        np.testing.assert_allclose(euler_from_quat(quat_from_euler(*e)), e, atol=1e-12)


def test_kernel_is_a_pure_function_of_its_arguments(realistic):
    # advance() writes only the state it is given: inputs and parameters are untouched and the
    # same arguments give the same state, whatever ran before
    from simulator import hover_trim

    t = hover_trim(realistic)
    x0 = steady_state(realistic, t.w_rad_s, t.alpha_rad, euler=(t.roll_rad, 0.0, 0.0))
    u = inputs(t.w_rad_s * 1.02, t.alpha_rad + 0.1)
    pk = pack(realistic)
    u_copy, p_copy = u.copy(), pk.copy()
    xa = x0.copy()
    assert advance(xa, u, pk, 1e-3, 500)
    other = x0.copy()
    advance(other, inputs(), pk, 1e-3, 100)
    xb = x0.copy()
    advance(xb, u, pk, 1e-3, 500)
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(u, u_copy)
    np.testing.assert_array_equal(pk, p_copy)
