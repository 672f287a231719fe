"""FlightControl: one control sample from a measurement and a setpoint to actuator commands.

The runtime calls :meth:`FlightControl.step` once per ``design.ts_s`` (100 Hz by default). It
runs the chosen four-channel controller (``fhybrid`` or ``arst``), adds the tilt-compensated
hover thrust to the altitude channel and allocates the result to rotor speeds and the tail
angle. It holds no clock: time advances one sample per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.allocation import Geometry, allocate_kernel
from autopilot.control.controllers import make_controller
from autopilot.control.design import ControlDesign

MIN_TILT_COS = 0.5
"""Tilt compensation 1/(cos phi cos theta) is capped at 2 (60 deg of combined tilt)."""


@dataclass(frozen=True, slots=True)
class Measurement:
    """State estimate the controller sees. Euler ZYX [rad], body FRD rates [rad/s],
    altitude up-positive [m], climb rate up-positive [m/s]."""

    euler_rad: tuple[float, float, float] | np.ndarray
    omega_body_rad_s: tuple[float, float, float] | np.ndarray
    altitude_m: float
    climb_m_s: float


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What guidance or the pilot asks for.

    ``euler_rad``: roll, pitch, yaw targets [rad]. ``altitude_m``: height target [m, up]; None
    holds the last target (the current height on first use). ``thrust_n``: if given, the total
    thrust [N] is commanded directly and the altitude loop is bypassed. ``yaw_rate_rad_s``: if
    given, the yaw target integrates this rate and ``euler_rad[2]`` is ignored.
    """

    euler_rad: tuple[float, float, float] | np.ndarray
    altitude_m: float | None = None
    thrust_n: float | None = None
    yaw_rate_rad_s: float | None = None


@dataclass(frozen=True, slots=True)
class Actuation:
    """Commands for the simulator plus what produced them."""

    w_ref_rad_s: np.ndarray
    """Rotor speed commands (3) [rad/s]."""
    alpha_rad: float
    """Tail tilt command [rad]."""
    torque_nm: np.ndarray
    """Body moments (L, M, N) asked by the controller [N m] (before saturation)."""
    thrust_n: float
    """Total thrust asked [N, up-positive] (before saturation)."""
    saturated: bool


class FlightControl:
    """Attitude + altitude control and allocation, stepped once per ``design.ts_s``."""

    def __init__(self, design: ControlDesign, geometry: Geometry, controller: str = "fhybrid"):
        self.design = design
        self.geometry = geometry
        self.controller = make_controller(controller, design)
        self._g = geometry.packed()
        self._y = np.zeros(4)
        self._uc = np.zeros(4)
        self._out = np.empty(9)
        self._hover_n = design.mass_kg * design.gravity_m_s2
        self._started = False
        self._alt_sp: float | None = None
        self._psi_sp = 0.0
        self._bypass = False
        self.saturated_steps = 0
        self.steps = 0

    @property
    def name(self) -> str:
        return self.controller.name

    def reset(self, meas: Measurement) -> None:
        """Start from ``meas`` at rest: targets = current attitude and height."""
        y = self._measure(meas)
        self.controller.reset(y, uc0=y)
        self._alt_sp = float(y[3])
        self._psi_sp = float(y[2])
        self._started = True
        self._bypass = False

    def step(self, meas: Measurement, sp: Setpoint) -> Actuation:
        """One control sample. Raises ValueError on a non-finite measurement or setpoint."""
        if not self._started:
            self.reset(meas)
        y = self._measure(meas)
        uc = self._uc
        e = sp.euler_rad
        if len(e) != 3:
            raise ValueError(f"Setpoint.euler_rad needs 3 entries, got {len(e)}")
        uc[0] = e[0]
        uc[1] = e[1]
        if sp.yaw_rate_rad_s is not None:
            rate = float(sp.yaw_rate_rad_s)
            if not math.isfinite(rate):
                raise ValueError(f"Setpoint.yaw_rate_rad_s not finite: {rate}")
            self._psi_sp = math.remainder(self._psi_sp + rate * self.design.ts_s, 2 * math.pi)
        else:
            self._psi_sp = float(e[2])
        uc[2] = self._psi_sp
        bypass = sp.thrust_n is not None
        if bypass:
            thrust_cmd = float(sp.thrust_n)
            if not (math.isfinite(thrust_cmd) and thrust_cmd >= 0.0):
                raise ValueError(f"Setpoint.thrust_n must be finite and >= 0, got {thrust_cmd}")
            uc[3] = y[3]  # altitude loop idles on the current height
        else:
            if sp.altitude_m is not None:
                alt = float(sp.altitude_m)
                if not math.isfinite(alt):
                    raise ValueError(f"Setpoint.altitude_m not finite: {alt}")
                self._alt_sp = alt
            elif self._alt_sp is None or self._bypass:
                self._alt_sp = float(y[3])
            if self._bypass:
                # Coming back from direct thrust: restart the altitude loop from here.
                self.controller.reset_channel(3, float(y[3]), self._alt_sp)
            uc[3] = self._alt_sp
        self._bypass = bypass
        if not (math.isfinite(uc[0]) and math.isfinite(uc[1]) and math.isfinite(uc[2])):
            raise ValueError(f"Setpoint.euler_rad not finite: {list(e)}")
        u = self.controller.step(y, uc)
        if bypass:
            col = thrust_cmd
        else:
            tilt = max(math.cos(y[0]) * math.cos(y[1]), MIN_TILT_COS)
            col = self._hover_n / tilt + u[3]
        out = self._out
        allocate_kernel(col, u[0], u[1], u[2], self._g, out)
        sat = out[4] > 0.5
        self.steps += 1
        if sat:
            self.saturated_steps += 1
        return Actuation(
            w_ref_rad_s=out[:3].copy(),
            alpha_rad=float(out[3]),
            torque_nm=u[:3].copy(),
            thrust_n=float(col),
            saturated=bool(sat),
        )

    def internals(self) -> dict[str, float]:
        """Controller internals plus targets and saturation counters."""
        d = self.controller.internals()
        d["alt_sp_m"] = float(self._alt_sp) if self._alt_sp is not None else math.nan
        d["psi_sp_rad"] = float(self._psi_sp)
        d["saturated_steps"] = float(self.saturated_steps)
        d["steps"] = float(self.steps)
        return d

    def _measure(self, meas: Measurement) -> np.ndarray:
        y = self._y
        e = meas.euler_rad
        y[0] = e[0]
        y[1] = e[1]
        y[2] = e[2]
        y[3] = meas.altitude_m
        if not (
            math.isfinite(y[0])
            and math.isfinite(y[1])
            and math.isfinite(y[2])
            and math.isfinite(y[3])
        ):
            raise ValueError(f"measurement not finite: euler={list(e)}, altitude={meas.altitude_m}")
        return y
