"""The two parameter presets, as nested plain dicts (the same shape as a TOML file).

``paper``
    Table 5 of the paper: Ix 0.3105, Iy 0.2112, Iz 0.2215 kg m^2, l 0.305 m, m 0.785 kg.
    Those inertias cannot belong to a 0.785 kg craft with 0.305 m arms. Even with all of the
    mass at the rotor tips (the largest inertia a craft of that span can have), Iz <= m l^2 =
    0.073 kg m^2, and Ix, Iy are smaller still (rotors 1, 2 sit at |y| = l sin 60, rotor 3 at
    y = 0, so Ix <= m (l sin 60)^2 = 0.055 kg m^2). Table 5 needs a radius of gyration of
    sqrt(0.3105 / 0.785) = 0.63 m about x: twice the arm length, and Ix > Iz would need the
    mass spread further vertically than horizontally, unlike any flat multirotor frame
    (a flat frame has Iz ~ Ix + Iy). They are 20-30x too large; the attitude dynamics they
    produce are about 5x slower than a real craft's. We keep them only to reproduce the paper.
    The paper gives no rotor or motor data. kf and the motor are those of the realistic
    preset; km is chosen so the tail trim is CONTROL_SPEC's alpha_trim = atan(km/(kf l)) =
    10.8 deg (km/kf = 0.0582 m, a high-drag propeller). No battery is modelled in the paper;
    it gets the realistic 3S pack.

``realistic``
    A 0.9 kg Y3/T-layout tri-rotor with 0.305 m arms, 10x4.5 in propellers, 920 KV
    2212-class motors and a 3S 2200 mA h LiPo (the classic tricopter build):

    * Mass 0.9 kg: frame and arms 0.25 kg, three motors with props 0.2 kg, tail servo and mount
      0.04 kg, ESCs 0.08 kg, flight controller, receiver, GPS 0.1 kg, battery 0.19 kg... 0.86-0.9.
    * Inertia: point masses of 0.07 kg (motor + prop + share of arm) at the three rotor hubs
      plus a 0.55 kg central body of ~0.1 m give Iz = 3 * 0.07 * 0.305^2 + 0.002 = 0.0215;
      Ix = Iy ~ Iz / 2 + 0.001 (three-fold symmetry makes Ix = Iy for the hub masses).
      Hence (0.0115, 0.0115, 0.0215) kg m^2; it satisfies the triangle inequalities.
    * Propeller: APC-like 10x4.5 static Ct ~ 0.11, Cp ~ 0.045 (UIUC propeller database
      range); kf = Ct rho D^4 / (4 pi^2) = 1.1e-5 N/(rad/s)^2; km = Cp rho D^5 / (8 pi^3) so
      km/kf = Cp D / (2 pi Ct) = 0.0165 m: km = 1.8e-7 N m/(rad/s)^2. Hover needs
      w = sqrt(m g / (3 kf)) ~ 515 rad/s (4900 rpm), 2.9 N per rotor.
    * Motor: 920 KV -> Ke = Kt = 60 / (2 pi 920) = 0.01038 V s/rad (SI: Ke = Kt);
      R = 0.10 ohm (2212 windings, 0.08-0.12 ohm); L - M = 75 uH so the electrical time
      constant (L-M)/R = 0.75 ms (CONTROL_SPEC); rotor + 10 in prop inertia Jr = 7.5e-5 kg m^2
      (a 12 g prop of 0.254 m: m D^2 / 12 = 6.5e-5, plus the bell); viscous friction
      beta = 5e-6 N m s/rad (no-load current ~0.5 A at 1000 rad/s); 7 pole pairs (12N14P).
    * ESC speed loop Kp = 0.01 V s/rad gives a linearised rotor-speed lag near 30 ms at hover,
      the tau_m = 0.03 s CONTROL_SPEC's linear checks assume.
    * Battery 3S 2.2 A h, R0 = 3 x 8 mohm + wiring = 0.03 ohm, polarisation R1 = 0.015 ohm,
      C1 = 2000 F (tau ~ 30 s). Avionics draw 0.3 A.
    * Servo: tau 0.05 s, +-60 deg (CONTROL_SPEC). Max rotor speed 850 rad/s, below the
      ~870 rad/s the motor reaches at 11.1 V with this propeller (thrust-to-weight ~2.7).
    * Drag: c_d = m g / v_term with v_term = 15 m/s (ArduPilot SITL).
"""

from __future__ import annotations

import math
from typing import Any

_G = 9.80665


def _motor() -> dict[str, Any]:
    ke = 60.0 / (2.0 * math.pi * 920.0)
    return {
        "resistance_ohm": 0.10,
        "inductance_h": 75e-6,
        "ke_v_s_rad": ke,
        "kt_nm_a": ke,
        "friction_nm_s_rad": 5e-6,
        "pole_pairs": 7,
        "rotor_inertia_kg_m2": 7.5e-5,
        "esc_kp_v_s_rad": 0.01,
    }


def _battery() -> dict[str, Any]:
    return {
        "cells": 3,
        "capacity_ah": 2.2,
        "r0_ohm": 0.03,
        "r1_ohm": 0.015,
        "c1_f": 2000.0,
        "avionics_current_a": 0.3,
        "initial_soc": 1.0,
    }


def _sensors() -> dict[str, Any]:
    # MPU-6000/ICM-20602-class IMU at ~1 kHz, HMC5883-class magnetometer, MS5611 barometer,
    # u-blox M8 GPS: typical datasheet / ArduPilot SITL noise levels.
    return {
        "gyro_noise_rad_s": 0.003,
        "gyro_bias_rad_s": [0.001, -0.0015, 0.0005],
        "accel_noise_m_s2": 0.03,
        "accel_bias_m_s2": [0.02, -0.01, 0.03],
        "mag_noise_gauss": 0.003,
        "mag_field_ned_gauss": [0.21, 0.01, 0.43],
        # constant offsets off by default (a calibrated craft); set them to study estimators
        "mag_bias_gauss": [0.0, 0.0, 0.0],
        "baro_noise_m": 0.1,
        "baro_bias_m": 0.2,
        "gps_position_noise_m": 0.3,
        "gps_position_bias_m": [0.0, 0.0, 0.0],
        "gps_velocity_noise_m_s": 0.05,
        "gps_satellites": 12,
    }


def _environment() -> dict[str, Any]:
    return {
        "ground_altitude_amsl_m": 0.0,
        "turbulence_tau_s": 2.0,
    }


def realistic() -> dict[str, Any]:
    """The realistic preset (see module docstring for the reasoning behind each number)."""
    mass = 0.9
    return {
        "name": "realistic",
        "mass_kg": mass,
        "inertia_kg_m2": [0.0115, 0.0115, 0.0215],
        "arm_length_m": 0.305,
        "kf": 1.1e-5,
        "km": 1.8e-7,
        "max_rotor_speed_rad_s": 850.0,
        "servo_tau_s": 0.05,
        "servo_limit_rad": math.radians(60.0),
        "gravity_m_s2": _G,
        "drag_coeff_n_s_m": mass * _G / 15.0,
        "gyroscopic": True,
        "physics_dt_s": 1e-3,
        "integrator": "fast",
        "motor": _motor(),
        "battery": _battery(),
        "sensors": _sensors(),
        "environment": _environment(),
    }


def paper() -> dict[str, Any]:
    """The paper preset: Table 5 plus the realistic drive train (see module docstring)."""
    mass = 0.785
    kf = 1.1e-5
    l = 0.305
    d = realistic()
    d.update(
        {
            "name": "paper",
            "mass_kg": mass,
            "inertia_kg_m2": [0.3105, 0.2112, 0.2215],
            "arm_length_m": l,
            "kf": kf,
            # km / kf = l tan(10.8 deg): CONTROL_SPEC's alpha_trim
            "km": kf * l * math.tan(math.radians(10.8)),
            "max_rotor_speed_rad_s": 720.0,
            "drag_coeff_n_s_m": mass * _G / 15.0,
        }
    )
    return d


PRESETS = {"paper": paper, "realistic": realistic}
