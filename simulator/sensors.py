"""Sensor models: ideal readings from the true state plus seeded noise and constant bias.

All noise comes from the numpy Generator the Simulation injects (one seed reproduces a run).
With noise disabled the readings are exact (no noise and no bias), for control-design checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulator import kernel
from simulator import layout as L
from simulator.params import SensorParams
from trirotor_jit import cached_njit

# ISA troposphere: p = P0 (1 - L h / T0)^(g M / (R L))
_P0_PA = 101325.0
_ISA_K = 2.25577e-5  # L / T0 [1/m]
_ISA_EXP = 5.25588


def isa_pressure_pa(altitude_amsl_m: float) -> float:
    """Static pressure [Pa] of the ISA troposphere at altitude [m above sea level]."""
    return _P0_PA * (1.0 - _ISA_K * altitude_amsl_m) ** _ISA_EXP


@dataclass(frozen=True)
class SensorSample:
    """One reading of every sensor.

    gyro_rad_s: body FRD rates [rad/s]; accel_m_s2: specific force, body FRD [m/s^2] (reads
    (0, 0, -g) level at rest); mag_gauss: field in body FRD [gauss]; baro_alt_m: altitude
    above the ground reference [m, up]; baro_pressure_pa: static pressure [Pa];
    gps_position_ned_m, gps_velocity_ned_m_s: NED from the ground origin [m], [m/s];
    gps_fix: 3 = 3D; gps_satellites: count.
    """

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_gauss: np.ndarray
    baro_alt_m: float
    baro_pressure_pa: float
    gps_position_ned_m: np.ndarray
    gps_velocity_ned_m_s: np.ndarray
    gps_fix: int
    gps_satellites: int


NOISE_BLOCK = 64
"""Samples of noise drawn from the Generator at once (64 x 16 normals). A Generator's
``standard_normal`` fills its output in order, so one draw of (64, 16) gives exactly the
numbers 64 draws of 16 would: the readings do not change, the per-sample draw cost does."""


@cached_njit(error_model="numpy")
def sense_kernel(x, u, p, y, need_outputs, mag_ned, bias, std, noise, noise_on, v):
    """One sample of the 16 sensor channels into ``v`` from the kernel state ``x``, inputs
    ``u`` and params ``p`` (layout.X_*, U_*, P_*). ``y`` holds the kernel outputs; they are
    recomputed first if ``need_outputs``. ``noise``: 16 standard normals, used if
    ``noise_on``. Same arithmetic, in the same order, as :meth:`SensorModel.sample`."""
    if need_outputs:
        kernel.outputs(x, u, p, y)
    v[0] = x[L.X_P]
    v[1] = x[L.X_Q]
    v[2] = x[L.X_R]
    v[3] = y[L.Y_FSB_X]
    v[4] = y[L.Y_FSB_Y]
    v[5] = y[L.Y_FSB_Z]
    # np.dot, like numpy's matmul, is BLAS gemv: the same rounding as SensorModel.sample
    v[6:9] = np.dot(y[L.Y_R00 : L.Y_R00 + 9].reshape(3, 3).T, mag_ned)
    v[9] = -x[L.X_PD]
    v[10] = x[L.X_PN]
    v[11] = x[L.X_PE]
    v[12] = x[L.X_PD]
    v[13] = x[L.X_VN]
    v[14] = x[L.X_VE]
    v[15] = x[L.X_VD]
    if noise_on:
        for i in range(16):
            v[i] = v[i] + (bias[i] + std[i] * noise[i])


class SensorModel:
    """All sensors of one vehicle: biases and noise levels from SensorParams, precomputed
    as one 16-channel vector (gyro 3, accel 3, mag 3, baro 1, GPS position 3, GPS velocity 3)
    so one draw and one fused update make a sample."""

    def __init__(self, sp: SensorParams, ground_altitude_amsl_m: float) -> None:
        self.params = sp
        self.ground_altitude_amsl_m = float(ground_altitude_amsl_m)
        self._mag_ned = np.array(sp.mag_field_ned_gauss, dtype=float)
        self._bias = np.zeros(16)
        self._bias[0:3] = sp.gyro_bias_rad_s
        self._bias[3:6] = sp.accel_bias_m_s2
        self._bias[6:9] = sp.mag_bias_gauss
        self._bias[9] = sp.baro_bias_m
        self._bias[10:13] = sp.gps_position_bias_m
        self._std = np.empty(16)
        self._std[0:3] = sp.gyro_noise_rad_s
        self._std[3:6] = sp.accel_noise_m_s2
        self._std[6:9] = sp.mag_noise_gauss
        self._std[9] = sp.baro_noise_m
        self._std[10:13] = sp.gps_position_noise_m
        self._std[13:16] = sp.gps_velocity_noise_m_s
        self._satellites = int(sp.gps_satellites)
        self._noise = np.zeros((NOISE_BLOCK, 16))
        self._noise_next = NOISE_BLOCK  # the block is used up: draw on the next noisy sample
        self._noise_rng: np.random.Generator | None = None

    def kernel_args(self) -> tuple:
        """(mag_ned, bias, std, noise, noise_on) for :func:`sense_kernel`, noise off."""
        return (self._mag_ned, self._bias, self._std, self._noise[0], False)

    def sample_state(
        self,
        rng: np.random.Generator,
        noise: bool,
        x: np.ndarray,
        u: np.ndarray,
        p: np.ndarray,
        y: np.ndarray,
        need_outputs: bool,
    ) -> SensorSample:
        """:meth:`sample` straight from the kernel's state, inputs and params (for
        ``Simulation.sensors``: one compiled call instead of a dozen numpy operations),
        refreshing the outputs ``y`` first if ``need_outputs``. Readings are bit-identical
        to :meth:`sample` on the same truth and the same Generator."""
        if noise:
            if rng is not self._noise_rng or self._noise_next == NOISE_BLOCK:
                if rng is not self._noise_rng:
                    # another Generator (a reset): normals drawn ahead for the old one are
                    # not this one's
                    self._noise_rng = rng
                self._noise = rng.standard_normal((NOISE_BLOCK, 16))
                self._noise_next = 0
            n = self._noise[self._noise_next]
            self._noise_next += 1
        else:
            n = self._noise[0]
        v = np.empty(16)
        sense_kernel(x, u, p, y, need_outputs, self._mag_ned, self._bias, self._std, n, noise, v)
        return self._sample_of(v)

    def _sample_of(self, v: np.ndarray) -> SensorSample:
        """The reading from the 16 sensed values (gyro, accel, mag, baro altitude, GPS)."""
        baro = float(v[9])
        return SensorSample(
            gyro_rad_s=v[0:3],
            accel_m_s2=v[3:6],
            mag_gauss=v[6:9],
            baro_alt_m=baro,
            baro_pressure_pa=isa_pressure_pa(self.ground_altitude_amsl_m + baro),
            gps_position_ned_m=v[10:13],
            gps_velocity_ned_m_s=v[13:16],
            gps_fix=3,
            gps_satellites=self._satellites,
        )

    def sample(
        self,
        rng: np.random.Generator,
        noise: bool,
        omega_body_rad_s: np.ndarray,
        specific_force_body_m_s2: np.ndarray,
        rot_body_to_ned: np.ndarray,
        position_ned_m: np.ndarray,
        velocity_ned_m_s: np.ndarray,
    ) -> SensorSample:
        """Read all sensors once from the true quantities (body FRD rates [rad/s], specific
        force [m/s^2], rotation body -> NED, NED position [m] and velocity [m/s])."""
        v = np.empty(16)
        v[0:3] = omega_body_rad_s
        v[3:6] = specific_force_body_m_s2
        v[6:9] = rot_body_to_ned.T @ self._mag_ned
        v[9] = -position_ned_m[2]
        v[10:13] = position_ned_m
        v[13:16] = velocity_ned_m_s
        if noise:
            # one draw of 16 normals per sample, in a fixed order, keeps runs reproducible
            v += self._bias + self._std * rng.standard_normal(16)
        return self._sample_of(v)
