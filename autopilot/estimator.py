"""State estimator: attitude from gyro/accel/mag, position and velocity from GPS + baro.

What the controller sees is this estimate, never the simulator's truth.

- Attitude: a Mahony complementary filter on the unit quaternion (scalar first, body FRD to world
  NED) with gyro-bias learning. The gyro is integrated with the exact exponential map. The
  accelerometer pulls the tilt toward the measured gravity direction after the vehicle's own
  acceleration (from GPS velocity) is removed, as PX4's attitude_estimator_q does: without
  that a multirotor's accelerometer points along the thrust axis and pulls the estimate level
  in every sustained tilt. Both the GPS acceleration and the accelerometer (rotated to NED)
  pass the same low-pass, so the two stay aligned in time through a manoeuvre; the GPS
  velocity is differenced over the time since it last changed (a held sample is not a zero
  acceleration). The bias is learnt only below ``BIAS_RATE_MAX`` of turn rate. The
  magnetometer pulls the heading only (the correction is about the world down axis, so a
  magnetic disturbance cannot tilt the estimate).
- Start: aligned from the first sample as at rest (accelerometer = gravity, tilt-compensated
  magnetometer heading), which is right on the ground; a run that starts in flight uses
  :meth:`Estimator.initialise` instead. While the caller says the vehicle is at rest
  (disarmed on the ground), tilt and heading converge ``GROUND_GAIN`` times faster and the
  gyro bias is the gyro's own average.
- Position/velocity (NED): the accelerometer rotated to NED plus gravity predicts; GPS corrects
  north/east position and velocity, the barometer corrects down position, GPS vertical velocity
  corrects the down velocity. Without GPS (``gps_fix < 3``) the horizontal estimate dead-reckons
  and is flagged invalid after ``GPS_TIMEOUT_S``.

Accuracy (realistic preset, 100 Hz; tests/autopilot/test_vehicle.py, test_estimator.py and
benchmarks/bench_estimator.py):
- noise-free sensors, a +-15 deg rolling, yawing climb: roll/pitch within 0.3 deg of the
  truth, height within 5 cm, climb rate within 5 cm/s; a 10 deg OFFBOARD roll step: within
  0.10 deg; a 20 m goto: pitch within 0.30 deg while braking;
- ``SIM_NOISE = 1`` (seed 7), 10 s hover: roll/pitch/yaw rms 0.20 / 0.17 / 0.44 deg armed
  0.2 s after start (0.12 / 0.07 / 0.22 deg armed after 2 s at rest), height 0.19 m mean (the
  0.2 m baro bias), horizontal position 4 cm mean (GPS 0.3 m noise filtered).

The kernel :func:`estimator_step` is pure (state in, new state out) and compiled with numba;
:class:`Estimator` is the thin stateful wrapper the vehicle uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trirotor_jit import cached_njit

# state vector layout (named, not magic numbers)
QW, QX, QY, QZ = 0, 1, 2, 3
PN, PE, PD = 4, 5, 6
VN, VE, VD = 7, 8, 9
T_GPS = 10  # time since the last good GPS sample, s
INIT = 11  # 1 once aligned
GV = 12  # 12..14: previous GPS velocity (NED), for the kinematic acceleration
AF = 15  # 15..17: low-passed NED acceleration from GPS velocity, m/s^2
BG = 18  # 18..20: gyro bias estimate, rad/s (body)
EU = 21  # 21..23: Euler ZYX of the quaternion (phi, theta, psi), rad (derived, for speed)
FN = 24  # 24..26: low-passed specific force rotated to NED, m/s^2 (same filter as AF)
DV = 27  # 27..29: last GPS velocity derivative (NED), m/s^2, held between GPS samples
T_DV = 30  # time since the GPS velocity last changed, s
N_STATE = 31

KP_ACC = 0.15  # rad/s per unit vector error: tilt correction bandwidth
KI_ACC = 0.02  # 1/s^2: gyro bias learning from the tilt/heading error
KP_MAG = 0.2  # heading correction bandwidth, 1/s
ACC_GATE = 0.15  # use the gravity reference only if | |g_meas| - g | < ACC_GATE * g
TAU_ACC_S = 0.1  # low-pass on the GPS-derived acceleration AND on the accelerometer (matched)
BIAS_MAX = 0.05  # rad/s, clamp of the bias estimate
BIAS_RATE_MAX = 0.175  # rad/s: learn the gyro bias only below this turn rate (as PX4's
# attitude_estimator_q): in a manoeuvre the correction is transient error, not bias
GPS_HOLD_MAX_S = 0.5  # a GPS velocity unchanged for longer than this means "not accelerating"
K_POS = 2.0  # 1/s, GPS/baro position correction
K_VEL = 3.0  # 1/s, velocity correction
K_VBARO = 1.0  # 1/s^2, baro position error into down velocity
GROUND_GAIN = 4.0  # disarmed at rest: tilt/heading bandwidth x4 (ArduPilot DCM's "fast
# ground gains"); the vehicle says when (it knows it is disarmed on the ground)
TAU_BIAS_REST_S = 1.0  # at rest the body does not turn: the gyro reads its bias (+ noise),
# averaged with this time constant (a ground gyro calibration, 0.3 mrad/s at 3 mrad/s noise)
GPS_TIMEOUT_S = 1.0


@cached_njit(fastmath=False)
def _rot(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@cached_njit(fastmath=False)
def _euler_into(s):
    w, x, y, z = s[QW], s[QX], s[QY], s[QZ]
    s[EU] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    st = 2.0 * (w * y - z * x)
    s[EU + 1] = math.asin(max(-1.0, min(1.0, st)))
    s[EU + 2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@cached_njit(fastmath=False)
def _align(accel, mag, decl):
    # tilt from gravity: f = R^T (0, 0, -g) at rest
    ax, ay, az = accel[0], accel[1], accel[2]
    phi = math.atan2(-ay, -az)
    theta = math.atan2(ax, math.sqrt(ay * ay + az * az))
    # tilt-compensated heading
    cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    mx = mag[0] * ct + mag[1] * sp * st + mag[2] * cp * st
    my = mag[1] * cp - mag[2] * sp
    psi = math.atan2(-my, mx) + decl
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cpi, spi = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array(
        [
            cr * cpi * cy + sr * spi * sy,
            sr * cpi * cy - cr * spi * sy,
            cr * spi * cy + sr * cpi * sy,
            cr * cpi * sy - sr * spi * cy,
        ]
    )


@cached_njit(fastmath=False)
def estimator_step(
    state, gyro, accel, mag, baro_alt_m, gps_pos, gps_vel, gps_ok, dt, g, decl, gains, at_rest
):
    """One filter step. Returns the new state (the input is not modified).

    gyro rad/s (body FRD), accel m/s^2 (specific force, body), mag any unit (body), baro
    altitude m (up), GPS position m and velocity m/s (NED from home), ``gps_ok`` 1/0, ``dt`` s,
    ``g`` m/s^2, ``decl`` magnetic declination rad, ``gains`` = (kp_acc, kp_mag, k_pos, k_vel,
    ki_acc): tilt and heading bandwidths 1/s, position and velocity correction 1/s, gyro-bias
    learning 1/s^2. ``at_rest`` 1/0: disarmed on the ground (fast tilt/heading gains, the gyro
    bias taken from the gyro itself while it reads below ``BIAS_RATE_MAX``).
    """
    s = state.copy()
    kp_acc, kp_mag, k_pos, k_vel, ki_acc = gains[0], gains[1], gains[2], gains[3], gains[4]
    rest = at_rest > 0.5
    if rest:
        kp_acc *= GROUND_GAIN
        kp_mag *= GROUND_GAIN
    if s[INIT] < 0.5:
        q = _align(accel, mag, decl)
        s[QW : QZ + 1] = q
        s[PN] = gps_pos[0] if gps_ok > 0.5 else 0.0
        s[PE] = gps_pos[1] if gps_ok > 0.5 else 0.0
        s[PD] = -baro_alt_m
        s[VN] = gps_vel[0] if gps_ok > 0.5 else 0.0
        s[VE] = gps_vel[1] if gps_ok > 0.5 else 0.0
        s[VD] = gps_vel[2] if gps_ok > 0.5 else 0.0
        s[T_GPS] = 0.0 if gps_ok > 0.5 else 1e9
        for i in range(3):
            s[GV + i] = gps_vel[i] if gps_ok > 0.5 else 0.0
        s[AF : AF + 3] = 0.0
        s[BG : BG + 3] = 0.0
        s[DV : DV + 3] = 0.0
        s[T_DV] = 0.0
        R0 = _rot(q)
        for i in range(3):
            s[FN + i] = R0[i, 0] * accel[0] + R0[i, 1] * accel[1] + R0[i, 2] * accel[2]
        s[INIT] = 1.0
        _euler_into(s)
        return s
    q = s[QW : QZ + 1].copy()
    R = _rot(q)
    # -- attitude correction terms (body frame) ---------------------------------------------
    ex, ey, ez = 0.0, 0.0, 0.0
    a = dt / (TAU_ACC_S + dt)
    # Kinematic acceleration (NED) from GPS velocity. A receiver delivers a new velocity at
    # its own rate (5-10 Hz on a real one) and the sample is held in between, so the
    # derivative is taken over the time since the velocity last changed and held until the
    # next sample (differencing every tick would give zero, then a spike of rate-ratio times
    # the true acceleration).
    s[T_DV] += dt
    if gps_ok > 0.5:
        changed = gps_vel[0] != s[GV] or gps_vel[1] != s[GV + 1] or gps_vel[2] != s[GV + 2]
        if changed:
            fresh = s[T_DV] <= GPS_HOLD_MAX_S  # else: first sample after an outage, re-seed
            for i in range(3):
                s[DV + i] = (gps_vel[i] - s[GV + i]) / s[T_DV] if fresh else 0.0
                s[GV + i] = gps_vel[i]
            s[T_DV] = 0.0
        elif s[T_DV] > GPS_HOLD_MAX_S:
            s[DV : DV + 3] = 0.0  # unchanged for long: not accelerating
    else:
        s[DV : DV + 3] = 0.0  # without GPS: assume "not accelerating"
    # The accelerometer, rotated to NED, goes through the same low-pass as the GPS
    # acceleration: both then carry the same lag and the gravity reference a - f stays
    # aligned in time through a manoeuvre (unfiltered f against a lagged a points the
    # reference off by the acceleration change of the last TAU_ACC_S).
    for i in range(3):
        s[AF + i] += a * (s[DV + i] - s[AF + i])
        fi = R[i, 0] * accel[0] + R[i, 1] * accel[1] + R[i, 2] * accel[2]
        s[FN + i] += a * (fi - s[FN + i])
    # gravity in NED = a - f (f = specific force); "down" measured vs estimated (0, 0, 1)
    gn0, gn1, gn2 = s[AF] - s[FN], s[AF + 1] - s[FN + 1], s[AF + 2] - s[FN + 2]
    fn = math.sqrt(gn0 * gn0 + gn1 * gn1 + gn2 * gn2)
    if fn > 1e-6 and abs(fn - g) < ACC_GATE * g:
        # Mahony: e = v_meas x v_est, here in NED ((m) x (0, 0, 1)), then into body axes
        cx, cy = kp_acc * gn1 / fn, -kp_acc * gn0 / fn
        ex += R[0, 0] * cx + R[1, 0] * cy
        ey += R[0, 1] * cx + R[1, 1] * cy
        ez += R[0, 2] * cx + R[1, 2] * cy
    mn = math.sqrt(mag[0] ** 2 + mag[1] ** 2 + mag[2] ** 2)
    if mn > 1e-9:
        hx = R[0, 0] * mag[0] + R[0, 1] * mag[1] + R[0, 2] * mag[2]
        hy = R[1, 0] * mag[0] + R[1, 1] * mag[1] + R[1, 2] * mag[2]
        if hx * hx + hy * hy > 1e-12:
            psi_mag = math.atan2(-hy, hx) + decl  # heading error only, in the world frame
            err = psi_mag
            err = (err + math.pi) % (2 * math.pi) - math.pi
            # rotate a world-down yaw correction into body axes: R^T (0, 0, err)
            ex += kp_mag * err * R[2, 0]
            ey += kp_mag * err * R[2, 1]
            ez += kp_mag * err * R[2, 2]
    # bias learning: the correction that persists is gyro bias (Mahony's integral term);
    # only while turning slowly, since in a manoeuvre the correction is transient error
    ki = ki_acc / max(kp_acc, 1e-9)
    errs = (ex, ey, ez)
    ux, uy, uz = gyro[0] - s[BG], gyro[1] - s[BG + 1], gyro[2] - s[BG + 2]
    slow = ux * ux + uy * uy + uz * uz < BIAS_RATE_MAX * BIAS_RATE_MAX
    if rest and slow:
        ab = dt / (TAU_BIAS_REST_S + dt)
        for i in range(3):
            b = s[BG + i] + ab * (gyro[i] - s[BG + i])
            s[BG + i] = min(max(b, -BIAS_MAX), BIAS_MAX)
    elif slow:
        for i in range(3):
            b = s[BG + i] - ki * errs[i] * dt
            s[BG + i] = min(max(b, -BIAS_MAX), BIAS_MAX)
    wx = gyro[0] - s[BG] + ex
    wy = gyro[1] - s[BG + 1] + ey
    wz = gyro[2] - s[BG + 2] + ez
    # -- exact quaternion integration: q <- q * exp(w dt / 2) ----------------------------------
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    ang = 0.5 * wn * dt
    if wn > 1e-12:
        c, sn = math.cos(ang), math.sin(ang) / wn
    else:
        c, sn = 1.0, 0.5 * dt
    rw, rx, ry, rz = c, wx * sn, wy * sn, wz * sn
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    nw = qw * rw - qx * rx - qy * ry - qz * rz
    nx = qw * rx + qx * rw + qy * rz - qz * ry
    ny = qw * ry - qx * rz + qy * rw + qz * rx
    nz = qw * rz + qx * ry - qy * rx + qz * rw
    inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    if nw < 0:
        inv = -inv  # keep the scalar part non-negative (one sign for one attitude)
    s[QW], s[QX], s[QY], s[QZ] = nw * inv, nx * inv, ny * inv, nz * inv
    _euler_into(s)
    # -- translation: predict with the accelerometer (attitude at the start of the step) ------
    an = R[0, 0] * accel[0] + R[0, 1] * accel[1] + R[0, 2] * accel[2]
    ae = R[1, 0] * accel[0] + R[1, 1] * accel[1] + R[1, 2] * accel[2]
    ad = R[2, 0] * accel[0] + R[2, 1] * accel[1] + R[2, 2] * accel[2] + g
    s[PN] += s[VN] * dt + 0.5 * an * dt * dt
    s[PE] += s[VE] * dt + 0.5 * ae * dt * dt
    s[PD] += s[VD] * dt + 0.5 * ad * dt * dt
    s[VN] += an * dt
    s[VE] += ae * dt
    s[VD] += ad * dt
    # -- corrections ---------------------------------------------------------------------------
    if gps_ok > 0.5:
        s[T_GPS] = 0.0
        s[PN] += k_pos * dt * (gps_pos[0] - s[PN])
        s[PE] += k_pos * dt * (gps_pos[1] - s[PE])
        s[VN] += k_vel * dt * (gps_vel[0] - s[VN])
        s[VE] += k_vel * dt * (gps_vel[1] - s[VE])
        s[VD] += k_vel * dt * (gps_vel[2] - s[VD])
    else:
        s[T_GPS] += dt
    e_d = -baro_alt_m - s[PD]
    s[PD] += k_pos * dt * e_d
    s[VD] += K_VBARO * dt * e_d
    return s


@dataclass(frozen=True, slots=True)
class Estimate:
    """What the vehicle knows. Quaternion scalar first (body FRD -> NED), Euler ZYX rad."""

    quaternion_wxyz: tuple[float, float, float, float]
    euler_rad: tuple[float, float, float]
    omega_body_rad_s: tuple[float, float, float]
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    position_valid: bool  # horizontal position from GPS is current


def quat_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) in rad from a scalar-first unit quaternion."""
    phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    st = 2.0 * (qw * qy - qz * qx)
    theta = math.asin(max(-1.0, min(1.0, st)))
    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return phi, theta, psi


class Estimator:
    """Holds the filter state between steps; ``update()`` returns an :class:`Estimate`."""

    def __init__(
        self,
        gravity_m_s2: float = 9.80665,
        declination_rad: float = 0.0,
        gains: tuple[float, float, float, float, float] = (KP_ACC, KP_MAG, K_POS, K_VEL, KI_ACC),
    ) -> None:
        self.g = float(gravity_m_s2)
        self.decl = float(declination_rad)
        self.gains = np.array(gains, dtype=np.float64)
        if (
            self.gains.shape != (5,)
            or not np.all(np.isfinite(self.gains))
            or np.any(self.gains < 0)
        ):
            raise ValueError(f"gains: expected 5 finite values >= 0, got {gains!r}")
        self.state = np.zeros(N_STATE)
        self._zero3 = np.zeros(3)

    def reset(self) -> None:
        """Forget everything: the next :meth:`update` aligns from that sample, at rest."""
        self.state = np.zeros(N_STATE)

    def initialise(
        self,
        quaternion_wxyz,
        position_ned_m,
        velocity_ned_m_s,
        acceleration_ned_m_s2=(0.0, 0.0, 0.0),
        gyro_bias_rad_s=(0.0, 0.0, 0.0),
    ) -> Estimate:
        """Start converged at a known state instead of aligning at rest.

        For a run that begins in flight (the paper's scenarios start tilted, at hover thrust
        and moving): the ground alignment would read the thrust axis as "down". This stands
        for an estimator that has been running before t = 0. Quaternion scalar first (body
        FRD -> NED), position m and velocity m/s NED, the vehicle's own acceleration m/s^2
        NED (what the GPS-velocity derivative would show), gyro bias rad/s body. Raises
        ValueError on a non-finite value or a quaternion that is not unit length.
        """
        vals = {
            "quaternion_wxyz": (quaternion_wxyz, 4),
            "position_ned_m": (position_ned_m, 3),
            "velocity_ned_m_s": (velocity_ned_m_s, 3),
            "acceleration_ned_m_s2": (acceleration_ned_m_s2, 3),
            "gyro_bias_rad_s": (gyro_bias_rad_s, 3),
        }
        arr: dict[str, np.ndarray] = {}
        for name, (v, n) in vals.items():
            try:
                x = np.asarray(v, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                x = np.empty(0)
            if x.shape != (n,) or not np.all(np.isfinite(x)):
                raise ValueError(f"{name}: expected {n} finite values, got {v!r}")
            arr[name] = x
        q = arr["quaternion_wxyz"]
        qn = float(np.linalg.norm(q))
        if abs(qn - 1.0) > 1e-3:
            raise ValueError(f"quaternion_wxyz: not unit length (|q| = {qn:.6g})")
        q = q / qn if q[0] >= 0 else -q / qn
        s = np.zeros(N_STATE)
        s[QW : QZ + 1] = q
        s[PN : PD + 1] = arr["position_ned_m"]
        s[VN : VD + 1] = arr["velocity_ned_m_s"]
        s[GV : GV + 3] = arr["velocity_ned_m_s"]
        acc = arr["acceleration_ned_m_s2"]
        s[AF : AF + 3] = acc
        s[DV : DV + 3] = acc
        s[FN : FN + 3] = acc - np.array([0.0, 0.0, self.g])  # specific force f = a - g
        s[BG : BG + 3] = np.clip(arr["gyro_bias_rad_s"], -BIAS_MAX, BIAS_MAX)
        s[INIT] = 1.0
        _euler_into(s)
        self.state = s
        return self.estimate()

    @property
    def aligned(self) -> bool:
        return self.state[INIT] > 0.5

    def update(self, sensors, dt_s: float, at_rest: bool = False) -> Estimate:
        """Advance with one :class:`simulator.SensorSample` taken ``dt_s`` after the last.

        ``at_rest``: the vehicle is disarmed on the ground (the caller knows, the filter does
        not): tilt and heading converge :data:`GROUND_GAIN` times faster and the gyro bias is
        the gyro's own average (the body does not turn). Never in flight."""
        st = estimator_step(
            self.state,
            sensors.gyro_rad_s,
            sensors.accel_m_s2,
            sensors.mag_gauss,
            float(sensors.baro_alt_m),
            sensors.gps_position_ned_m,
            sensors.gps_velocity_ned_m_s,
            1.0 if sensors.gps_fix >= 3 else 0.0,
            dt_s,
            self.g,
            self.decl,
            self.gains,
            1.0 if at_rest else 0.0,
        )
        self.state = st
        return self.estimate(sensors.gyro_rad_s)

    def estimate(self, gyro=(0.0, 0.0, 0.0)) -> Estimate:
        v = self.state.tolist()  # one conversion: plain floats are cheaper downstream
        return Estimate(
            (v[QW], v[QX], v[QY], v[QZ]),
            (v[EU], v[EU + 1], v[EU + 2]),
            (float(gyro[0]) - v[BG], float(gyro[1]) - v[BG + 1], float(gyro[2]) - v[BG + 2]),
            (v[PN], v[PE], v[PD]),
            (v[VN], v[VE], v[VD]),
            v[T_GPS] < GPS_TIMEOUT_S,
        )
