"""Tri-rotor physics: 6-DOF rigid body, BLDC motors + ESCs, tilting tail, battery,
environment and sensors. Physics only: no MAVLink, no controller, no wall clock.

Public names (docs/ARCHITECTURE.md):
    load_params, SimParams, ParamsError, hover_trim, Trim, Simulation, Truth, SensorSample
Batch form: simulator.batch.BatchSimulation.
"""

from simulator.params import ParamsError, SimParams, load_params
from simulator.sensors import SensorSample
from simulator.simulation import Simulation, SimulationDiverged, Truth
from simulator.trim import Trim, hover_trim

__all__ = [
    "ParamsError",
    "SensorSample",
    "SimParams",
    "Simulation",
    "SimulationDiverged",
    "Trim",
    "Truth",
    "hover_trim",
    "load_params",
]
