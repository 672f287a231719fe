"""The FlightControl sample as it was in Python before it moved into one numba kernel.

A test oracle only: tests/control/test_flight_kernel.py steps it next to the compiled
FlightControl on the same inputs and demands identical results bit for bit, for every option
(decoupling on and off, tail-gyroscopic yaw, lag-aware split) and both controllers. It is the
pre-kernel code of autopilot/control/flight.py (commit 23429b9), kept unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.allocation import SPIN, Geometry, allocate_kernel
from autopilot.control.controllers import make_controller
from autopilot.control.design import ControlDesign
from autopilot.control.flight import MIN_TILT_COS, Actuation, Measurement, Setpoint


class ReferenceFlightControl:
    """Attitude + altitude control and allocation, stepped once per ``design.ts_s``."""

    def __init__(
        self,
        design: ControlDesign,
        geometry: Geometry,
        controller: str = "fhybrid",
        decouple: bool = True,
        servo_split: bool = False,
        tail_gyro_yaw: bool = False,
    ):
        self.design = design
        self.geometry = geometry
        self.decouple = bool(decouple)
        self.tail_gyro_yaw = bool(tail_gyro_yaw)
        self._inertia = tuple(float(v) for v in design.inertia_kg_m2)
        self._jr = geometry.rotor_inertia_kg_m2
        self._torque = np.zeros(3)
        self.controller = make_controller(controller, design)
        self._g = geometry.packed()
        self._y = np.zeros(4)
        self._uc = np.zeros(4)
        self._out = np.empty(9)
        self._hover_n = design.mass_kg * design.gravity_m_s2
        allocate_kernel(self._hover_n, 0.0, 0.0, 0.0, self._g, 0.0, 0.0, self._out)
        self._w_last = self._out[:3].copy()
        self._alpha_last = float(self._out[3])
        # Tail servo model (first order): its angle at the start of each sample, and the
        # weight of that angle in the mean over the sample.
        tau_s = geometry.servo_tau_s
        ts = design.ts_s
        self._servo_decay = math.exp(-ts / tau_s) if tau_s > 0.0 else 0.0
        lag = tau_s / ts * (1.0 - self._servo_decay) if tau_s > 0.0 else 0.0
        # Splitting the thrust for the lagging servo's mean angle is an option (the default
        # is the commanded angle, as ArduPilot's AP_MotorsTri does); measured in
        # docs/CONTROL.md: about neutral over Monte-Carlo campaigns.
        self._lag_frac = lag if servo_split else 0.0
        self._alpha_now = self._alpha_last
        self._started = False
        self._alt_sp: float | None = None
        self._psi_sp = 0.0
        self._bypass = False
        self.saturated_steps = 0
        self.steps = 0

    @property
    def name(self) -> str:
        return self.controller.name

    def reset(
        self, meas: Measurement, sp: Setpoint | None = None, alpha_rad: float | None = None
    ) -> None:
        """Start from ``meas`` at rest. The reference histories hold ``sp`` (attitude and
        altitude targets) if given, else the current attitude and height. ``alpha_rad``: the
        tail's angle now, if known (default: the hover trim)."""
        if alpha_rad is not None:
            if not math.isfinite(alpha_rad):
                raise ValueError(f"alpha_rad not finite: {alpha_rad}")
            self._alpha_now = float(alpha_rad)
        y = self._measure(meas)
        uc0 = y.copy()
        if sp is not None:
            e = np.asarray(sp.euler_rad, dtype=float)
            if e.shape != (3,) or not np.all(np.isfinite(e)):
                raise ValueError(f"Setpoint.euler_rad must be 3 finite values, got {sp.euler_rad}")
            uc0[:3] = e
            if sp.altitude_m is not None:
                if not math.isfinite(sp.altitude_m):
                    raise ValueError(f"Setpoint.altitude_m not finite: {sp.altitude_m}")
                uc0[3] = sp.altitude_m
        uc0[2] = y[2] + math.remainder(uc0[2] - y[2], 2 * math.pi)  # yaw the short way
        self.controller.reset(y, uc0=uc0)
        self._alt_sp = float(uc0[3])
        self._psi_sp = math.remainder(float(uc0[2]), 2 * math.pi)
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
        if self.controller.name == "pid":
            # the PID's rate loop: body rates -> Euler rates, and the climb rate
            p, q, r = (float(v) for v in meas.omega_body_rad_s)
            sphi, cphi = math.sin(y[0]), math.cos(y[0])
            cth = max(math.cos(y[1]), 1e-6)
            rates = np.array(
                [
                    p + (q * sphi + r * cphi) * math.sin(y[1]) / cth,
                    q * cphi - r * sphi,
                    (q * sphi + r * cphi) / cth,
                    float(meas.climb_m_s),
                ]
            )
            u = self.controller.step(y, uc, rates)
        else:
            u = self.controller.step(y, uc)
        if bypass:
            col = thrust_cmd
        else:
            tilt = max(math.cos(y[0]) * math.cos(y[1]), MIN_TILT_COS)
            col = self._hover_n / tilt + u[3]
        tq = self._torque
        tq[0] = u[0]
        tq[1] = u[1]
        tq[2] = u[2]
        if self.decouple:
            self._feedforward(meas.omega_body_rad_s, tq)
        out = self._out
        allocate_kernel(col, tq[0], tq[1], tq[2], self._g, self._alpha_now, self._lag_frac, out)
        if self.decouple and self._jr > 0.0:
            # Tilting the tail turns rotor 3's angular momentum: a torque -Jr w3 d3 alpha_dot
            # (cos a, sin a) on pitch and yaw. The pitch part is a cross-coupling onto an axis
            # the rotors actuate within the sample: cancel its mean over the coming sample
            # (from the servo model's motion under this command) and allocate again. The yaw
            # part is the tail's own response to its motion; "cancelling" it through the same
            # lagging servo arrives too late and measured worse (docs/CONTROL.md), so it is
            # left to the yaw loop unless tail_gyro_yaw is set.
            a_cmd = out[3]
            a_end = a_cmd + (self._alpha_now - a_cmd) * self._servo_decay
            a_mid = 0.5 * (a_end + self._alpha_now)
            kick = self._jr * out[2] * SPIN[2] * (a_end - self._alpha_now) / self.design.ts_s
            tq[1] += kick * math.cos(a_mid)
            if self.tail_gyro_yaw:
                tq[2] += kick * math.sin(a_mid)
            allocate_kernel(col, tq[0], tq[1], tq[2], self._g, self._alpha_now, self._lag_frac, out)
        self._w_last[:] = out[:3]
        self._alpha_last = out[3]
        self._alpha_now = out[3] + (self._alpha_now - out[3]) * self._servo_decay
        sat = out[4] > 0.5
        self.steps += 1
        if sat:
            self.saturated_steps += 1
        return Actuation(
            w_ref_rad_s=out[:3].copy(),
            alpha_rad=float(out[3]),
            torque_nm=tq.copy(),
            thrust_n=float(col),
            saturated=bool(sat),
        )

    def _feedforward(self, omega, tq: np.ndarray) -> None:
        """Add ``w x (I w) + w x h_rotors`` (body FRD) to ``tq``."""
        p = float(omega[0])
        q = float(omega[1])
        r = float(omega[2])
        if not (math.isfinite(p) and math.isfinite(q) and math.isfinite(r)):
            raise ValueError(f"measurement not finite: omega={list(omega)}")
        ix, iy, iz = self._inertia
        tq[0] += (iz - iy) * q * r
        tq[1] += (ix - iz) * r * p
        tq[2] += (iy - ix) * p * q
        if self._jr > 0.0:
            w = self._w_last
            sa = math.sin(self._alpha_last)
            ca = math.cos(self._alpha_last)
            hy = self._jr * w[2] * SPIN[2] * sa
            hz = -self._jr * (SPIN[0] * w[0] + SPIN[1] * w[1] + SPIN[2] * w[2] * ca)
            tq[0] += q * hz - r * hy
            tq[1] += -p * hz
            tq[2] += p * hy

    def freeze_adaptation(self, frozen: bool) -> None:
        """Stop or resume adaptation (MIT rule or RLS) without touching the control law. Freeze
        it while the vehicle sits on the ground or idles: the plant is then not the flying
        vehicle, and adapting to it would detune the controller for take-off."""
        self.controller.freeze(frozen)

    def internals(self) -> dict[str, float]:
        """Controller internals plus targets and saturation counters."""
        d = self.controller.internals()
        d["alt_sp_m"] = float(self._alt_sp) if self._alt_sp is not None else math.nan
        d["psi_sp_rad"] = float(self._psi_sp)
        d["saturated_steps"] = float(self.saturated_steps)
        d["steps"] = float(self.steps)
        d["adaptation_frozen"] = 1.0 if self.controller.frozen else 0.0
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
