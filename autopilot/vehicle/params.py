"""The vehicle's parameters, typed: what the vehicle, its pilot setpoints and the prearm checks
read, in one place (the navigator's are ``autopilot.navigation.navigator.NavParams``).

``VehicleParams.from_params(store.get)`` takes a snapshot; the vehicle takes a new one whenever
one of :data:`NAMES` changes (``ParamStore.on_change``), before anything that reacts to the
change (the controller's redesign) runs. Units are those of the PX4 parameter (degrees stay
degrees; the field name says which).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class VehicleParams:
    # the controller (CTL_*: changed only while disarmed; a change redesigns it)
    controller_type: int  # CTL_TYPE, index into autopilot.control.CONTROLLER_NAMES
    pole_slow_rad_s: float  # CTL_POLE_SLOW: roll and pitch closed-loop poles
    pole_fast_rad_s: float  # CTL_POLE_FAST: yaw and altitude
    pole_observer_rad_s: float  # CTL_POLE_OBS
    adapt_gain: float  # CTL_ADAPT_G0
    adapt_band: float  # CTL_ADAPT_BAND
    fuzzy: bool  # CTL_FUZZY: the fuzzy supervisor on the rates
    rls_forgetting: float  # CTL_RLS_LAMBDA
    # the pilot's modes and OFFBOARD
    tilt_max_air_deg: float  # MPC_TILTMAX_AIR
    man_tilt_max_deg: float  # MPC_MAN_TILT
    man_yaw_max_deg_s: float  # MPC_MAN_Y_MAX
    z_vel_max_m_s: float  # MPC_Z_VEL_MAX
    thr_hover: float  # MPC_THR_HOVER: hover throttle (0..1)
    manual_loss_s: float  # COM_MANCTL_LOSS
    offboard_loss_s: float  # COM_OF_LOSS_T
    offboard_loss_action: int  # COM_OBL_ACT (autopilot.vehicle.vehicle.OFFBOARD_LOSS_ACTION)
    # arming and disarming
    disarm_land_s: float  # COM_DISARM_LAND (0 = off)
    disarm_preflight_s: float  # COM_DISARM_PRFLT (0 = off)
    arm_tilt_max_deg: float  # COM_ARM_TILT
    battery_arm_min: float  # BAT_ARM_MIN (0..1)

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> VehicleParams:
        """Read from a parameter getter (``ParamStore.get``)."""
        return cls(
            controller_type=int(get("CTL_TYPE")),
            pole_slow_rad_s=get("CTL_POLE_SLOW"),
            pole_fast_rad_s=get("CTL_POLE_FAST"),
            pole_observer_rad_s=get("CTL_POLE_OBS"),
            adapt_gain=get("CTL_ADAPT_G0"),
            adapt_band=get("CTL_ADAPT_BAND"),
            fuzzy=bool(get("CTL_FUZZY")),
            rls_forgetting=get("CTL_RLS_LAMBDA"),
            tilt_max_air_deg=get("MPC_TILTMAX_AIR"),
            man_tilt_max_deg=get("MPC_MAN_TILT"),
            man_yaw_max_deg_s=get("MPC_MAN_Y_MAX"),
            z_vel_max_m_s=get("MPC_Z_VEL_MAX"),
            thr_hover=get("MPC_THR_HOVER"),
            manual_loss_s=get("COM_MANCTL_LOSS"),
            offboard_loss_s=get("COM_OF_LOSS_T"),
            offboard_loss_action=int(get("COM_OBL_ACT")),
            disarm_land_s=get("COM_DISARM_LAND"),
            disarm_preflight_s=get("COM_DISARM_PRFLT"),
            arm_tilt_max_deg=get("COM_ARM_TILT"),
            battery_arm_min=get("BAT_ARM_MIN"),
        )


NAMES = frozenset(
    {
        "CTL_TYPE",
        "CTL_POLE_SLOW",
        "CTL_POLE_FAST",
        "CTL_POLE_OBS",
        "CTL_ADAPT_G0",
        "CTL_ADAPT_BAND",
        "CTL_FUZZY",
        "CTL_RLS_LAMBDA",
        "MPC_TILTMAX_AIR",
        "MPC_MAN_TILT",
        "MPC_MAN_Y_MAX",
        "MPC_Z_VEL_MAX",
        "MPC_THR_HOVER",
        "COM_MANCTL_LOSS",
        "COM_OF_LOSS_T",
        "COM_OBL_ACT",
        "COM_DISARM_LAND",
        "COM_DISARM_PRFLT",
        "COM_ARM_TILT",
        "BAT_ARM_MIN",
    }
)
"""The parameters :class:`VehicleParams` reads (a test checks they agree)."""
