"""N vehicles stepped at once as arrays (Monte-Carlo sweeps).

The state lives in structure-of-arrays blocks of :data:`simulator.vkernel.W` vehicles, and the
step is the vectorised kernel (:mod:`simulator.vkernel`): the same operations as the
single-vehicle kernel (simulator.kernel.substep), several vehicles per SIMD instruction, so a
batch gives bit-identical results to N separate Simulation runs with the same inputs (tested).
Vehicles may carry different parameters (pass a sequence of SimParams), which is what
robustness sweeps need. Steady wind and disturbance torques are per vehicle; the batch has no
sensors and no turbulence (sweeps that need them use Simulation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from simulator import kernel
from simulator import layout as L
from simulator import vkernel as VK
from simulator.frames import euler_from_quat
from simulator.params import SimParams, pack
from simulator.simulation import SimulationDiverged, initial_state
from simulator.trim import hover_trim
from trirotor_jit import cached_njit


@cached_njit
def _euler_rows(blocks, row, w, n, out):  # pragma: no cover - compiled
    """ZYX Euler angles of vehicles 0..n-1 into ``out`` (n, 3) [rad], from the quaternion
    rows ``row``..``row + 3`` of the blocks (``w`` lanes each): frames.euler_from_quat's
    operations in its order, and the same libm atan2 / asin (so the same bits; tested)."""
    for i in range(n):
        b = i // w
        lane = i - b * w
        qw = blocks[b, row * w + lane]
        qx = blocks[b, (row + 1) * w + lane]
        qy = blocks[b, (row + 2) * w + lane]
        qz = blocks[b, (row + 3) * w + lane]
        out[i, 0] = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        s = 2.0 * (qw * qy - qz * qx)
        s = s if s < 1.0 else 1.0  # max(-1.0, min(1.0, s)), NaN included
        s = s if s > -1.0 else -1.0
        out[i, 1] = math.asin(s)
        out[i, 2] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class BatchSimulation:
    """n tri-rotors. params: one SimParams for all, or a sequence of n (same physics_dt_s).

    seed: an integer kept for reproducible sweeps built on top (spawn per-vehicle generators
    from ``self.seed_sequence``); the batch physics itself is deterministic.
    """

    def __init__(self, params: SimParams | Sequence[SimParams], n: int, seed: int = 0) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n: expected a positive integer, got {n!r}")
        plist = [params] * n if isinstance(params, SimParams) else list(params)
        if len(plist) != n:
            raise ValueError(f"params: expected 1 or {n} SimParams, got {len(plist)}")
        for k, p in enumerate(plist):
            if not isinstance(p, SimParams):
                raise TypeError(f"params[{k}]: expected SimParams, got {type(p).__name__}")
        dts = {p.physics_dt_s for p in plist}
        if len(dts) != 1:
            raise ValueError(f"params: all vehicles need the same physics_dt_s, got {sorted(dts)}")
        self.n = int(n)
        self.params = plist
        self.seed_sequence = np.random.SeedSequence(seed)
        self._dt = plist[0].physics_dt_s
        self._p = np.ascontiguousarray(np.stack([pack(p) for p in plist]))
        self._blocks = VK.new_blocks(self.n)
        self._put(VK.R_P, self._p)
        VK.prepare(self._blocks, self._dt)
        self._steps = 0
        self.reset()

    # --- block storage: rows of W lanes; lanes past n copy vehicle n - 1 (finite, like it)
    def _get(self, row: int, k: int = 1) -> np.ndarray:
        """Rows row..row+k-1 of every vehicle as an (n, k) array (a copy)."""
        nb, w = self._blocks.shape[0], VK.W
        a = self._blocks[:, row * w : (row + k) * w].reshape(nb, k, w)
        return a.transpose(0, 2, 1).reshape(nb * w, k)[: self.n].copy()

    def _put(self, row: int, values: np.ndarray) -> None:
        """Write an (n, k) array into rows row..row+k-1 (padding lanes get the last vehicle)."""
        nb, w = self._blocks.shape[0], VK.W
        v = np.asarray(values, dtype=float).reshape(self.n, -1)
        k = v.shape[1]
        full = np.concatenate([v, np.repeat(v[-1:], nb * w - self.n, axis=0)])
        self._blocks[:, row * w : (row + k) * w] = (
            full.reshape(nb, w, k).transpose(0, 2, 1).reshape(nb, k * w)
        )

    @property
    def _x(self) -> np.ndarray:
        return self._get(VK.R_X, L.NX)

    @property
    def _u(self) -> np.ndarray:
        return self._get(VK.R_U, L.NU)

    def reset(
        self,
        position_ned_m=(0.0, 0.0, 0.0),
        velocity_body_m_s=(0.0, 0.0, 0.0),
        euler_rad=(0.0, 0.0, 0.0),
        omega_body_rad_s=(0.0, 0.0, 0.0),
        on_ground: bool = True,
        motors_at_hover: bool = False,
    ) -> None:
        """Every vehicle from the same conditions, or per vehicle: each argument may be one
        3-vector or an (n, 3) array (see simulator.simulation.initial_state)."""

        def rows(name, v):
            a = np.asarray(v, dtype=float)
            if a.shape == (3,):
                return np.broadcast_to(a, (self.n, 3))
            if a.shape != (self.n, 3):
                raise ValueError(f"{name}: expected shape (3,) or ({self.n}, 3), got {a.shape}")
            return a

        pos = rows("position_ned_m", position_ned_m)
        vel = rows("velocity_body_m_s", velocity_body_m_s)
        eul = rows("euler_rad", euler_rad)
        om = rows("omega_body_rad_s", omega_body_rad_s)
        x = np.zeros((self.n, L.NX))
        for k, p in enumerate(self.params):
            x[k] = initial_state(p, pos[k], vel[k], eul[k], om[k], on_ground, motors_at_hover)
        u = np.zeros((self.n, L.NU))
        u[:, L.U_EFF0 : L.U_EFF0 + 3] = 1.0
        if motors_at_hover:
            for k, p in enumerate(self.params):
                t = hover_trim(p)
                u[k, L.U_WREF0 : L.U_WREF0 + 3] = t.w_rad_s
                u[k, L.U_ALPHA_CMD] = t.alpha_rad
        self._put(VK.R_X, x)
        self._put(VK.R_U, u)
        self._steps = 0

    @property
    def time_s(self) -> float:
        return self._steps * self._dt

    def step(self, w_ref_rad_s, alpha_cmd_rad, dt_s: float) -> None:
        """Advance all vehicles by dt_s [s]: w_ref_rad_s (n, 3) [rad/s], alpha_cmd_rad (n,)."""
        self._advance(self._inputs(w_ref_rad_s, alpha_cmd_rad, dt_s))

    def step_recorded(
        self, w_ref_rad_s, alpha_cmd_rad, dt_s: float, count: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``count`` calls of :meth:`step` with the same commands, recording after each one:
        the times (count,) [s], Euler angles (count, n, 3) [rad] and ground contact (count, n),
        as :attr:`time_s`, :attr:`euler_rad` and :attr:`on_ground` read them, bit for bit (a
        sweep's dense record without a Python round trip per interval). A step whose state
        becomes non-finite is rolled back and raises SimulationDiverged, the ones before it
        kept, as with the calls one by one."""
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError(f"count: expected a positive integer, got {count!r}")
        times = np.empty(count)
        euler = np.empty((count, self.n, 3))
        ground = np.empty((count, self.n), dtype=bool)
        nsub = self._inputs(w_ref_rad_s, alpha_cmd_rad, dt_s)
        gcol = slice((VK.R_X + L.X_GROUND) * VK.W, (VK.R_X + L.X_GROUND + 1) * VK.W)
        for j in range(count):
            self._advance(nsub)
            times[j] = self.time_s
            if VK.EXACT:
                _euler_rows(self._blocks, VK.R_X + L.X_QW, VK.W, self.n, euler[j])
            else:
                euler[j] = self.euler_rad
            ground[j] = self._blocks[:, gcol].reshape(-1)[: self.n] > 0.5
        return times, euler, ground

    def _inputs(self, w_ref_rad_s, alpha_cmd_rad, dt_s) -> int:
        """Check a step's arguments and write the commands; returns the physics substeps."""
        d = float(dt_s)
        if not math.isfinite(d) or d <= 0.0:
            raise ValueError(f"dt_s: must be finite and > 0, got {dt_s!r}")
        nsub = round(d / self._dt)
        if nsub < 1 or abs(nsub * self._dt - d) > 1e-9 * max(1.0, d):
            raise ValueError(f"dt_s: must be a whole multiple of {self._dt:g} s, got {d:g}")
        w = np.asarray(w_ref_rad_s, dtype=float)
        a = np.asarray(alpha_cmd_rad, dtype=float)
        if w.shape != (self.n, 3):
            raise ValueError(f"w_ref_rad_s: expected shape ({self.n}, 3), got {w.shape}")
        if a.shape != (self.n,):
            raise ValueError(f"alpha_cmd_rad: expected shape ({self.n},), got {a.shape}")
        if not (np.all(np.isfinite(w)) and np.all(w >= 0.0)):
            raise ValueError("w_ref_rad_s: must be finite and >= 0")
        if not np.all(np.isfinite(a)):
            raise ValueError("alpha_cmd_rad: must be finite")
        self._put(VK.R_U + L.U_WREF0, w)
        self._put(VK.R_U + L.U_ALPHA_CMD, a)
        return nsub

    def _advance(self, nsub: int) -> None:
        """nsub physics steps (the inputs are read, never written), rolled back if a state
        became non-finite."""
        xrows = slice(VK.R_X * VK.W, (VK.R_X + L.NX) * VK.W)
        before = self._blocks[:, xrows].copy()
        if VK.EXACT:
            ok = VK.advance_blocks(self._blocks, self._dt, nsub)
        else:  # SVML would change vectorised sin/cos in the last bits: scalar kernel instead
            x = self._x
            kernel.advance_batch(x, self._u, self._p, self._dt, nsub)
            self._put(VK.R_X, x)
            ok = bool(np.all(np.isfinite(x)))
        if not ok:
            self._blocks[:, xrows] = before
            raise SimulationDiverged(
                "a vehicle's state became non-finite; the step was rolled back"
            )
        self._steps += nsub

    # --- per-vehicle environment and faults
    def set_wind(self, mean_ned_m_s) -> None:
        """Steady wind [m/s, NED]: one 3-vector or (n, 3)."""
        a = np.asarray(mean_ned_m_s, dtype=float)
        if a.shape not in ((3,), (self.n, 3)) or not np.all(np.isfinite(a)):
            raise ValueError(f"mean_ned_m_s: expected finite (3,) or ({self.n}, 3)")
        self._put(VK.R_U + L.U_WIND_N, np.broadcast_to(a, (self.n, 3)))

    def set_disturbance_torque(self, body_nm) -> None:
        """External torque, body FRD [N m]: one 3-vector or (n, 3)."""
        a = np.asarray(body_nm, dtype=float)
        if a.shape not in ((3,), (self.n, 3)) or not np.all(np.isfinite(a)):
            raise ValueError(f"body_nm: expected finite (3,) or ({self.n}, 3)")
        self._put(VK.R_U + L.U_TAU_X, np.broadcast_to(a, (self.n, 3)))

    def set_motor_efficiency(self, eff) -> None:
        """Rotor effectiveness 0..1: (3,) for all vehicles or (n, 3)."""
        a = np.asarray(eff, dtype=float)
        if a.shape not in ((3,), (self.n, 3)) or not np.all((a >= 0.0) & (a <= 1.0)):
            raise ValueError(f"eff: expected values in [0, 1], shape (3,) or ({self.n}, 3)")
        self._put(VK.R_U + L.U_EFF0, np.broadcast_to(a, (self.n, 3)))

    def set_servo_stuck(self, angle_rad) -> None:
        """Tail servo stuck per vehicle: (n,) angles [rad], NaN = free; or one value / None
        for all vehicles."""
        if angle_rad is None:
            self._put(VK.R_U + L.U_SERVO_STUCK, np.zeros(self.n))
            return
        a = np.broadcast_to(np.asarray(angle_rad, dtype=float), (self.n,))
        lims = self._p[:, L.P_SERVO_LIM]
        stuck = ~np.isnan(a)
        if np.any(np.isinf(a)) or np.any(np.abs(a[stuck]) > lims[stuck]):
            raise ValueError("angle_rad: stuck angles must be within each vehicle's servo limit")
        u = self._u
        x = self._x
        u[:, L.U_SERVO_STUCK] = stuck.astype(float)
        u[stuck, L.U_SERVO_STUCK_RAD] = a[stuck]
        x[stuck, L.X_ALPHA] = a[stuck]
        self._put(VK.R_U, u)
        self._put(VK.R_X, x)

    # --- readout (arrays over vehicles)
    def state_matrix(self) -> np.ndarray:
        """A copy of the (n, NX) kernel states (layout.X_*)."""
        return self._x

    @property
    def position_ned_m(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_PN, 3)

    @property
    def velocity_ned_m_s(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_VN, 3)

    @property
    def omega_body_rad_s(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_P, 3)

    @property
    def rotor_speed_rad_s(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_W0, 3)

    @property
    def alpha_rad(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_ALPHA)[:, 0]

    @property
    def on_ground(self) -> np.ndarray:
        return self._get(VK.R_X + L.X_GROUND)[:, 0] > 0.5

    @property
    def euler_rad(self) -> np.ndarray:
        """ZYX Euler angles (n, 3) [rad]: frames.euler_from_quat of every vehicle, in one
        compiled call (the Python loop of it is kept where SVML could vectorise libm calls
        differently, as the physics does: vkernel.EXACT)."""
        if not VK.EXACT:
            return np.array([euler_from_quat(q) for q in self._get(VK.R_X + L.X_QW, 4)])
        out = np.empty((self.n, 3))
        _euler_rows(self._blocks, VK.R_X + L.X_QW, VK.W, self.n, out)
        return out
