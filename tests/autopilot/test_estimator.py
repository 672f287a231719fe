"""The attitude estimator on exact synthetic kinematics: held GPS samples, sustained tilt,
manoeuvres with changing acceleration, bias learning, and starting in flight."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimator import AF, BG, BIAS_RATE_MAX, Estimator
from simulator.sensors import SensorSample

G = 9.80665
MAG_NED = np.array([0.21, 0.0, 0.42])  # gauss, declination 0
DT = 0.01  # 100 Hz, the emulator's control rate


def rot_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body FRD -> NED rotation of ZYX Euler angles (rad)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )


def quat_zyx(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def sample(r_nb, omega_b, acc_ned, pos, vel, gps_pos, gps_vel, gyro_bias=(0.0, 0.0, 0.0)):
    """Exact readings: specific force f = R^T (a - g), field R^T m, baro = -down."""
    f = r_nb.T @ (np.asarray(acc_ned) - np.array([0.0, 0.0, G]))
    return SensorSample(
        gyro_rad_s=np.asarray(omega_b, dtype=float) + np.asarray(gyro_bias),
        accel_m_s2=f,
        mag_gauss=r_nb.T @ MAG_NED,
        baro_alt_m=float(-pos[2]),
        baro_pressure_pa=101325.0,
        gps_position_ned_m=np.asarray(gps_pos, dtype=float),
        gps_velocity_ned_m_s=np.asarray(gps_vel, dtype=float),
        gps_fix=3,
        gps_satellites=12,
    )


class Held:
    """A GPS receiver at ``rate_hz``: its sample is held between updates."""

    def __init__(self, rate_hz: float) -> None:
        self.every = round(1.0 / (rate_hz * DT))
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)

    def read(self, k: int, pos, vel):
        if k % self.every == 0:
            self.pos, self.vel = np.array(pos, float), np.array(vel, float)
        return self.pos, self.vel


def fly_constant_acceleration(est: Estimator, gps: Held, seconds: float, pitch_deg: float):
    """Nose down at ``pitch_deg`` at constant height: a = g tan(pitch) north, the thrust axis
    tilted. Returns the largest pitch error [deg] and the largest filtered GPS acceleration."""
    th = math.radians(pitch_deg)
    a = G * math.tan(-th)
    r = rot_zyx(0.0, th, 0.0)
    acc = np.array([a, 0.0, 0.0])
    est.initialise(quat_zyx(0.0, th, 0.0), (0, 0, 0), (0, 0, 0), acc)
    worst, af_peak = 0.0, 0.0
    for k in range(1, round(seconds / DT) + 1):
        t = k * DT
        pos, vel = np.array([0.5 * a * t * t, 0, 0]), np.array([a * t, 0, 0])
        gp, gv = gps.read(k, pos, vel)
        e = est.update(sample(r, (0, 0, 0), acc, pos, vel, gp, gv), DT)
        worst = max(worst, abs(math.degrees(e.euler_rad[1] - th)))
        af_peak = max(af_peak, abs(est.state[AF]))
    return worst, af_peak, a


@pytest.mark.parametrize("gps_hz", [100.0, 10.0, 5.0])
def test_sustained_tilted_acceleration_keeps_the_true_tilt_at_any_gps_rate(gps_hz):
    # A held GPS sample is no "zero acceleration" and its update no spike: the derivative is
    # taken over the time since the velocity changed. The tilt holds, the bias stays zero.
    est = Estimator(G)
    worst, af_peak, a = fly_constant_acceleration(est, Held(gps_hz), 20.0, -15.0)
    assert worst < 0.05
    assert af_peak < 1.05 * a  # per-tick differencing of a 10 Hz sample peaks near 10 a
    assert np.max(np.abs(est.state[BG : BG + 3])) < 1e-4  # the tilt is not learnt as bias


def test_turning_flight_with_changing_acceleration_stays_within_a_few_tenths():
    # Coordinated sway: roll +-15 deg at 0.25 Hz, lateral acceleration g tan(phi) that follows,
    # GPS at 10 Hz. The accelerometer and the GPS acceleration pass the same low-pass, so the
    # gravity reference stays aligned in time; both attitude and bias stay close.
    est = Estimator(G)
    w = 2 * math.pi * 0.25
    amp = math.radians(15)
    gps = Held(10.0)
    est.initialise(quat_zyx(0, 0, 0), (0, 0, 0), (0, 0, 0))
    ve, pe = 0.0, 0.0
    worst = 0.0
    for k in range(1, 2001):
        t = k * DT
        phi = amp * math.sin(w * t)
        p_rate = amp * w * math.cos(w * t)
        a_e = G * math.tan(phi)
        pe += ve * DT + 0.5 * a_e * DT * DT
        ve += a_e * DT
        r = rot_zyx(phi, 0.0, 0.0)
        pos, vel = np.array([0, pe, 0]), np.array([0, ve, 0])
        gp, gv = gps.read(k, pos, vel)
        e = est.update(sample(r, (p_rate, 0, 0), (0, a_e, 0), pos, vel, gp, gv), DT)
        if t > 2.0:
            worst = max(worst, abs(math.degrees(e.euler_rad[0] - phi)))
    assert worst < 0.5
    assert np.max(np.abs(est.state[BG : BG + 3])) < 2e-3


def test_at_rest_the_gyro_bias_is_the_gyro_average_and_in_flight_it_is_learnt_slowly():
    bias = np.array([0.002, -0.001, 0.0015])
    r = np.eye(3)
    s = sample(r, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), bias)
    rest, air = Estimator(G), Estimator(G)
    for _ in range(500):  # 5 s
        rest.update(s, DT, at_rest=True)
        air.update(s, DT)
    b_rest = rest.state[BG : BG + 3]
    b_air = air.state[BG : BG + 3]
    assert np.all(np.abs(b_rest - bias) < 0.02 * np.abs(bias))  # 5 time constants of 1 s
    assert np.all(np.abs(b_air - bias) > 0.2 * np.abs(bias))  # Mahony's PI: ~13 s
    # the attitude at rest: the bias turns it by at most b / kp before it is learnt, then the
    # estimate returns to level
    peak = 0.0
    for _ in range(500):  # 5 s more
        e = rest.update(s, DT, at_rest=True)
        peak = max(peak, max(abs(a) for a in e.euler_rad))
    assert peak < math.radians(0.15)
    assert max(abs(a) for a in e.euler_rad) < math.radians(0.01)


def test_no_bias_is_learnt_while_turning_fast():
    est = Estimator(G)
    est.initialise(quat_zyx(0, 0, 0), (0, 0, 0), (0, 0, 0))
    est.state[BG : BG + 3] = 0.0
    rate = 2.0 * BIAS_RATE_MAX
    phi = 0.0
    for k in range(1, 101):  # a 1 s roll at twice the learning limit, slightly mis-sensed
        phi = rate * k * DT
        r = rot_zyx(phi, 0, 0)
        s = sample(r, (rate * 1.05, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0))
        est.update(s, DT, at_rest=True)  # even "at rest": a turning body is not at rest
    assert np.all(est.state[BG : BG + 3] == 0.0)


def test_initialise_starts_converged_in_flight_where_ground_alignment_is_wrong():
    # tilted 10 deg in roll at hover thrust, accelerating east: what the paper scenarios start in
    phi, psi = math.radians(10), math.radians(30)
    acc = np.array([0.0, G * math.tan(phi), 0.0])
    # the thrust axis stays tilted, the heading turned: the NED acceleration rotates with psi
    r = rot_zyx(phi, 0.0, psi)
    acc = rot_zyx(0, 0, psi) @ acc
    vel = np.array([1.0, 0.5, 0.0])
    s = sample(r, (0, 0, 0), acc, (0, 0, -10), vel, (0, 0, -10), vel)
    aligned = Estimator(G, declination_rad=0.0)
    e0 = aligned.update(s, DT)  # ground alignment reads the thrust axis as down: level
    assert abs(e0.euler_rad[0]) < math.radians(0.5)
    est = Estimator(G)
    e = est.initialise(quat_zyx(phi, 0.0, psi), (0, 0, -10), vel, acc)
    assert e.euler_rad == pytest.approx((phi, 0.0, psi), abs=1e-9)
    assert e.velocity_ned_m_s == pytest.approx(tuple(vel))
    assert e.position_valid
    pos, v = np.array([0.0, 0.0, -10.0]), vel.copy()
    for _ in range(100):  # 1 s on: still converged, no transient
        pos, v = pos + v * DT + 0.5 * acc * DT * DT, v + acc * DT
        e = est.update(sample(r, (0, 0, 0), acc, pos, v, pos, v), DT)
    assert np.allclose(e.euler_rad, (phi, 0.0, psi), atol=math.radians(0.02))


@pytest.mark.parametrize(
    ("kw", "text"),
    [
        ({"quaternion_wxyz": (1.0, 0.0, 0.0)}, "quaternion_wxyz"),
        ({"quaternion_wxyz": (0.9, 0.0, 0.0, 0.0)}, "unit"),
        ({"position_ned_m": (0.0, math.nan, 0.0)}, "position_ned_m"),
        ({"velocity_ned_m_s": (0.0, 0.0, math.inf)}, "velocity_ned_m_s"),
        ({"acceleration_ned_m_s2": "fast"}, "acceleration_ned_m_s2"),
    ],
)
def test_initialise_refuses_bad_values_and_keeps_its_state(kw, text):
    est = Estimator(G)
    before = est.state.copy()
    args = {
        "quaternion_wxyz": (1, 0, 0, 0),
        "position_ned_m": (0, 0, 0),
        "velocity_ned_m_s": (0, 0, 0),
    }
    args.update(kw)
    with pytest.raises(ValueError, match=text):
        est.initialise(**args)
    assert np.array_equal(est.state, before) and not est.aligned


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match="gains"):
        Estimator(G, gains=(0.15, 0.2, 2.0, 3.0))
    with pytest.raises(ValueError, match="gains"):
        Estimator(G, gains=(0.15, 0.2, 2.0, 3.0, math.nan))


def test_paper_scenario_through_noise_free_sensors_ends_on_the_exact_state_figures():
    # Started converged (the scenario begins in flight), noise-free sensors: the estimate is
    # the truth to within the claim's e_ss, so the run ends where the exact-state run ends.
    from research.paper import SCENARIOS, simulate

    r = simulate(SCENARIOS["paper_sensors"](), "fhybrid")
    for s in ("phi", "theta", "psi"):
        assert np.mean(np.abs(r.data[s][r.t >= r.t[-1] - 0.5])) < 0.01
