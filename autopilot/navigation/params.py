"""The navigator's parameters (PX4 names and meanings) and their registration.

Kept apart from ``autopilot/navigation/navigator.py`` so the runtime can register them before
anything heavy is imported (the parameter table must be complete before a ``--params`` file is read,
and the controller's numba kernels load only after the first HEARTBEAT is out).
"""

from __future__ import annotations

import functools

from autopilot.parameters import ParamDef, ParamStore, param_def

_p = functools.partial(param_def, group="nav")


#: Parameters the navigator and guidance read (registered in the vehicle's ParamStore).
#: MIS_TAKEOFF_ALT, MPC_TILTMAX_AIR, MPC_MAN_Y_MAX, MPC_Z_VEL_MAX, COM_DL_LOSS_T, NAV_DLL_ACT and
#: the BAT_* thresholds are in the core table; these are the rest, PX4 names and meanings.
NAV_PARAM_DEFS: tuple[ParamDef, ...] = (
    _p("RTL_RETURN_ALT", 30, 2, 300, "m", "RTL: climb to at least this altitude above home"),
    _p("RTL_LAND_DELAY", 0, 0, 300, "s", "RTL: hover this long above home before landing"),
    _p("NAV_ACC_RAD", 2.0, 0.3, 50, "m", "Waypoint acceptance radius (item param2 = 0)"),
    _p("NAV_MC_ALT_RAD", 0.8, 0.1, 10, "m", "Waypoint altitude acceptance"),
    _p("MPC_XY_CRUISE", 5, 0.5, 20, "m/s", "Horizontal speed in AUTO modes"),
    _p("MPC_XY_VEL_MAX", 12, 0.5, 20, "m/s", "Largest horizontal speed (any mode)"),
    _p("MPC_ACC_HOR", 2.5, 0.5, 10, "m/s^2", "Horizontal acceleration limit"),
    _p("MPC_Z_V_AUTO_UP", 2.5, 0.3, 8, "m/s", "Climb speed in AUTO modes"),
    _p("MPC_Z_V_AUTO_DN", 1.5, 0.3, 4, "m/s", "Descent speed in AUTO modes"),
    _p("MPC_LAND_SPEED", 0.7, 0.2, 2, "m/s", "Final landing descent speed"),
    _p("MPC_LAND_ALT1", 5, 0.5, 50, "m", "Below this altitude descend at MPC_LAND_SPEED"),
    _p("MPC_YAWRAUTO_MAX", 45, 5, 360, "deg/s", "Yaw rate in AUTO modes"),
    _p("MPC_VEL_MANUAL", 5, 0.5, 20, "m/s", "POSCTL: full-stick horizontal speed"),
    _p(
        "COM_LOW_BAT_ACT",
        1,
        0,
        1,
        "",
        "Battery failsafe",
        True,
        ((0, "warn only"), (1, "RTL at low, land at critical")),
    ),
)


def register_params(store: ParamStore) -> None:
    """Add the navigator's parameters the core table does not already define."""
    missing = [d for d in NAV_PARAM_DEFS if d.name not in store]
    if missing:
        store.register(*missing)
