"""Wind: steady mean + seeded first-order Gauss-Markov turbulence + discrete 1-cosine gusts.

The turbulence is a first-order Gauss-Markov process per NED axis (the low-order form of the
Dryden model), stationary standard deviation ``turbulence_std_m_s`` and correlation time
``turbulence_tau_s``; it is updated with its exact discretisation
``x+ = a x + sqrt(1 - a^2) sigma n``, ``a = exp(-dt/tau)``, so its statistics do not depend on
the caller's step. Gusts follow the MIL-F-8785C discrete 1-cosine shape
``v(t) = V/2 (1 - cos(2 pi t / d))`` over their duration d, peak V at d/2.
"""

from __future__ import annotations

import math

import numpy as np


def _vec3(name: str, v) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected 3 values, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, got {a.tolist()}")
    return a


class Wind:
    """Wind velocity in NED [m/s] as a function of simulated time; state advanced by step()."""

    def __init__(self, rng: np.random.Generator, tau_s: float) -> None:
        self._rng = rng
        self._tau_s = tau_s
        self.mean_ned_m_s = np.zeros(3)
        self.turbulence_std_m_s = 0.0
        self._turb = np.zeros(3)
        self._gusts: list[tuple[float, float, np.ndarray]] = []  # (start_s, duration_s, peak)

    def set(self, mean_ned_m_s, turbulence_std_m_s: float) -> None:
        """Mean wind [m/s, NED] and turbulence 1-sigma [m/s]; refuses non-finite values."""
        mean = _vec3("mean_ned_m_s", mean_ned_m_s)
        sd = float(turbulence_std_m_s)
        if not math.isfinite(sd) or sd < 0.0:
            raise ValueError(
                f"turbulence_std_m_s: must be finite and >= 0, got {turbulence_std_m_s!r}"
            )
        self.mean_ned_m_s = mean
        if sd == 0.0:
            self._turb[:] = 0.0
        elif self.turbulence_std_m_s == 0.0:
            # start from the stationary distribution, not from calm
            self._turb = self._rng.normal(0.0, sd, 3)
        else:
            self._turb *= sd / self.turbulence_std_m_s
        self.turbulence_std_m_s = sd

    def gust(self, now_s: float, vector_ned_m_s, duration_s: float) -> None:
        """Add a 1-cosine gust starting at now_s [s], peak vector_ned_m_s [m/s], duration_s."""
        vec = _vec3("vector_ned_m_s", vector_ned_m_s)
        d = float(duration_s)
        if not math.isfinite(d) or d <= 0.0:
            raise ValueError(f"duration_s: must be finite and > 0, got {duration_s!r}")
        self._gusts.append((now_s, d, vec))

    def step(self, now_s: float, dt_s: float) -> np.ndarray:
        """Wind [m/s, NED] to hold over [now_s, now_s + dt_s]; advances the turbulence."""
        w = self.mean_ned_m_s.copy()
        if self.turbulence_std_m_s > 0.0:
            a = math.exp(-dt_s / self._tau_s)
            self._turb = a * self._turb + math.sqrt(1.0 - a * a) * self.turbulence_std_m_s * (
                self._rng.standard_normal(3)
            )
            w += self._turb
        if self._gusts:
            t_mid = now_s + 0.5 * dt_s
            alive = []
            for start, d, vec in self._gusts:
                tau = t_mid - start
                if tau < d:
                    alive.append((start, d, vec))
                    if tau >= 0.0:
                        w += 0.5 * vec * (1.0 - math.cos(2.0 * math.pi * tau / d))
            self._gusts = alive
        return w
