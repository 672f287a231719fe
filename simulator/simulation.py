"""The single-vehicle facade: holds state, environment, faults and sensors around the kernel.

Only this object keeps mutable state; the physics is simulator.kernel (pure). Simulated time
is counted in whole physics steps, so it never drifts. The caller (the runtime scheduler)
decides how often to call step(); the simulator knows no wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from simulator import kernel
from simulator import layout as L
from simulator.environment import Wind
from simulator.frames import quat_from_euler, rotation_matrix
from simulator.params import SimParams, pack
from simulator.sensors import SensorModel, SensorSample, sense_kernel
from simulator.trim import hover_trim
from trirotor_jit import cached_njit


@cached_njit(error_model="numpy")
def _step_kernel(x, u, p, dt, n, w0, w1, w2, alpha, wind, backup):  # pragma: no cover
    """Hold the commands and the wind in ``u``, advance ``x`` by ``n`` steps of ``dt`` [s];
    if the state became non-finite, restore it from ``backup`` and return False. One compiled
    call for what Simulation.step did in a dozen numpy operations (same arithmetic)."""
    u[L.U_WREF0] = w0
    u[L.U_WREF0 + 1] = w1
    u[L.U_WREF0 + 2] = w2
    u[L.U_ALPHA_CMD] = alpha
    u[L.U_WIND_N] = wind[0]
    u[L.U_WIND_E] = wind[1]
    u[L.U_WIND_D] = wind[2]
    backup[:] = x
    if kernel.advance(x, u, p, dt, n):
        return True
    x[:] = backup
    return False


# Truth in one compiled call: every array field is a slice of one fresh buffer (T_* offsets).
T_POS, T_VEL, T_VB, T_Q, T_EUL, T_OM, T_W, T_I, T_VM, T_THR, T_FSB, T_WIND, T_ROT, T_ERPM = (
    0, 3, 6, 9, 13, 16, 19, 22, 25, 28, 31, 34, 37, 40,
)  # fmt: skip
T_N = 43


@cached_njit(error_model="numpy")
def _truth_kernel(x, u, p, y, need_outputs, erpm_per_rad_s, t):  # pragma: no cover
    """The Truth arrays into ``t`` (T_*), refreshing the outputs ``y`` first if asked.
    Same values as slicing (and, for the eRPM, multiplying) the state and outputs."""
    if need_outputs:
        kernel.outputs(x, u, p, y)
    for i in range(3):
        t[T_POS + i] = x[L.X_PN + i]
        t[T_VEL + i] = x[L.X_VN + i]
        t[T_VB + i] = y[L.Y_VB0 + i]
        t[T_EUL + i] = y[L.Y_EUL0 + i]
        t[T_OM + i] = x[L.X_P + i]
        t[T_W + i] = x[L.X_W0 + i]
        t[T_I + i] = x[L.X_I0 + i]
        t[T_VM + i] = y[L.Y_VM0 + i]
        t[T_THR + i] = y[L.Y_T0 + i]
        t[T_FSB + i] = y[L.Y_FSB_X + i]
        t[T_WIND + i] = u[L.U_WIND_N + i]
        t[T_ROT + i] = x[L.X_TH0 + i]
        t[T_ERPM + i] = x[L.X_W0 + i] * erpm_per_rad_s
    for i in range(4):
        t[T_Q + i] = x[L.X_QW + i]


_new_object = object.__new__


class SimulationDiverged(RuntimeError):
    """The state became non-finite; the step was rolled back."""


@dataclass(frozen=True)
class Truth:
    """The true state at sim.time_s (what a perfect observer would know).

    Frames: body FRD, world NED from the ground origin. Units in the names; thrust_n includes
    motor effectiveness; battery_remaining is 0..1; on_ground is True while resting on the
    ground plane. Extra fields beyond the contract: time_s, motor_voltage_v (3) [V],
    specific_force_body_m_s2 (3) [m/s^2], wind_ned_m_s (3) [m/s], rotor_angle_rad (3)
    [rad, mechanical], motor_erpm (3) (electrical rpm = pole pairs x rpm, what ESC telemetry
    reports).
    """

    time_s: float
    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    velocity_body_m_s: np.ndarray
    quaternion_wxyz: np.ndarray
    euler_rad: np.ndarray
    omega_body_rad_s: np.ndarray
    rotor_speed_rad_s: np.ndarray
    motor_current_a: np.ndarray
    motor_voltage_v: np.ndarray
    alpha_rad: float
    thrust_n: np.ndarray
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining: float
    on_ground: bool
    specific_force_body_m_s2: np.ndarray
    wind_ned_m_s: np.ndarray
    rotor_angle_rad: np.ndarray
    motor_erpm: np.ndarray

    @property
    def altitude_m(self) -> float:
        """Height above the ground plane [m, up-positive]."""
        return -float(self.position_ned_m[2])


def _vec(name: str, v, n: int = 3) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, got {a.tolist()}")
    return a


def initial_state(
    p: SimParams,
    position_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
    velocity_body_m_s: Sequence[float] = (0.0, 0.0, 0.0),
    euler_rad: Sequence[float] = (0.0, 0.0, 0.0),
    omega_body_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
    on_ground: bool = True,
    motors_at_hover: bool = False,
) -> np.ndarray:
    """A kernel state vector (layout.X_*) for these initial conditions.

    on_ground=True places the vehicle at rest on the ground plane: it needs down = 0 (or
    omitted), zero velocities and roll/pitch 0. on_ground=False needs down < 0 (airborne).
    motors_at_hover=True starts rotors, currents and tail at the hover trim.
    """
    pos = _vec("position_ned_m", position_ned_m)
    vel_b = _vec("velocity_body_m_s", velocity_body_m_s)
    eul = _vec("euler_rad", euler_rad)
    om = _vec("omega_body_rad_s", omega_body_rad_s)
    if abs(eul[1]) >= 0.5 * math.pi - 1e-6:
        raise ValueError(f"euler_rad: pitch must be inside (-90, 90) deg, got {eul[1]:g} rad")
    if on_ground:
        if pos[2] != 0.0:
            raise ValueError(f"on_ground=True needs position_ned_m[2] = 0, got {pos[2]:g}")
        if np.any(vel_b != 0.0) or np.any(om != 0.0) or eul[0] != 0.0 or eul[1] != 0.0:
            raise ValueError(
                "on_ground=True needs zero velocity and rates and level attitude (yaw is free)"
            )
    elif pos[2] >= 0.0:
        raise ValueError(
            f"an airborne start (on_ground=False) needs position_ned_m[2] < 0, got {pos[2]:g}"
        )
    x = np.zeros(L.NX)
    x[L.X_PN : L.X_PD + 1] = pos
    q = quat_from_euler(*eul)
    x[L.X_QW : L.X_QZ + 1] = q
    x[L.X_VN : L.X_VD + 1] = rotation_matrix(q) @ vel_b
    x[L.X_P : L.X_R + 1] = om
    x[L.X_GROUND] = 1.0 if on_ground else 0.0
    x[L.X_BQ] = (1.0 - p.battery.initial_soc) * p.battery.capacity_ah * 3600.0
    x[L.X_BI] = p.battery.avionics_current_a
    if motors_at_hover:
        t = hover_trim(p)
        x[L.X_W0 : L.X_W0 + 3] = t.w_rad_s
        x[L.X_I0 : L.X_I0 + 3] = t.motor_current_a
        x[L.X_ALPHA] = t.alpha_rad
        # battery current consistent with that load (fixed point of V = OCV - R0 I)
        pk = pack(p)
        power = float(np.sum(t.motor_voltage_v * t.motor_current_a))
        for _ in range(4):
            x[L.X_BI] = p.battery.avionics_current_a + power / kernel.terminal_voltage(x, pk)
    return x


class Simulation:
    """One tri-rotor in its environment.

    Args:
        params: the vehicle (load_params(...)).
        seed: one integer (or a numpy SeedSequence, e.g. spawned from a run's master seed)
            seeds everything random (turbulence, sensor noise) through .spawn(2).
        noise: sensors with noise and bias (True) or exact (False).
    """

    def __init__(
        self, params: SimParams, seed: int | np.random.SeedSequence = 0, noise: bool = True
    ) -> None:
        if not isinstance(params, SimParams):
            raise TypeError(f"params: expected SimParams, got {type(params).__name__}")
        if not isinstance(seed, np.random.SeedSequence) and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed: expected a non-negative integer or SeedSequence, got {seed!r}")
        self.params = params
        self._p = pack(params)
        self._dt = params.physics_dt_s
        self._seed = seed
        self._noise = bool(noise)
        self._x = np.zeros(L.NX)
        self._u = np.zeros(L.NU)
        self._y = np.zeros(L.NY)
        self._y_valid = False
        self._x_backup = np.zeros(L.NX)
        self._step_dt = math.nan  # the last dt_s given to step() and its number of substeps
        self._step_n = 0
        self._erpm_per_rad_s = params.motor.pole_pairs * 60.0 / (2 * math.pi)
        self._sensor_model = SensorModel(params.sensors, params.environment.ground_altitude_amsl_m)
        self.reset()
        self._load_kernels()

    def _load_kernels(self) -> None:
        """Call every per-step kernel once on scratch copies (the state is untouched). Loading
        a compiled kernel from numba's cache takes ~10 ms at its first call: here, not in
        the first tick of a paced run (late by that much) or inside a timed loop."""
        x = self._x.copy()
        u = self._u.copy()
        _step_kernel(x, u, self._p, self._dt, 1, 0.0, 0.0, 0.0, 0.0, np.zeros(3), x.copy())
        kernel.outputs(x, u, self._p, np.zeros(L.NY))
        _truth_kernel(x, u, self._p, np.zeros(L.NY), True, 1.0, np.empty(T_N))
        sense_kernel(
            x, u, self._p, np.zeros(L.NY), True, *self._sensor_model.kernel_args(), np.zeros(16)
        )

    # ------------------------------------------------------------------------------ state
    def reset(
        self,
        position_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
        velocity_body_m_s: Sequence[float] = (0.0, 0.0, 0.0),
        euler_rad: Sequence[float] = (0.0, 0.0, 0.0),
        omega_body_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
        on_ground: bool = True,
        motors_at_hover: bool = False,
    ) -> None:
        """Start again at t = 0 from these conditions (see initial_state); faults, wind and
        disturbances are cleared and the random streams restart from the seed."""
        x = initial_state(
            self.params,
            position_ned_m,
            velocity_body_m_s,
            euler_rad,
            omega_body_rad_s,
            on_ground,
            motors_at_hover,
        )
        # the same children every reset: a SeedSequence's spawn() would advance it
        ss = self._seed
        if isinstance(ss, np.random.SeedSequence):
            ss = np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key)
        else:
            ss = np.random.SeedSequence(ss)
        turb_ss, sens_ss = ss.spawn(2)
        self._sensor_rng = np.random.default_rng(sens_ss)
        self._wind = Wind(np.random.default_rng(turb_ss), self.params.environment.turbulence_tau_s)
        self._x[:] = x
        self._u[:] = 0.0
        self._u[L.U_EFF0 : L.U_EFF0 + 3] = 1.0
        if motors_at_hover:
            t = hover_trim(self.params)
            self._u[L.U_WREF0 : L.U_WREF0 + 3] = t.w_rad_s
            self._u[L.U_ALPHA_CMD] = t.alpha_rad
        self._steps = 0
        self._y_valid = False

    @property
    def time_s(self) -> float:
        """Simulated time since reset [s]."""
        return self._steps * self._dt

    @property
    def physics_dt_s(self) -> float:
        return self._dt

    def state_vector(self) -> np.ndarray:
        """A copy of the kernel state (layout.X_*), for analysis and tests."""
        return self._x.copy()

    def input_vector(self) -> np.ndarray:
        """A copy of the inputs held over the last step (layout.U_*)."""
        return self._u.copy()

    # ------------------------------------------------------------------------------ step
    def step(
        self, w_ref_rad_s: Sequence[float] | np.ndarray, alpha_cmd_rad: float, dt_s: float
    ) -> None:
        """Advance by dt_s [s] with rotor speed commands w_ref_rad_s (3) [rad/s] to the ESCs
        and tail tilt command alpha_cmd_rad [rad], both held over dt_s.

        dt_s must be a whole number of physics steps (physics_dt_s). Commands above
        max_rotor_speed_rad_s or the servo limit saturate there, as the hardware does;
        negative, NaN or infinite commands are refused with ValueError.
        """
        # The runtime calls this every control tick: scalar checks and one compiled call,
        # because numpy's isfinite/all and slicing cost more than the 10 ms of physics itself.
        if dt_s == self._step_dt:
            n = self._step_n
        else:
            n = self._substeps(dt_s)
            self._step_dt = dt_s
            self._step_n = n
        try:
            w0, w1, w2 = w_ref_rad_s
            w0 = float(w0)
            w1 = float(w1)
            w2 = float(w2)
        except (TypeError, ValueError):
            shape = np.shape(w_ref_rad_s)
            raise ValueError(f"w_ref_rad_s: expected 3 values, got shape {shape}") from None
        if not (math.isfinite(w0 + w1 + w2) and min(w0, w1, w2) >= 0.0):
            raise ValueError(f"w_ref_rad_s: must be finite and >= 0, got {[w0, w1, w2]}")
        a = float(alpha_cmd_rad)
        if not math.isfinite(a):
            raise ValueError(f"alpha_cmd_rad: must be finite, got {alpha_cmd_rad!r}")
        wind = self._wind
        if wind.turbulence_std_m_s == 0.0 and not wind._gusts:
            # steady air: Wind.step would return a copy of the mean and draw nothing
            w = wind.mean_ned_m_s
        else:
            w = wind.step(self.time_s, n * self._dt)
        if not _step_kernel(
            self._x, self._u, self._p, self._dt, n, w0, w1, w2, a, w, self._x_backup
        ):
            raise SimulationDiverged(
                f"state became non-finite during step at t = {self.time_s:.4f} s; rolled back"
            )
        self._steps += n
        self._y_valid = False

    def _substeps(self, dt_s: float) -> int:
        d = float(dt_s)
        if not math.isfinite(d) or d <= 0.0:
            raise ValueError(f"dt_s: must be finite and > 0, got {dt_s!r}")
        n = round(d / self._dt)
        if n < 1 or abs(n * self._dt - d) > 1e-9 * max(1.0, d):
            raise ValueError(
                f"dt_s: must be a whole multiple of physics_dt_s = {self._dt:g} s, got {d:g}"
            )
        return n

    # ------------------------------------------------------------------------------ readout
    def truth(self) -> Truth:
        """The true state now (arrays of its own per call; safe to keep)."""
        x = self._x
        y = self._y
        need = not self._y_valid
        self._y_valid = True
        t = np.empty(T_N)
        _truth_kernel(x, self._u, self._p, y, need, self._erpm_per_rad_s, t)
        # one compiled call and the instance dict filled at once: a frozen dataclass sets
        # each of these 20 fields through object.__setattr__ (8.9 us per call before). Kept
        # (issue 9, measured): research/paper.py's loop reads the truth every sample, and the
        # plain constructor cost 28.6 us per call against 19.1 here, next to 31.2 us for a
        # 10 ms sim.step (medians of 5, load average 11 on 2 cores)
        tr = _new_object(Truth)
        tr.__dict__.update(
            {
                "time_s": self._steps * self._dt,
                "position_ned_m": t[T_POS : T_POS + 3],
                "velocity_ned_m_s": t[T_VEL : T_VEL + 3],
                "velocity_body_m_s": t[T_VB : T_VB + 3],
                "quaternion_wxyz": t[T_Q : T_Q + 4],
                "euler_rad": t[T_EUL : T_EUL + 3],
                "omega_body_rad_s": t[T_OM : T_OM + 3],
                "rotor_speed_rad_s": t[T_W : T_W + 3],
                "motor_current_a": t[T_I : T_I + 3],
                "motor_voltage_v": t[T_VM : T_VM + 3],
                "alpha_rad": float(x[L.X_ALPHA]),
                "thrust_n": t[T_THR : T_THR + 3],
                "battery_voltage_v": float(y[L.Y_VBATT]),
                "battery_current_a": float(y[L.Y_IBATT]),
                "battery_remaining": float(y[L.Y_SOC]),
                "on_ground": bool(x[L.X_GROUND] > 0.5),
                "specific_force_body_m_s2": t[T_FSB : T_FSB + 3],
                "wind_ned_m_s": t[T_WIND : T_WIND + 3],
                "rotor_angle_rad": t[T_ROT : T_ROT + 3],
                "motor_erpm": t[T_ERPM : T_ERPM + 3],
            }
        )
        return tr

    def rotor_speeds_rad_s(self) -> tuple[float, float, float]:
        """The rotor speeds now [rad/s]: what the ESCs report (their telemetry is exact here)."""
        x = self._x
        i = L.X_W0
        return (float(x[i]), float(x[i + 1]), float(x[i + 2]))

    def battery(self) -> tuple[float, float, float]:
        """The battery monitor's reading now: terminal voltage [V], current [A] and the
        remaining charge (0..1)."""
        if not self._y_valid:
            self.truth()  # computes the kernel outputs the readings come from
        y = self._y
        return (float(y[L.Y_VBATT]), float(y[L.Y_IBATT]), float(y[L.Y_SOC]))

    def sensors(self) -> SensorSample:
        """One reading of every sensor now (noise drawn from the seeded sensor stream)."""
        need = not self._y_valid
        self._y_valid = True
        return self._sensor_model.sample_state(
            self._sensor_rng, self._noise, self._x, self._u, self._p, self._y, need
        )

    # ------------------------------------------------------------------------------ faults
    def set_motor_efficiency(self, i: int, eff: float) -> None:
        """Rotor i (0..2) produces eff (0..1) of its nominal thrust and drag torque
        (a damaged propeller); eff = 0 is a lost motor (ESC off, phases open, it coasts)."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i <= 2:
            raise ValueError(f"motor index must be 0, 1 or 2, got {i!r}")
        e = float(eff)
        if not math.isfinite(e) or not 0.0 <= e <= 1.0:
            raise ValueError(f"efficiency must be in [0, 1], got {eff!r}")
        self._u[L.U_EFF0 + int(i)] = e
        self._y_valid = False

    def motor_efficiency(self) -> np.ndarray:
        """Current effectiveness of rotors 1..3 (0..1)."""
        return self._u[L.U_EFF0 : L.U_EFF0 + 3].copy()

    def set_servo_stuck(self, angle_rad: float | None) -> None:
        """Freeze the tail servo at angle_rad [rad] (within the servo limit); None frees it."""
        if angle_rad is None:
            self._u[L.U_SERVO_STUCK] = 0.0
            return
        a = float(angle_rad)
        if not math.isfinite(a) or abs(a) > self.params.servo_limit_rad:
            raise ValueError(
                f"stuck angle must be finite and within +-{self.params.servo_limit_rad:.3f} rad,"
                f" got {angle_rad!r}"
            )
        self._u[L.U_SERVO_STUCK] = 1.0
        self._u[L.U_SERVO_STUCK_RAD] = a
        self._x[L.X_ALPHA] = a
        self._y_valid = False

    def set_wind(self, mean_ned_m_s: Sequence[float], turbulence_std_m_s: float = 0.0) -> None:
        """Steady wind [m/s, NED, the direction the air moves] plus turbulence (1-sigma)."""
        self._wind.set(mean_ned_m_s, turbulence_std_m_s)

    def gust(self, vector_ned_m_s: Sequence[float], duration_s: float) -> None:
        """A 1-cosine gust starting now, peak vector_ned_m_s [m/s] at half of duration_s."""
        self._wind.gust(self.time_s, vector_ned_m_s, duration_s)

    def set_disturbance_torque(self, body_nm: Sequence[float]) -> None:
        """A constant external torque, body FRD [N m], until changed."""
        self._u[L.U_TAU_X : L.U_TAU_Z + 1] = _vec("body_nm", body_nm)

    def set_noise(self, enabled: bool) -> None:
        """Sensors with (True) or without (False) noise and bias."""
        self._noise = bool(enabled)
