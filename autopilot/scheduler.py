"""The one clock: simulated time in whole base ticks, paced to the wall clock or not at all.

Simulated time is ``t = k * base_dt_s`` with an integer ``k`` (the physics step), so it never
accumulates rounding. Tasks run every N ticks (control, services, slow vehicle logic); dynamic
tasks (telemetry) say when they are next due. The loop jumps straight to the next tick at which
something is due, so an idle stretch costs nothing.

Pacing:
- real time / ``speedup X``: tick ``k`` is due at ``wall0 + k * base_dt / X`` (absolute
  deadlines, so lateness never accumulates). While waiting the loop sleeps in ``select()`` on
  the links' file descriptors and handles input the moment it arrives. If the process falls
  behind by more than ``REANCHOR_S`` (suspended, overloaded) the schedule is re-anchored
  instead of bursting to catch up, and the overrun is counted.
- ``max``: no waiting; links are polled about every ``MAX_POLL_WALL_S`` of wall time.

Determinism: tasks run in registration order at exact tick numbers; input is applied between
ticks. The same seed and the same input at the same simulated times give the same trajectory at
any speed.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

REANCHOR_S = 0.25
MAX_POLL_WALL_S = 1e-3
LATENESS_SAMPLES = 1 << 16


@dataclass
class Task:
    name: str
    period_ticks: int
    fn: Callable[[float], None]
    next_k: int = 0
    measure: bool = False  # record this task's lateness (the control task)


@dataclass
class DynamicTask:
    name: str
    next_due_s: Callable[[], float]
    fn: Callable[[float], None]


@dataclass
class SchedulerStats:
    iterations: int = 0
    overruns: int = 0  # re-anchors after falling behind by more than REANCHOR_S
    polls: int = 0
    busy_s: float = 0.0  # wall time spent running tasks and handling input
    wall_s: float = 0.0
    lateness_s: np.ndarray = field(default_factory=lambda: np.zeros(LATENESS_SAMPLES))
    n_lateness: int = 0

    def record_lateness(self, x: float) -> None:
        self.lateness_s[self.n_lateness % LATENESS_SAMPLES] = x
        self.n_lateness += 1

    def lateness(self) -> np.ndarray:
        """The recorded lateness samples (seconds), oldest first (up to the last 65536)."""
        n = self.n_lateness
        if n <= LATENESS_SAMPLES:
            return self.lateness_s[:n].copy()
        i = n % LATENESS_SAMPLES
        return np.concatenate([self.lateness_s[i:], self.lateness_s[:i]])


class Scheduler:
    """Runs tasks on simulated time; paces to the wall clock when ``speedup`` is a number."""

    def __init__(
        self,
        base_dt_s: float,
        speedup: float | None = 1.0,
        poll: Callable[[], int] | None = None,
        fds: Callable[[], list[int]] | None = None,
        wall: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        """``poll()`` reads every link (non-blocking); ``fds()`` lists what to wait on;
        ``wall``/``sleep`` are the wall clock (tests inject a fake one)."""
        if not (math.isfinite(base_dt_s) and base_dt_s > 0):
            raise ValueError(f"base tick must be a positive time, got {base_dt_s}")
        if speedup is not None and not (math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"speedup must be positive or None (max), got {speedup}")
        self.base_dt_s = float(base_dt_s)
        self.speedup = speedup
        self.poll = poll or (lambda: 0)
        self.fds = fds or (lambda: [])
        self.wall = wall
        self.sleep = sleep
        self.tasks: list[Task] = []
        self.dynamic: list[DynamicTask] = []
        self.k = 0
        self.stats = SchedulerStats()
        self._stop = False
        self._wall0 = 0.0
        self._last_k = -1

    # -- configuration -------------------------------------------------------------------------
    def ticks(self, period_s: float) -> int:
        """``period_s`` as a whole number of base ticks (ValueError if it is not one)."""
        n = round(period_s / self.base_dt_s)
        if n < 1 or abs(n * self.base_dt_s - period_s) > 1e-9 * max(1.0, period_s):
            raise ValueError(
                f"period {period_s:g} s is not a whole multiple of the base tick "
                f"{self.base_dt_s:g} s"
            )
        return n

    def every(
        self, period_s: float, fn: Callable[[float], None], name: str = "", measure: bool = False
    ) -> Task:
        """Run ``fn(t_s)`` every ``period_s`` of simulated time, starting at the next tick."""
        t = Task(
            name or getattr(fn, "__name__", "task"),
            self.ticks(period_s),
            fn,
            self._last_k + 1,
            measure,
        )
        self.tasks.append(t)
        return t

    def set_period(self, task: Task, period_s: float) -> None:
        task.period_ticks = self.ticks(period_s)

    def add_dynamic(
        self, next_due_s: Callable[[], float], fn: Callable[[float], None], name: str = ""
    ) -> DynamicTask:
        """Run ``fn(t_s)`` at the first tick at or after ``next_due_s()`` (re-read each time)."""
        d = DynamicTask(name or getattr(fn, "__name__", "dynamic"), next_due_s, fn)
        self.dynamic.append(d)
        return d

    @property
    def time_s(self) -> float:
        """Simulated time of the current tick."""
        return self.k * self.base_dt_s

    def stop(self) -> None:
        """Ask the loop to return after the current tick (safe from a signal handler)."""
        self._stop = True

    # -- the loop ------------------------------------------------------------------------------
    def _next_tick(self) -> int:
        lo = self._last_k + 1  # never run the same tick twice
        k = max(lo, min((t.next_k for t in self.tasks), default=lo))
        for d in self.dynamic:
            due = d.next_due_s()
            if due < math.inf:
                kd = max(lo, math.ceil(due / self.base_dt_s - 1e-9))
                if kd < k:
                    k = kd
        return k

    def run(self, until_s: float | None = None) -> None:
        """Run until ``stop()`` or until simulated time reaches ``until_s``."""
        wall = self.wall
        dt = self.base_dt_s
        speedup = self.speedup
        paced = speedup is not None
        scale = dt / speedup if speedup is not None else 0.0
        end_k = math.inf if until_s is None else round(until_s / dt)
        st = self.stats
        start_wall = wall()
        self._wall0 = start_wall - self.k * scale
        last_poll = -math.inf
        self._stop = False
        tasks, dynamic = self.tasks, self.dynamic
        while not self._stop:
            k = self._next_tick()
            if k > end_k:
                self.k = int(end_k)
                break
            self.k = k
            t_s = k * dt
            lateness = 0.0
            if paced:
                deadline = self._wall0 + k * scale
                polled = False
                while True:
                    now = wall()
                    remaining = deadline - now
                    if remaining <= 0.0:
                        break
                    fds = self.fds()
                    if fds:
                        ready, _, _ = select.select(fds, [], [], remaining)
                        if ready:
                            b0 = wall()
                            self.poll()
                            st.polls += 1
                            polled = True
                            st.busy_s += wall() - b0
                    else:
                        self.sleep(remaining)
                lateness = now - deadline
                if lateness > REANCHOR_S:
                    self._wall0 += lateness
                    st.overruns += 1
                b0 = now
                if not polled:
                    self.poll()
                    st.polls += 1
            else:
                b0 = wall()
                if b0 - last_poll >= MAX_POLL_WALL_S:
                    self.poll()
                    st.polls += 1
                    last_poll = b0
            measured = False
            for task in tasks:
                if task.next_k == k:
                    if task.measure and not measured and paced:
                        st.record_lateness(lateness)
                        measured = True
                    task.fn(t_s)
                    task.next_k = k + task.period_ticks
            for d in dynamic:
                if d.next_due_s() <= t_s + 1e-9:
                    d.fn(t_s)
            self._last_k = k
            st.iterations += 1
            st.busy_s += wall() - b0
        st.wall_s += wall() - start_wall

    def load(self) -> float:
        """Fraction of wall time spent working (0..1) since start, for SYS_STATUS.load."""
        w = self.stats.wall_s or (self.wall() - self._wall0)
        return min(1.0, self.stats.busy_s / w) if w > 0 else 0.0


def divides(dt_s: float, period_s: float) -> bool:
    """True if ``period_s`` is a whole number of ``dt_s`` steps."""
    n = round(period_s / dt_s)
    return n >= 1 and abs(n * dt_s - period_s) <= 1e-9 * period_s


def physics_dt_for(ts_s: float, dt_s: float) -> float:
    """The largest physics step <= ``dt_s`` that divides the control period ``ts_s``."""
    n = math.ceil(ts_s / dt_s - 1e-9)
    while n < 10000:
        if abs(ts_s / n * n - ts_s) < 1e-12:
            return ts_s / n
        n += 1
    raise ValueError(f"no physics step divides {ts_s}")
