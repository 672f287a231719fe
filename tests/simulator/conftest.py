"""Shared helpers for the simulator tests."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import Simulation, hover_trim, load_params
from simulator import layout as L


@pytest.fixture(scope="session")
def realistic():
    return load_params("realistic")


@pytest.fixture(scope="session")
def paper():
    return load_params("paper")


def hovering(p, seed: int = 0, noise: bool = False, altitude_m: float = 20.0) -> Simulation:
    """A Simulation airborne at the full hover trim (rotors, tail, trim roll)."""
    t = hover_trim(p)
    sim = Simulation(p, seed=seed, noise=noise)
    sim.reset(
        position_ned_m=(0.0, 0.0, -altitude_m),
        euler_rad=(t.roll_rad, 0.0, 0.0),
        on_ground=False,
        motors_at_hover=True,
    )
    return sim


def steady_state(p, w: np.ndarray, alpha: float, euler=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    """A kernel state at rotor speeds w with the motors' steady currents, airborne."""
    from simulator.frames import quat_from_euler

    x = np.zeros(L.NX)
    x[L.X_PD] = -50.0
    x[L.X_QW : L.X_QZ + 1] = quat_from_euler(*euler)
    x[L.X_P : L.X_R + 1] = omega
    x[L.X_W0 : L.X_W0 + 3] = w
    m = p.motor
    x[L.X_I0 : L.X_I0 + 3] = (m.friction_nm_s_rad * w + p.km * w * w) / m.kt_nm_a
    x[L.X_ALPHA] = alpha
    return x


def inputs(w_ref=(0.0, 0.0, 0.0), alpha=0.0, eff=(1.0, 1.0, 1.0)) -> np.ndarray:
    u = np.zeros(L.NU)
    u[L.U_WREF0 : L.U_WREF0 + 3] = w_ref
    u[L.U_ALPHA_CMD] = alpha
    u[L.U_EFF0 : L.U_EFF0 + 3] = eff
    return u
