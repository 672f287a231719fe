"""The vehicle's parameters are typed (VehicleParams) and follow every change of the store."""

from __future__ import annotations

import ast
from dataclasses import fields
from pathlib import Path

from autopilot.vehicle import vehicle as vehicle_module
from autopilot.vehicle.params import NAMES, VehicleParams

REPO = Path(__file__).resolve().parents[2]


def test_every_field_comes_from_one_named_parameter():
    read: list[str] = []
    VehicleParams.from_params(lambda name: read.append(name) or 1.0)
    assert sorted(read) == sorted(NAMES) and len(read) == len(fields(VehicleParams))


def test_the_vehicle_reads_no_parameter_by_name():
    """Inside autopilot/vehicle/ only params.py names parameters (no ``store["..."]``)."""
    offenders = []
    for path in sorted((REPO / "autopilot" / "vehicle").glob("*.py")):
        if path.name == "params.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Subscript)
                and isinstance(node.slice, ast.Constant)
                and isinstance(node.slice.value, str)
                and node.slice.value.isupper()
            ):
                offenders.append(f"{path.name}:{node.lineno} [{node.slice.value!r}]")
    assert not offenders, offenders
    assert vehicle_module.VehicleParams is VehicleParams


def test_a_change_reaches_the_vehicle_before_the_controller_is_redesigned(vehicle):
    assert vehicle.settings.offboard_loss_s == vehicle.store.get("COM_OF_LOSS_T")
    assert vehicle.store.set("COM_OF_LOSS_T", 2.5) is None
    assert vehicle.settings.offboard_loss_s == 2.5
    assert vehicle.store.set("CTL_TYPE", 1) is None  # arst: the redesign reads the snapshot
    vehicle.apply_pending_redesign()
    assert vehicle.settings.controller_type == 1 and vehicle.controller_name == "arst"
