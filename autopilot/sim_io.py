"""The one seam between the plant and the flight controller, as in a real SITL.

Every control tick the bridge reads what the flight controller's hardware would read from the
simulator: the sensors (:class:`simulator.SensorSample`), the ESC telemetry (rotor speeds) and
the battery monitor; hands them to the vehicle; takes back its
:class:`~autopilot.control.Actuation`; and advances the plant by one control period with it.
The ``SIM_*`` parameters (wind, noise, motor and servo faults, disturbance torque, GPS loss) are
applied to the simulator here. Nothing else in ``autopilot/`` imports ``simulator`` at run time
(tests/test_architecture.py): an external simulator or hardware would plug in at this seam.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from autopilot.control import Actuation
from autopilot.core import Severity
from autopilot.geo import Home
from autopilot.parameters import ParamStore
from autopilot.scheduler import divides, physics_dt_for
from autopilot.vehicle.readings import BatteryReading, RotorSpeeds
from simulator import ParamsError as SimParamsError
from simulator import SensorSample, SimParams, Simulation, load_params

#: One reading of the flight controller's inputs: sensors, ESC telemetry, battery monitor.
Reading = tuple[SensorSample, RotorSpeeds, BatteryReading]

if TYPE_CHECKING:
    from autopilot.loop import HeadlessFlight
    from autopilot.vehicle import Vehicle

MOTOR_EFF_PARAMS = ("SIM_MOT1_EFF", "SIM_MOT2_EFF", "SIM_MOT3_EFF")


class SimSetupError(ValueError):
    """The simulator's parameters cannot be loaded (message for the user)."""


def load_airframe(preset: str, path: Path | None, ts_s: float) -> SimParams:
    """The simulator parameters for ``preset`` (and an optional file), with a physics step that
    divides the control period ``ts_s``."""
    try:
        p = load_params(preset, path=path)
        if not divides(p.physics_dt_s, ts_s):
            # e.g. 400 Hz control (2.5 ms) on a 1 ms physics step: use 0.5 ms
            p = load_params(
                preset, path=path, overrides={"physics_dt_s": physics_dt_for(ts_s, p.physics_dt_s)}
            )
    except (SimParamsError, OSError, ValueError) as exc:
        raise SimSetupError(f"simulator parameters: {exc}") from None
    return p


def simulation(airframe: SimParams, seed: int, noise: bool) -> Simulation:
    """A fresh plant: the simulator for ``airframe`` with one seed for every random stream."""
    return Simulation(airframe, seed=seed, noise=noise)


class SimBridge:
    """Plant <-> flight controller for one :class:`simulator.Simulation`.

    ``notify(severity, text)`` tells the user when a ``SIM_*`` parameter changes the plant.
    ``first`` is the reading at start-up (the vehicle starts from it); :meth:`attach` names the
    vehicle that :meth:`control_tick` runs.
    """

    def __init__(
        self,
        sim: Simulation,
        store: ParamStore,
        notify: Callable[[Severity, str], None] | None = None,
    ) -> None:
        self.sim = sim
        self.store = store
        self.notify = notify or (lambda severity, text: None)
        self.first: Reading = self.read()
        store.on_change("SIM_", self._param_changed)
        self.apply_faults()
        self._vehicle: Vehicle | None = None

    def attach(self, vehicle: Vehicle) -> None:
        """The flight controller whose commands drive the plant from now on."""
        self._vehicle = vehicle

    def control_tick(self, t_s: float) -> None:
        """One control period at ``t_s``: read, let the vehicle compute, hold its commands over
        the period (the scheduler's control task)."""
        v = self._vehicle
        assert v is not None, "attach a vehicle first"
        sens, esc, battery = self.read()
        act = v.control_step(t_s, sens, esc, battery)
        self.sim.step(act.w_ref_rad_s, act.alpha_rad, v.ts_s)

    @property
    def airframe(self) -> SimParams:
        """What the flight controller may know of the airframe (its nominal parameters)."""
        return self.sim.params

    @property
    def physics_dt_s(self) -> float:
        return self.sim.physics_dt_s

    # -- faults ----------------------------------------------------------------------------
    def _param_changed(self, name: str, value: float) -> None:
        self.apply_faults()
        self.notify(Severity.NOTICE, f"simulation: {name} = {value:g}")

    def apply_faults(self) -> None:
        """Push the ``SIM_*`` parameters into the simulator."""
        s, sim = self.store, self.sim
        sim.set_wind((s["SIM_WIND_N"], s["SIM_WIND_E"], s["SIM_WIND_D"]), s["SIM_WIND_TURB"])
        sim.set_noise(bool(s["SIM_NOISE"]))
        for i, n in enumerate(MOTOR_EFF_PARAMS):
            sim.set_motor_efficiency(i, s[n])
        sim.set_servo_stuck(math.radians(s["SIM_SRV_ANG"]) if s["SIM_SRV_STUCK"] else None)
        sim.set_disturbance_torque((s["SIM_DIST_L"], s["SIM_DIST_M"], s["SIM_DIST_N"]))

    # -- one sample ------------------------------------------------------------------------
    def read(self) -> Reading:
        """What the flight controller reads now: sensors (without a fix while SIM_GPS_FAIL),
        ESC rotor speeds [rad/s] and the battery monitor."""
        sim = self.sim
        sens = sim.sensors()
        if self.store.values["SIM_GPS_FAIL"]:
            sens = replace(sens, gps_fix=0, gps_satellites=0)
        v, i, soc = sim.battery()
        return sens, sim.rotor_speeds_rad_s(), BatteryReading(v, i, soc)

    def apply(self, act: Actuation, dt_s: float) -> None:
        """Hold ``act`` over ``dt_s`` of physics."""
        self.sim.step(act.w_ref_rad_s, act.alpha_rad, dt_s)


def headless_flight(
    preset: str = "realistic",
    *,
    seed: int = 0,
    noise: bool = False,
    store: ParamStore | None = None,
    home: Home | None = None,
    overrides: Mapping[str, object] | None = None,
    notify: Callable[[Severity, str], None] | None = None,
    controller: str = "fhybrid",
) -> HeadlessFlight:
    """A vehicle on a fresh simulation of ``preset``, through this bridge, on the runtime's
    schedule, without links (scripts, tests, benchmarks); ``store`` holds its parameters."""
    from autopilot.geo import DEFAULT_HOME
    from autopilot.loop import HeadlessFlight
    from autopilot.vehicle import Vehicle

    store = store if store is not None else ParamStore()
    home = home if home is not None else Home(*DEFAULT_HOME)
    sim = Simulation(load_params(preset, overrides=overrides), seed=seed, noise=noise)
    bridge = SimBridge(sim, store, notify)
    vehicle = Vehicle(bridge.airframe, store, home, bridge.first, controller, notify)
    bridge.attach(vehicle)
    return HeadlessFlight(bridge, vehicle)
