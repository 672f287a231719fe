import numpy as np
import pytest

from autopilot.scheduler import Scheduler


class FakeWall:
    """A wall clock that only moves when the scheduler sleeps (plus optional oversleep)."""

    def __init__(self, oversleep_s: float = 0.0) -> None:
        self.now = 100.0
        self.oversleep_s = oversleep_s
        self.sleeps = 0

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.sleeps += 1
        self.now += dt + self.oversleep_s


def test_tasks_run_on_exact_multiples_of_the_base_tick_in_order():
    s = Scheduler(0.001, None)
    log = []
    s.every(0.01, lambda t: log.append(("control", round(t, 9))))
    s.every(0.05, lambda t: log.append(("slow", round(t, 9))))
    s.run(until_s=0.1)
    control = [t for n, t in log if n == "control"]
    slow = [t for n, t in log if n == "slow"]
    assert control == [round(0.01 * k, 9) for k in range(11)]
    assert slow == [0.0, 0.05, 0.1]
    assert log.index(("control", 0.05)) < log.index(("slow", 0.05))  # registration order


def test_idle_ticks_cost_nothing_the_loop_jumps_to_the_next_due_tick():
    s = Scheduler(0.001, None)
    s.every(0.01, lambda t: None)
    s.run(until_s=1.0)
    assert s.stats.iterations == 101


def test_dynamic_task_runs_at_the_first_tick_after_it_is_due():
    s = Scheduler(0.001, None)
    due = [0.0025]
    ran = []

    def fn(t):
        ran.append(round(t, 9))
        due[0] += 0.0025

    s.add_dynamic(lambda: due[0], fn)
    s.run(until_s=0.0101)
    assert ran == [0.003, 0.005, 0.008, 0.01]


def test_real_time_deadlines_are_absolute_so_lateness_does_not_accumulate():
    wall = FakeWall(oversleep_s=0.0002)
    s = Scheduler(0.0005, 1.0, wall=wall, sleep=wall.sleep)
    s.every(0.0025, lambda t: None, measure=True)  # 400 Hz control on 2 kHz physics
    s.run(until_s=2.0)
    late = s.stats.lateness()
    assert len(late) == 801
    # every tick is 0.2 ms late, never more: the error does not add up over 800 ticks
    assert np.max(late) == pytest.approx(0.0002, abs=1e-9)
    assert wall.now - 100.0 == pytest.approx(2.0 + 0.0002, abs=1e-6)


def test_speedup_scales_the_wall_time():
    wall = FakeWall()
    s = Scheduler(0.001, 10.0, wall=wall, sleep=wall.sleep)
    s.every(0.01, lambda t: None)
    s.run(until_s=5.0)
    assert wall.now - 100.0 == pytest.approx(0.5, abs=1e-9)


def test_a_long_stall_reanchors_instead_of_bursting():
    wall = FakeWall()
    s = Scheduler(0.001, 1.0, wall=wall, sleep=wall.sleep)

    def stall(t):
        if abs(t - 0.5) < 1e-9:
            wall.now += 2.0  # the process was suspended for 2 s

    s.every(0.01, stall)
    s.run(until_s=1.0)
    assert s.stats.overruns == 1
    # after the stall the schedule resumes at the normal pace: ~0.5 s + 2 s + 0.5 s
    assert wall.now - 100.0 == pytest.approx(3.0, abs=0.02)


def test_max_speed_never_sleeps_and_polls_input():
    wall = FakeWall()
    polls = []
    s = Scheduler(0.001, None, poll=lambda: polls.append(1) or 0, wall=wall, sleep=wall.sleep)
    s.every(0.01, lambda t: setattr(wall, "now", wall.now + 0.002))
    s.run(until_s=1.0)
    assert wall.sleeps == 0
    assert len(polls) >= 100


def test_stop_from_inside_a_task_and_resume_continues_the_clock():
    s = Scheduler(0.001, None)
    seen = []

    def fn(t):
        seen.append(t)
        if len(seen) == 5:
            s.stop()

    s.every(0.01, fn)
    s.run()
    assert len(seen) == 5
    s.run(until_s=0.1)
    assert seen[5] == pytest.approx(0.05) and seen[-1] == pytest.approx(0.1)


def test_periods_must_be_whole_ticks():
    s = Scheduler(0.001, None)
    with pytest.raises(ValueError, match="whole multiple"):
        s.every(0.0025, lambda t: None)
    with pytest.raises(ValueError):
        Scheduler(0.0, None)
    with pytest.raises(ValueError):
        Scheduler(0.001, -1.0)
