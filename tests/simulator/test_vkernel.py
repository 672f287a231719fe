"""The vectorised batch kernel (simulator.vkernel) against the single-vehicle kernel, bit for bit,
on every path: the vector path, the lanes it hands back to the scalar kernel (RK4 integrator, a
tail moving more than 0.05 rad in a substep, ground contact), faults, padding lanes."""

from __future__ import annotations

import numpy as np
import pytest

from simulator import Simulation, hover_trim, load_params
from simulator import layout as L
from simulator import vkernel as VK
from simulator.batch import BatchSimulation
from simulator.kernel import advance
from simulator.params import pack

pytestmark = pytest.mark.skipif(
    not VK.EXACT,
    reason="SVML vectorises sin/cos differently; BatchSimulation uses the scalar kernel",
)


def _single(batch: BatchSimulation, k: int, x0: np.ndarray, u_hist, dt: float, nsub: int):
    """Vehicle k flown alone by simulator.kernel.advance with the batch's inputs."""
    x = x0.copy()
    p = pack(batch.params[k])
    for u in u_hist:
        advance(x, u[k].copy(), p, dt, nsub)
    return x


def _fly(batch: BatchSimulation, steps: int, dt_call: float, command, seed: int = 0):
    """Step the batch with command(step, rng) -> (w (n, 3), alpha (n,)); returns the inputs used
    (per step, the batch's whole input matrix) and the start states."""
    rng = np.random.default_rng(seed)
    x0 = batch.state_matrix()
    hist = []
    for s in range(steps):
        w, a = command(s, rng)
        batch.step(w, a, dt_call)
        hist.append(batch._u.copy())
    return x0, hist


def test_many_blocks_with_padding_equal_single_runs():
    """N = 2 W + 5 vehicles (three blocks, the last one mostly padding), all different."""
    base = load_params("realistic")
    n = 2 * VK.W + 5
    rng = np.random.default_rng(3)
    plist = [
        base.replace(
            mass_kg=base.mass_kg * rng.uniform(0.8, 1.2),
            gyroscopic=bool(k % 2),
            inertia_kg_m2=tuple(np.array(base.inertia_kg_m2) * rng.uniform(0.97, 1.03)),
        )
        for k in range(n)
    ]
    b = BatchSimulation(plist, n)
    b.reset(
        position_ned_m=(0.0, 0.0, -30.0),
        euler_rad=rng.uniform(-0.2, 0.2, (n, 3)),
        on_ground=False,
        motors_at_hover=True,
    )
    b.set_wind(rng.normal(0, 2, (n, 3)))
    b.set_disturbance_torque(rng.normal(0, 0.01, (n, 3)))
    eff = np.ones((n, 3))
    eff[5, 2] = 0.0  # a lost motor: phases open, it coasts
    eff[7, 0] = 0.6
    b.set_motor_efficiency(eff)
    stuck = np.full(n, np.nan)
    stuck[9] = 0.1
    b.set_servo_stuck(stuck)
    trim = np.array([hover_trim(p).w_rad_s for p in plist])
    alpha = np.array([hover_trim(p).alpha_rad for p in plist])

    def cmd(s, r):
        return trim * (1 + 0.05 * r.standard_normal((n, 3))), alpha + 0.02 * r.standard_normal(n)

    x0, hist = _fly(b, 40, 0.005, cmd)
    xs = b.state_matrix()
    for k in range(n):
        np.testing.assert_array_equal(xs[k], _single(b, k, x0[k], hist, 1e-3, 5), err_msg=f"{k}")


def test_fast_tail_lanes_are_redone_exactly():
    """A 2 ms servo slammed between its limits moves > 0.05 rad in a stage, where the kernel
    takes exact trig: those lanes go through the scalar kernel, the others stay vectorised."""
    base = load_params("realistic")
    plist = [base.replace(servo_tau_s=0.002) if k % 3 == 0 else base for k in range(VK.W)]
    n = len(plist)
    b = BatchSimulation(plist, n)
    b.reset(position_ned_m=(0.0, 0.0, -30.0), on_ground=False, motors_at_hover=True)
    trim = np.array([hover_trim(p).w_rad_s for p in plist])
    lim = base.servo_limit_rad

    def cmd(s, r):
        return trim, np.full(n, lim if s % 2 else -lim)

    x0, hist = _fly(b, 30, 0.01, cmd)
    xs = b.state_matrix()
    for k in range(n):
        np.testing.assert_array_equal(xs[k], _single(b, k, x0[k], hist, 1e-3, 10), err_msg=f"{k}")


def test_rk4_lanes_and_ground_contact_equal_single_runs():
    """RK4 reference lanes beside fast ones (same 1e-4 s step); vehicles that take off from
    the ground and land again (ground contact every substep on the way)."""
    fast = load_params("realistic", overrides={"physics_dt_s": 1e-4})
    rk4 = load_params("realistic", overrides={"physics_dt_s": 1e-4, "integrator": "rk4"})
    plist = [rk4 if k % 4 == 0 else fast for k in range(12)]
    n = len(plist)
    b = BatchSimulation(plist, n)
    b.reset(on_ground=True)
    trim = np.array([hover_trim(p).w_rad_s for p in plist])

    def cmd(s, r):
        up = 1.15 if s < 15 else 0.2  # climb, then cut the motors and fall back
        return trim * up * (1 + 0.01 * r.standard_normal((n, 3))), np.zeros(n)

    x0, hist = _fly(b, 60, 0.01, cmd)
    assert b.on_ground.all()  # back on the ground: the contact path ran
    xs = b.state_matrix()
    for k in range(n):
        np.testing.assert_array_equal(xs[k], _single(b, k, x0[k], hist, 1e-4, 100), err_msg=f"{k}")


def test_batch_equals_simulation_objects():
    """Against the user-facing single-vehicle Simulation, not only the kernel."""
    p = load_params("paper")
    n = VK.W + 1
    rng = np.random.default_rng(1)
    eul = rng.uniform(-0.1, 0.1, (n, 3))
    b = BatchSimulation(p, n)
    b.reset(position_ned_m=(0.0, 0.0, -10.0), euler_rad=eul, on_ground=False, motors_at_hover=True)
    sims = []
    for k in range(n):
        s = Simulation(p, noise=False)
        s.reset((0.0, 0.0, -10.0), euler_rad=eul[k], on_ground=False, motors_at_hover=True)
        sims.append(s)
    t = hover_trim(p)
    for step in range(50):
        w = np.tile(t.w_rad_s, (n, 1)) * (1 + 0.02 * np.sin(0.3 * step + np.arange(n)))[:, None]
        a = np.full(n, t.alpha_rad)
        b.step(w, a, 0.01)
        for k, s in enumerate(sims):
            s.step(w[k], a[k], 0.01)
    xs = b.state_matrix()
    for k, s in enumerate(sims):
        np.testing.assert_array_equal(xs[k], s.state_vector())


def test_divergence_rolls_back_every_vehicle():
    p = load_params("realistic")
    b = BatchSimulation(p, 3)
    b.reset(position_ned_m=(0.0, 0.0, -10.0), on_ground=False, motors_at_hover=True)
    before = b.state_matrix()
    b.set_disturbance_torque([[0.0, 0.0, 0.0], [1e305, 0.0, 0.0], [0.0, 0.0, 0.0]])
    from simulator.simulation import SimulationDiverged

    with pytest.raises(SimulationDiverged):
        b.step(np.tile(hover_trim(p).w_rad_s, (3, 1)), np.zeros(3), 0.5)
    np.testing.assert_array_equal(b.state_matrix(), before)
    assert b.state_matrix().shape == (3, L.NX)
