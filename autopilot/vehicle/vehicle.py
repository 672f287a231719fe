"""The vehicle: flight modes, arming, landed state, failsafes, and one control sample per
tick (sensors -> estimator -> setpoint -> FlightControl -> Actuation).

The vehicle never touches the simulator: ``autopilot/sim_io.py`` reads its inputs (sensors,
ESC telemetry, battery), hands them to :meth:`Vehicle.control_step` and applies the
``Actuation`` it returns to the plant.

Modes flown here: MANUAL / STABILIZED / ALTCTL / OFFBOARD (their setpoints:
``autopilot/vehicle/setpoints.py``). AUTO modes and POSCTL belong to the navigator: the vehicle
owns ``self.navigator`` (None until the runtime sets it) and delegates to it through
``autopilot.navigation.seam.NavigatorSeam``; without one those modes are refused with
UNSUPPORTED. The navigator reads a frozen ``VehicleStatus`` (:meth:`Vehicle.nav_status`) and
answers with a ``NavOutput`` that :meth:`Vehicle.apply_nav` applies: mode, landed state and
failsafe have one owner, this class. The land detector, the loss-of-control monitor and the
prearm checks are pure (``land_detector.py``, ``loss_of_control.py``, ``prearm.py``); this
class holds the state machine around them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from autopilot.control import (
    CONTROLLER_NAMES,
    Actuation,
    ControlDesign,
    DesignError,
    FlightControl,
    Geometry,
    Measurement,
    Setpoint,
)
from autopilot.control.guidance import NavState
from autopilot.core import (
    UNSUPPORTED_MODES,
    FlightMode,
    LandedState,
    Outcome,
    ResultCode,
    Severity,
)
from autopilot.estimator import Estimate, Estimator
from autopilot.geo import Home
from autopilot.navigation.navigator import Sticks
from autopilot.navigation.seam import NavigatorSeam, NavOutput, VehicleStatus
from autopilot.parameters import ParamStore
from autopilot.vehicle.land_detector import LandDetector, LandInputs
from autopilot.vehicle.loss_of_control import LossOfControlMonitor, Reach
from autopilot.vehicle.params import NAMES as VEHICLE_PARAM_NAMES
from autopilot.vehicle.params import VehicleParams
from autopilot.vehicle.prearm import PrearmInputs, prearm_failures
from autopilot.vehicle.readings import BatteryReading, RotorSpeeds
from autopilot.vehicle.setpoints import ManualInput, ManualSetpoints, OffboardTarget

if TYPE_CHECKING:  # the simulator's data types, not the simulator: see autopilot/sim_io.py
    from simulator import SensorSample, SimParams

IDLE_FRACTION = 0.3  # commanded thrust below this share of hover weight = idle (no adaptation)
#: COM_OBL_ACT: what to do when the offboard setpoints stop (PX4 values of the parameter)
OFFBOARD_LOSS_ACTION = {
    1: FlightMode.AUTO_LOITER,
    2: FlightMode.AUTO_LAND,
    3: FlightMode.AUTO_RTL,
}


class Vehicle:
    """State machine and control sample around one :class:`simulator.Simulation`."""

    def __init__(
        self,
        airframe: SimParams,
        store: ParamStore,
        home: Home,
        first: tuple[SensorSample, RotorSpeeds, BatteryReading],
        controller: str = "fhybrid",
        notify: Callable[[Severity, str], None] | None = None,
        ts_s: float = 0.01,
    ) -> None:
        """``airframe``: the nominal airframe (what the controller design may know);
        ``first``: the inputs at start-up (sensors, ESC rotor speeds, battery: see
        ``autopilot/sim_io.py``); ``notify(severity, text)`` tells the user; ``ts_s``: the
        control period the scheduler runs (CTL_RATE_HZ at start)."""
        self.p = airframe
        self.store = store
        self.home = home
        self.notify = notify or (lambda sev, text: None)
        self.navigator: NavigatorSeam | None = None  # the runtime sets this
        # OFFBOARD by position/velocity (issue 14): ``setpoint(vehicle) -> Setpoint`` for a
        # position target in ``self.offboard``; the runtime sets it
        self.offboard_position = None
        field_ned = np.asarray(self.p.sensors.mag_field_ned_gauss, dtype=float)
        self.estimator = Estimator(
            self.p.gravity_m_s2, declination_rad=math.atan2(field_ned[1], field_ned[0])
        )
        self.geometry = Geometry.from_sim_params(self.p)
        self.hover_thrust_n = self.p.mass_kg * self.p.gravity_m_s2
        self.max_thrust_n = 3.0 * self.p.kf * self.p.max_rotor_speed_rad_s**2
        self.controller_name = controller
        self.fc: FlightControl | None = None
        self.design_error = ""
        self.mode: FlightMode = FlightMode.STABILIZED
        self.armed = False
        self.time_s = 0.0
        self.landed_state = LandedState.ON_GROUND
        self.failsafe = ""  # non-empty while a failsafe is active (its name)
        self.offboard: OffboardTarget | None = None
        self.manual: ManualInput | None = None
        self.setpoint = Setpoint((0.0, 0.0, 0.0), None, 0.0, None)
        self.thrust_cmd_n = 0.0  # what the controller asked last (total, N)
        self.w_ref = np.zeros(3)
        self.alpha_cmd = 0.0
        self.est: Estimate = self.estimator.estimate()
        self.sensors, self.esc_rad_s, self.battery = first
        self.internals: dict[str, float] = {}
        self._idle = np.zeros(3)
        self.land = LandDetector()
        self.pilot = ManualSetpoints(self.hover_thrust_n, self.max_thrust_n)
        g = self.geometry
        self.loc = LossOfControlMonitor(
            Reach.of(g.max_thrust_n, g.arm_length_m, g.kf, g.km),
            0.1 * self.p.max_rotor_speed_rad_s,
        )
        self._armed_at = 0.0
        self._position_valid = True
        self._adapt_locked = False  # True after a loss-of-control recovery, until disarmed
        self.loss_of_control_count = 0
        self.ts_s = float(ts_s)
        self.settings = VehicleParams.from_params(store.get)
        self._redesign_pending: list[str] = []
        self.redesigns = 0  # coalesced CTL_* redesigns since start (the first design excluded)
        self._install_param_hooks()
        self.rebuild_controller()
        self._idle_act = Actuation(self._idle, 0.0, np.zeros(3), 0.0, False)

    # -- controller ----------------------------------------------------------------------------
    def rebuild_controller(self) -> bool:
        """(Re)design the controller from the CTL_* parameters at the running ``ts_s``; keeps
        the old one on failure."""
        s = self.settings
        ts = self.ts_s
        name = CONTROLLER_NAMES[s.controller_type]
        try:
            design = ControlDesign.from_sim_params(
                self.p,
                ts_s=ts,
                poles_rad_s=(s.pole_slow_rad_s,) * 2 + (s.pole_fast_rad_s,) * 2,
                observer_rad_s=s.pole_observer_rad_s,
                adapt_gain=s.adapt_gain,
                adapt_band=s.adapt_band,
                fuzzy="rates" if s.fuzzy else "off",
                rls_forgetting=s.rls_forgetting,
            )
            fc = FlightControl(design, self.geometry, controller=name)
        except (DesignError, ValueError) as exc:
            self.design_error = str(exc)
            self.notify(Severity.ERROR, f"controller design failed: {exc}"[:200])
            return False
        self.fc = fc
        self.controller_name = name
        self.design_error = ""
        return True

    def _install_param_hooks(self) -> None:
        s = self.store

        def refresh(name: str, value: float) -> None:
            if name in VEHICLE_PARAM_NAMES:
                self.settings = VehicleParams.from_params(s.get)

        s.on_change("", refresh)  # first: the hooks below read the new snapshot

        def only_disarmed(name: str, value: float) -> str | None:
            if self.armed:
                return f"{name} can only change while disarmed"
            return None

        s.add_validator("CTL_", only_disarmed)
        s.on_change("CTL_", lambda n, v: self._controller_param_changed(n))

    def _controller_param_changed(self, name: str) -> None:
        """A CTL_* change (only possible disarmed) marks the design stale; the redesign runs
        once, before the next control sample or arming, however many changes came in between
        (a redesign costs tens of ms: a burst of PARAM_SETs, QGC loading a parameter file or a
        flood, costs one, not one per value)."""
        if name == "CTL_RATE_HZ":
            return  # the runtime changes the schedule, then redesigns (or defers to restart)
        if name not in self._redesign_pending:
            self._redesign_pending.append(name)

    def apply_pending_redesign(self) -> None:
        """Redesign now if CTL_* parameters changed since the last design (see above)."""
        if not self._redesign_pending:
            return
        names, self._redesign_pending = sorted(self._redesign_pending), []
        self.redesigns += 1
        if self.rebuild_controller():
            shown = ", ".join(names[:4]) + (f" +{len(names) - 4}" if len(names) > 4 else "")
            self.notify(Severity.INFO, f"{self.controller_name} controller redesigned ({shown})")

    # -- the control sample --------------------------------------------------------------------
    def control_step(
        self, t_s: float, sens: SensorSample, esc_rad_s: RotorSpeeds, battery: BatteryReading
    ) -> Actuation:
        """One sample at ``t_s`` from the inputs read now (sensors, ESC rotor speeds, battery):
        estimate, control; returns the commands to hold over the next ``ts_s``."""
        self.time_s = t_s
        self.sensors = sens
        self.esc_rad_s = esc_rad_s
        self.battery = battery
        if self._redesign_pending:
            self.apply_pending_redesign()
        # disarmed on the ground the estimator converges fast (bias learnt before take-off)
        at_rest = not self.armed and self.landed_state == LandedState.ON_GROUND
        est = self.estimator.update(sens, self.ts_s, at_rest)
        self.est = est
        fc = self.fc
        if self.armed and fc is not None:
            sp = self._mode_setpoint(est)
            self.setpoint = sp
            meas = Measurement(
                est.euler_rad,
                est.omega_body_rad_s,
                -est.position_ned_m[2],
                -est.velocity_ned_m_s[2],
            )
            # Adapt only in flight: on its legs or at idle thrust the plant is not the flying
            # vehicle, and what RLS / the MIT rule learn there detunes (ARST: destabilises)
            # the controller for take-off (docs/CONTROL.md, notes for the runtime).
            idle = self.thrust_cmd_n < IDLE_FRACTION * self.hover_thrust_n
            fc.freeze_adaptation(
                self.landed_state != LandedState.IN_AIR or idle or self._adapt_locked
            )
            act: Actuation | None
            try:
                act = fc.step(meas, sp)
            except ValueError as exc:
                act = None
                if _finite_measurement(meas):
                    # the measurement is fine, so the controller itself went non-finite: recover
                    # like any other loss of control and give the nominal design one sample
                    fc = self._recover(meas, f"controller output not finite ({exc})"[:120])
                    try:
                        act = fc.step(meas, self.setpoint)
                    except ValueError:
                        act = None
                if act is None:
                    self._emergency_disarm(f"controller refused its input: {exc}")
                    return self._idle_act
            else:
                self._watch_control(meas, act)
            self.w_ref = act.w_ref_rad_s
            self.alpha_cmd = act.alpha_rad
            self.thrust_cmd_n = act.thrust_n
            return act
        self.w_ref = self._idle
        self.alpha_cmd = 0.0
        self.thrust_cmd_n = 0.0
        return self._idle_act

    # -- loss of control -----------------------------------------------------------------------
    def _watch_control(self, meas: Measurement, act) -> None:
        """Detect a diverging controller or a vehicle out of control (``loss_of_control.py``),
        and recover."""
        why = self.loc.check(
            self.time_s,
            self.ts_s,
            act.thrust_n,
            act.torque_nm,
            meas.euler_rad,
            self.settings.tilt_max_air_deg,
            self.w_ref,
            lambda: self.esc_rad_s,
            self.failsafe.startswith("motor"),
        )
        if why is not None:
            self._recover(meas, why)

    def _recover(self, meas: Measurement, why: str) -> FlightControl:
        """Loss of control: say so (CRITICAL), replace the controller by its nominal design
        with adaptation off until disarmed, and hold level at the current height in ALTCTL
        (the sticks, if any, fly it from there; centred they hold level and height)."""
        self.loss_of_control_count += 1
        self.loc.restart(self.time_s)
        self._adapt_locked = True
        old = self.fc
        assert old is not None  # only a running controller can lose control
        if not self.rebuild_controller():
            self.fc = old  # keep the running one (rebuild_controller already said why)
        fc = self.fc if self.fc is not None else old
        h = float(meas.altitude_m)
        level = Setpoint((0.0, 0.0, float(meas.euler_rad[2])), h, None, None)
        fc.reset(meas, level)
        fc.freeze_adaptation(True)
        self.setpoint = level
        self.notify(
            Severity.CRITICAL,
            f"loss of control: {why}; {self.controller_name} reset to its nominal design, "
            "adaptation off, holding level in ALTCTL"[:200],
        )
        self.failsafe = "loss of control"
        if self.mode != FlightMode.ALTCTL:
            # not AUTO.LAND: its position hold asks up to MPC_TILTMAX_AIR at once to win back
            # the drift of the excursion, the opposite of calming a vehicle that just lost it
            self._enter_mode(FlightMode.ALTCTL)
        self.pilot.alt_sp = h
        return fc

    def _mode_setpoint(self, est: Estimate) -> Setpoint:
        mode = self.mode
        if mode == FlightMode.OFFBOARD and self.offboard is not None:
            if not isinstance(self.offboard, OffboardTarget) and self.offboard_position is not None:
                return self.offboard_position.setpoint(self)
            return self.pilot.offboard(self.settings, self.offboard, est, self.setpoint, self.ts_s)
        if self.navigator is not None and self.navigator.handles(mode):
            return self.navigator.setpoint(self.nav_status())
        return self.pilot.manual(
            self.settings,
            self.manual,
            self.time_s,
            est,
            mode != FlightMode.MANUAL and mode != FlightMode.STABILIZED,
            self.landed_state == LandedState.ON_GROUND,
            self.ts_s,
        )

    # -- slow logic (20 Hz) --------------------------------------------------------------------
    def slow_step(self, t_s: float) -> None:
        """Landed state, auto-disarm, offboard/manual loss, navigator tick."""
        self.time_s = t_s
        s = self.settings
        est = self.est
        prev = self.landed_state
        self.landed_state = self.land.step(
            prev,
            LandInputs(
                t_s,
                -est.position_ned_m[2],
                -est.velocity_ned_m_s[2],
                self.armed,
                self.thrust_cmd_n,
                self.hover_thrust_n,
            ),
        )
        on_ground = self.landed_state == LandedState.ON_GROUND
        if prev != LandedState.ON_GROUND and on_ground and self.armed:
            self.notify(Severity.INFO, "landed")
        if self.armed and on_ground:
            took_off = self.land.took_off
            if (
                took_off
                and s.disarm_land_s > 0
                and self.land.on_ground_for_s(t_s) >= s.disarm_land_s
            ):
                self._disarm("auto-disarmed after landing")
            elif (
                not took_off
                and s.disarm_preflight_s > 0
                and t_s - self._armed_at >= s.disarm_preflight_s
            ):
                self._disarm("auto-disarmed: no takeoff after arming")
        if est.position_valid != self._position_valid:
            self._position_valid = est.position_valid
            if est.position_valid:
                self.notify(Severity.INFO, "GPS position regained")
            else:
                self.notify(Severity.WARNING, "GPS position lost: horizontal estimate dead-reckons")
        if self.mode == FlightMode.OFFBOARD and self.armed:
            o = self.offboard
            if o is None or t_s - o.time_s > s.offboard_loss_s:
                self._offboard_lost()
        if self.navigator is not None:
            self.apply_nav(self.navigator.tick(self.nav_status()))

    def _offboard_lost(self) -> None:
        act = self.settings.offboard_loss_action
        target = OFFBOARD_LOSS_ACTION.get(act, FlightMode.ALTCTL)
        if target.is_auto and (
            self.navigator is None
            or not self.navigator.handles(target)
            or self.navigator.can_enter(target, self.nav_status()) is not None
        ):
            target = FlightMode.ALTCTL
        self.failsafe = "offboard"
        self.notify(
            Severity.WARNING, f"failsafe: offboard setpoints lost, switching to {target.label}"
        )
        self._enter_mode(target)

    # -- user requests -------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm now (empty = ready)."""
        phi, theta, _ = self.est.euler_rad
        return prearm_failures(
            PrearmInputs(
                controller_ready=self.fc is not None,
                design_error=self.design_error,
                estimator_aligned=self.estimator.aligned,
                roll_rad=phi,
                pitch_rad=theta,
                battery_remaining=self.battery_remaining(),
                mode=self.mode,
                position_valid=self.est.position_valid,
                offboard_fresh=self._offboard_fresh(),
            ),
            self.settings,
        )

    def battery_remaining(self) -> float:
        return self.battery.remaining

    @property
    def motors_healthy(self) -> bool:
        """What the ESC telemetry says: no rotor lost (the loss-of-control monitor) and no
        motor failsafe (a rotor far below its command)."""
        return not (self.failsafe.startswith("motor") or any(self.loc.rotor_lost))

    def arm(self, force: bool = False) -> Outcome:
        if self.armed:
            return Outcome(ResultCode.ACCEPTED)
        self.apply_pending_redesign()  # arm with the design the parameters describe now
        if self.fc is None:
            return Outcome(
                ResultCode.DENIED, f"arming refused: controller unavailable: {self.design_error}"
            )
        if not force:
            why = self.prearm_failures()
            if why:
                return Outcome(ResultCode.DENIED, "arming refused: " + "; ".join(why))
            if self.landed_state != LandedState.ON_GROUND:
                return Outcome(
                    ResultCode.DENIED, "arming refused: not on the ground (force to override)"
                )
        self.armed = True
        self._armed_at = self.time_s
        self.loc.restart(self.time_s)
        self.land.took_off = self.landed_state != LandedState.ON_GROUND
        self.pilot.alt_sp = None
        e = self.est
        self.fc.reset(
            Measurement(
                e.euler_rad, e.omega_body_rad_s, -e.position_ned_m[2], -e.velocity_ned_m_s[2]
            )
        )
        self.notify(Severity.INFO, "armed" + (" (forced)" if force else ""))
        return Outcome(ResultCode.ACCEPTED)

    def disarm(self, force: bool = False) -> Outcome:
        if not self.armed:
            return Outcome(ResultCode.ACCEPTED)
        if self.landed_state != LandedState.ON_GROUND and not force:
            return Outcome(ResultCode.DENIED, "disarm refused: in the air (force to override)")
        self._disarm("disarmed" + (" (forced)" if force else ""))
        return Outcome(ResultCode.ACCEPTED)

    def _disarm(self, text: str) -> None:
        self.armed = False
        self.loc.forget_rotors()
        self.land.took_off = False
        self._adapt_locked = False
        self.failsafe = ""
        self.notify(Severity.INFO, text)

    def _emergency_disarm(self, text: str) -> None:
        self.armed = False
        self.loc.forget_rotors()
        self._adapt_locked = False
        self.notify(Severity.CRITICAL, f"emergency disarm: {text}"[:200])

    def set_mode(self, mode: FlightMode) -> Outcome:
        """Request a mode change (from DO_SET_MODE, SET_MODE or a script)."""
        if mode == self.mode:
            return Outcome(ResultCode.ACCEPTED)
        if mode in UNSUPPORTED_MODES:
            return Outcome(ResultCode.UNSUPPORTED, f"{mode.label} is not supported")
        nav = self.navigator
        if mode.navigated:
            if nav is None or not nav.handles(mode):
                return Outcome(ResultCode.UNSUPPORTED, f"{mode.label} not available (no navigator)")
            why = nav.can_enter(mode, self.nav_status())
            if why:
                return Outcome(ResultCode.DENIED, f"{mode.label} refused: {why}")
        if mode == FlightMode.OFFBOARD:
            why = self._offboard_refusal()
            if why:
                return Outcome(ResultCode.TEMPORARILY_REJECTED, f"OFFBOARD refused: {why}")
        self.failsafe = ""  # the user took over
        self._enter_mode(mode)
        return Outcome(ResultCode.ACCEPTED)

    def _enter_mode(self, mode: FlightMode) -> None:
        self.mode = mode
        self.pilot.reset()
        if self.navigator is not None and self.navigator.handles(mode):
            self.apply_nav(self.navigator.enter(mode, self.nav_status()))
        self.notify(Severity.INFO, f"mode {mode.label}")

    # -- the navigator's seam ------------------------------------------------------------------
    def nav_status(self) -> VehicleStatus:
        """What the navigator may know of the vehicle now (a frozen copy)."""
        e = self.est
        m = self.manual
        p, v, a = e.position_ned_m, e.velocity_ned_m_s, e.euler_rad
        return VehicleStatus(
            self.time_s,
            self.ts_s,
            self.mode,
            self.armed,
            self.landed_state,
            e.position_valid,
            NavState((p[0], p[1], p[2]), (v[0], v[1], v[2]), (a[0], a[1], a[2])),
            None if m is None else Sticks(m.pitch, m.roll, m.throttle, m.yaw),
            0.0 if m is None else m.time_s,
            self.battery.remaining,
            self.esc_rad_s,
            tuple(self.w_ref),
        )

    def nav_command(
        self, mode: FlightMode, command: Callable[[VehicleStatus], NavOutput]
    ) -> Outcome:
        """Enter ``mode``, then give the navigator a command there (``command(status)``: e.g.
        its ``takeoff`` in AUTO.TAKEOFF, ``reposition`` in AUTO.LOITER) and apply its answer."""
        res = self.set_mode(mode)
        if res.ok:
            self.apply_nav(command(self.nav_status()))
        return res

    def apply_nav(self, out: NavOutput) -> None:
        """Do what the navigator asked, in its order: LANDING while it descends to land (the
        land detector knows ON_GROUND / TAKEOFF / IN_AIR), then its mode requests (a refused
        one falls back; a failsafe's name is reported until disarm or a mode the user picks)."""
        if out.landing is not None:
            if out.landing and self.landed_state == LandedState.IN_AIR:
                self.landed_state = LandedState.LANDING
            elif not out.landing and self.landed_state == LandedState.LANDING:
                self.landed_state = LandedState.IN_AIR
        for r in out.requests:
            if r.notice is not None:
                self.notify(*r.notice)
            if r.mode is None:
                continue
            if r.mode != self.mode and not self.set_mode(r.mode).ok and r.fallback is not None:
                self.set_mode(r.fallback)
            if r.failsafe is not None:
                self.failsafe = r.failsafe

    def _offboard_refusal(self) -> str:
        """Why OFFBOARD cannot be entered now ('' = it can): PX4's rule, a recent stream of
        any accepted setpoint, and a position estimate for position/velocity setpoints."""
        o = self.offboard
        loss = self.settings.offboard_loss_s
        if o is None:
            return (
                "no setpoints received; stream SET_POSITION_TARGET_LOCAL_NED, "
                "SET_POSITION_TARGET_GLOBAL_INT or SET_ATTITUDE_TARGET first"
            )
        if self.time_s - o.time_s > loss:
            return (
                f"last setpoint {self.time_s - o.time_s:.1f} s ago (COM_OF_LOSS_T {loss:g} s); "
                "keep streaming at 2 Hz or more"
            )
        needs = getattr(o, "needs_position", None)
        if needs is not None and needs() and not self.est.position_valid:
            source = getattr(o, "source", "offboard")  # the edge's position/velocity targets
            return f"{source} setpoints need a position estimate (no GPS fix)"
        return ""

    def _offboard_fresh(self) -> bool:
        o = self.offboard
        return o is not None and self.time_s - o.time_s <= self.settings.offboard_loss_s

    # -- inputs from the link ------------------------------------------------------------------
    def set_offboard_target(self, target: OffboardTarget) -> None:
        self.offboard = target

    def set_manual_input(self, m: ManualInput) -> None:
        self.manual = m


def _finite_measurement(m: Measurement) -> bool:
    vals = (*m.euler_rad, *m.omega_body_rad_s, m.altitude_m, m.climb_m_s)
    return all(math.isfinite(float(x)) for x in vals)
