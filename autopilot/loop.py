"""The order of one tick, written once: the runtime, the tests and the benchmarks all fly it.

Every tick of simulated time runs, in this order, the tasks that are due:

1. ``control`` every Ts: the SITL bridge reads the sensors, ESC telemetry and battery, the
   vehicle estimates and controls, the bridge holds its commands over Ts of physics
   (``autopilot/sim_io.py``);
2. ``services`` at 100 Hz (the runtime's MAVLink services; none headless);
3. ``vehicle`` at 20 Hz: the vehicle's slow logic (landed state, auto-disarm, setpoint-loss
   failsafes, the navigator's mission logic and failsafes).

The runtime adds its own after these (prearm announcements, telemetry, flight logs).
:class:`HeadlessFlight` flies the same schedule without links, as fast as the machine goes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from autopilot.scheduler import Scheduler, Task

if TYPE_CHECKING:
    from autopilot.vehicle import Vehicle


class Plant(Protocol):
    """The SITL bridge as the schedule sees it (``autopilot.sim_io.SimBridge``)."""

    @property
    def physics_dt_s(self) -> float: ...

    def control_tick(self, t_s: float) -> None: ...


SERVICES_PERIOD_S = 0.01
SLOW_PERIOD_S = 0.05


def schedule_flight(
    s: Scheduler,
    bridge: Plant,
    vehicle: Vehicle,
    services: Callable[[float], None] | None = None,
) -> Task:
    """Register the flight's tasks on ``s`` in tick order; returns the control task (its
    period follows CTL_RATE_HZ)."""
    control = s.every(vehicle.ts_s, bridge.control_tick, "control", measure=True)
    if services is not None:
        s.every(SERVICES_PERIOD_S, services, "services")
    s.every(SLOW_PERIOD_S, vehicle.slow_step, "vehicle")
    return control


class HeadlessFlight:
    """A vehicle flying its simulation on the runtime's schedule, without links, unpaced.

    :meth:`run` advances by whole control periods; ``inputs(t_s)`` (a script's sticks or
    setpoints) runs before each control sample, ``until(flight)`` after each slow tick ends
    the run early.
    """

    def __init__(self, bridge: Plant, vehicle: Vehicle) -> None:
        self.bridge = bridge
        self.vehicle = vehicle
        self.scheduler = Scheduler(bridge.physics_dt_s, None)
        self._inputs: Callable[[float], None] | None = None
        self._until: Callable[[HeadlessFlight], bool] | None = None
        self._met = False
        self._control_k = 0
        s = self.scheduler
        s.every(vehicle.ts_s, self._before_control, "inputs")
        schedule_flight(s, bridge, vehicle)
        s.every(SLOW_PERIOD_S, self._check, "until")

    @property
    def time_s(self) -> float:
        """Simulated time of the next control sample."""
        return self._control_k * self.vehicle.ts_s

    def _before_control(self, t_s: float) -> None:
        self._control_k += 1
        if self._inputs is not None:
            self._inputs(t_s)

    def _check(self, t_s: float) -> None:
        if self._until is not None and self._until(self):
            self._met = True
            self.scheduler.stop()

    def run(
        self,
        seconds: float,
        inputs: Callable[[float], None] | None = None,
        until: Callable[[HeadlessFlight], bool] | None = None,
    ) -> bool:
        """Fly ``seconds`` (whole control periods) or until ``until(self)``; returns whether
        ``until`` was met."""
        ts = self.vehicle.ts_s
        n = round(seconds / ts)
        if n <= 0:
            return False
        self._inputs, self._until, self._met = inputs, until, False
        last = (self._control_k + n - 1) * ts
        try:
            self.scheduler.run(until_s=last)
        finally:
            self._inputs = self._until = None
        return self._met
