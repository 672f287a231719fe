"""Sensor models: ideal readings from the true state plus seeded noise and constant bias.

All noise comes from the numpy Generator the Simulation injects (one seed reproduces a run).
With noise disabled the readings are exact (no noise and no bias), for control-design checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulator.params import SensorParams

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


def sample(
    sp: SensorParams,
    rng: np.random.Generator,
    noise: bool,
    omega_body_rad_s: np.ndarray,
    specific_force_body_m_s2: np.ndarray,
    rot_body_to_ned: np.ndarray,
    position_ned_m: np.ndarray,
    velocity_ned_m_s: np.ndarray,
    ground_altitude_amsl_m: float,
) -> SensorSample:
    """Read all sensors once from the true quantities."""
    mag = rot_body_to_ned.T @ np.asarray(sp.mag_field_ned_gauss)
    alt = -float(position_ned_m[2])
    gyro = omega_body_rad_s.copy()
    acc = specific_force_body_m_s2.copy()
    pos = position_ned_m.copy()
    vel = velocity_ned_m_s.copy()
    baro = alt
    if noise:
        # one draw of 16 normals per sample, in a fixed order, keeps runs reproducible
        n = rng.standard_normal(16)
        gyro += np.asarray(sp.gyro_bias_rad_s) + sp.gyro_noise_rad_s * n[0:3]
        acc += np.asarray(sp.accel_bias_m_s2) + sp.accel_noise_m_s2 * n[3:6]
        mag = mag + sp.mag_noise_gauss * n[6:9]
        baro += sp.baro_bias_m + sp.baro_noise_m * n[9]
        pos += sp.gps_position_noise_m * n[10:13]
        vel += sp.gps_velocity_noise_m_s * n[13:16]
    return SensorSample(
        gyro_rad_s=gyro,
        accel_m_s2=acc,
        mag_gauss=mag,
        baro_alt_m=baro,
        baro_pressure_pa=isa_pressure_pa(ground_altitude_amsl_m + baro),
        gps_position_ned_m=pos,
        gps_velocity_ned_m_s=vel,
        gps_fix=3,
        gps_satellites=int(sp.gps_satellites),
    )
