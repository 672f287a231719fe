"""Parameters of the PX4-contract features (issue 14), PX4 names and meanings: flight logs,
failure injection, IMU stream rate. Registered by the runtime before a ``--params`` file is
read, so they persist like every other parameter."""

from __future__ import annotations

import functools

from autopilot.parameters import ParamDef, ParamStore, param_def

_p = functools.partial(param_def, group="px4")

PX4_PARAM_DEFS: tuple[ParamDef, ...] = (
    _p(
        "SDLOG_MODE",
        0,
        -1,
        0,
        "",
        "ULog flight logs: -1 off, 0 from arming until disarm",
        integer=True,
        choices=((-1, "disabled"), (0, "arm until disarm")),
    ),
    _p(
        "SYS_FAILURE_EN",
        0,
        0,
        1,
        "",
        "Allow MAV_CMD_INJECT_FAILURE (simulated faults)",
        integer=True,
        choices=((0, "disabled"), (1, "enabled")),
    ),
    _p("TEL_IMU_HZ", 0, 0, 400, "Hz", "HIGHRES_IMU and SCALED_IMU default rate (0 = off)"),
    _p(
        "GF_ACTION",
        2,
        0,
        5,
        "",
        "Geofence breach action",
        integer=True,
        choices=(
            (0, "none"),
            (1, "warning"),
            (2, "hold"),
            (3, "return"),
            (4, "terminate"),
            (5, "land"),
        ),
    ),
    _p("GF_MAX_HOR_DIST", 0, 0, 10000, "m", "Geofence: largest distance from home (0 = off)"),
    _p("GF_MAX_VER_DIST", 0, 0, 10000, "m", "Geofence: largest height above home (0 = off)"),
)


def register_params(store: ParamStore) -> None:
    store.register(*PX4_PARAM_DEFS)
