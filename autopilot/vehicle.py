"""The vehicle: flight modes, arming, prearm checks, landed state, failsafes, and one control
sample per tick (sensors -> estimator -> setpoint -> FlightControl -> physics).

Modes built here: MANUAL / STABILIZED (attitude and thrust from MANUAL_CONTROL), ALTCTL
(attitude from the sticks, altitude held, throttle stick = climb rate) and OFFBOARD
(SET_ATTITUDE_TARGET). AUTO modes and POSCTL belong to the navigator (issue 5): the vehicle
owns ``self.navigator`` (None until the missions package sets it) and delegates to it; without
one those modes are refused with MAV_RESULT_UNSUPPORTED.

Seam for the navigator (duck-typed, see :class:`Navigator`): ``handles(mode) -> bool``,
``can_enter(mode, vehicle) -> str | None`` (why not), ``enter(mode, vehicle)``,
``setpoint(vehicle) -> Setpoint``, ``tick(vehicle)`` (slow rate, e.g. mission progress).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.control import (
    ControlDesign,
    DesignError,
    FlightControl,
    Geometry,
    Measurement,
    Setpoint,
)
from autopilot.estimator import Estimate, Estimator
from autopilot.geo import Home
from autopilot.mavlink import modes as md
from autopilot.mavlink.modes import FlightMode
from autopilot.parameters import ParamStore

# MAV_RESULT values (kept numeric here: the vehicle does not import pymavlink)
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
# MAV_SEVERITY
EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO = 0, 1, 2, 3, 4, 5, 6
# MAV_LANDED_STATE
LANDED_UNDEFINED, ON_GROUND, IN_AIR, TAKEOFF, LANDING = 0, 1, 2, 3, 4

FORCE_MAGIC = (21196.0, 2989.0)  # PX4 and ArduPilot "force" values of ARM_DISARM param2
LANDED_ALT_M = 0.25  # estimate below this height with little vertical speed = on the ground
LANDED_CLIMB_M_S = 0.3
LANDED_CONFIRM_S = 0.5
IDLE_FRACTION = 0.3  # commanded thrust below this share of hover weight = idle (no adaptation)
# Loss of control (docs/MAVLINK.md "Loss of control"): the controller's commands beyond
# LOC_CMD_FACTOR times what the airframe can make for LOC_CMD_CONFIRM_S, or roll or pitch
# beyond MPC_TILTMAX_AIR (the largest target any source may give) + LOC_TILT_MARGIN_DEG for
# LOC_ATT_CONFIRM_S; checked from LOC_GRACE_S after arming or the last recovery.
LOC_CMD_FACTOR = 1.5
LOC_CMD_CONFIRM_S = 0.05
LOC_TILT_MARGIN_DEG = 25.0
LOC_ATT_CONFIRM_S = 0.3
LOC_GRACE_S = 1.0
LOC_ROTOR_CONFIRM_S = 0.03  # a rotor slowing while commanded above: lost, not the controller
ALT_LEAD_M = 1.0  # ALTCTL: largest distance between the altitude target and the vehicle


class Navigator(Protocol):
    def handles(self, mode: FlightMode) -> bool: ...
    def can_enter(self, mode: FlightMode, vehicle: Vehicle) -> str | None: ...
    def enter(self, mode: FlightMode, vehicle: Vehicle) -> None: ...
    def setpoint(self, vehicle: Vehicle) -> Setpoint: ...
    def tick(self, vehicle: Vehicle) -> None: ...


@dataclass
class OffboardTarget:
    """Last SET_ATTITUDE_TARGET: euler rad, thrust 0..1 (None = hold altitude), body rates."""

    euler_rad: tuple[float, float, float]
    thrust: float | None
    body_rates_rad_s: tuple[float | None, float | None, float | None]
    attitude_given: bool
    time_s: float


@dataclass
class ManualInput:
    """Last MANUAL_CONTROL normalised: roll, pitch, yaw in -1..1, throttle 0..1."""

    roll: float
    pitch: float
    yaw: float
    throttle: float
    time_s: float


@dataclass
class Result:
    """Outcome of a vehicle request: MAV_RESULT plus the text the user should see."""

    result: int
    text: str = ""

    @property
    def ok(self) -> bool:
        return self.result == ACCEPTED


class Vehicle:
    """State machine and control sample around one :class:`simulator.Simulation`."""

    def __init__(
        self,
        sim,
        store: ParamStore,
        home: Home,
        controller: str = "fhybrid",
        notify: Callable[[int, str], None] | None = None,
        ts_s: float = 0.01,
    ) -> None:
        """``sim``: a ``simulator.Simulation``; ``notify(severity, text)`` tells the user;
        ``ts_s``: the control period the scheduler runs (CTL_RATE_HZ at start)."""
        self.sim = sim
        self.p = sim.params
        self.store = store
        self.home = home
        self.notify = notify or (lambda sev, text: None)
        self.navigator: Navigator | None = None  # issue 5 sets this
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
        self.mode: FlightMode = md.STABILIZED
        self.armed = False
        self.time_s = 0.0
        self.landed_state = ON_GROUND
        self.failsafe = ""  # non-empty while a failsafe is active (its name)
        self.offboard: OffboardTarget | None = None
        self.manual: ManualInput | None = None
        self.setpoint = Setpoint((0.0, 0.0, 0.0), None, 0.0, None)
        self.thrust_cmd_n = 0.0  # what the controller asked last (total, N)
        self.w_ref = np.zeros(3)
        self.alpha_cmd = 0.0
        self.est: Estimate = self.estimator.estimate()
        self.sensors = sim.sensors()
        self.internals: dict[str, float] = {}
        self._idle = np.zeros(3)
        self._ground_since: float | None = 0.0
        self._armed_at = 0.0
        self._took_off = False
        self._alt_sp: float | None = None
        self._yaw_slew: float | None = None  # OFFBOARD yaw target after the slew limit [rad]
        self._last_prearm: list[str] = []
        self._position_valid = True
        self._adapt_locked = False  # True after a loss-of-control recovery, until disarmed
        self._loc_cmd_s = 0.0  # how long the commands have been beyond reach [s]
        self._loc_att_s = 0.0  # how long the tilt has been beyond its bound [s]
        self._loc_since = 0.0  # detection runs from LOC_GRACE_S after this time [s]
        self.loss_of_control_count = 0
        self._w_seen: tuple[float, float, float] | None = None  # rotor speeds last sample
        self._rotor_dead_s = [0.0, 0.0, 0.0]  # how long each rotor slowed below its command
        self._rotor_lost = [False, False, False]  # until disarmed or seen responding again
        self.ts_s = float(ts_s)
        self._install_param_hooks()
        self.rebuild_controller()
        self._apply_sim_params()

    # -- controller ----------------------------------------------------------------------------
    def rebuild_controller(self) -> bool:
        """(Re)design the controller from the CTL_* parameters at the running ``ts_s``; keeps
        the old one on failure."""
        s = self.store
        ts = self.ts_s
        name = ("fhybrid", "arst")[int(s["CTL_TYPE"])]
        try:
            design = ControlDesign.from_sim_params(
                self.p,
                ts_s=ts,
                poles_rad_s=(s["CTL_POLE_SLOW"],) * 2 + (s["CTL_POLE_FAST"],) * 2,
                observer_rad_s=s["CTL_POLE_OBS"],
                adapt_gain=s["CTL_ADAPT_G0"],
                adapt_band=s["CTL_ADAPT_BAND"],
                fuzzy="rates" if s["CTL_FUZZY"] else "off",
                rls_forgetting=s["CTL_RLS_LAMBDA"],
            )
            fc = FlightControl(design, self.geometry, controller=name)
        except (DesignError, ValueError) as exc:
            self.design_error = str(exc)
            self.notify(ERROR, f"controller design failed: {exc}"[:200])
            return False
        self.fc = fc
        self.controller_name = name
        self.design_error = ""
        return True

    def _install_param_hooks(self) -> None:
        s = self.store

        def only_disarmed(name: str, value: float) -> str | None:
            if self.armed:
                return f"{name} can only change while disarmed"
            return None

        s.add_validator("CTL_", only_disarmed)
        s.on_change("CTL_", lambda n, v: self._controller_param_changed(n))
        s.on_change("SIM_", self._sim_param_changed)

    def _controller_param_changed(self, name: str) -> None:
        if name == "CTL_RATE_HZ":
            return  # the runtime changes the schedule, then redesigns (or defers to restart)
        if self.rebuild_controller():
            self.notify(INFO, f"{self.controller_name} controller redesigned ({name})")

    def _sim_param_changed(self, name: str, value: float) -> None:
        self._apply_sim_params()
        self.notify(NOTICE, f"simulation: {name} = {value:g}")

    def _apply_sim_params(self) -> None:
        s, sim = self.store, self.sim
        sim.set_wind((s["SIM_WIND_N"], s["SIM_WIND_E"], s["SIM_WIND_D"]), s["SIM_WIND_TURB"])
        sim.set_noise(bool(s["SIM_NOISE"]))
        for i, n in enumerate(("SIM_MOT1_EFF", "SIM_MOT2_EFF", "SIM_MOT3_EFF")):
            sim.set_motor_efficiency(i, s[n])
        sim.set_servo_stuck(math.radians(s["SIM_SRV_ANG"]) if s["SIM_SRV_STUCK"] else None)
        sim.set_disturbance_torque((s["SIM_DIST_L"], s["SIM_DIST_M"], s["SIM_DIST_N"]))

    # -- the control sample --------------------------------------------------------------------
    def control_step(self, t_s: float) -> None:
        """One sample at ``t_s``: read sensors, estimate, control, advance physics by Ts."""
        self.time_s = t_s
        sens = self.sim.sensors()
        if self.store.values["SIM_GPS_FAIL"]:
            sens = _without_gps(sens)
        self.sensors = sens
        # disarmed on the ground the estimator converges fast (bias learnt before take-off)
        at_rest = not self.armed and self.landed_state == ON_GROUND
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
            fc.freeze_adaptation(self.landed_state != IN_AIR or idle or self._adapt_locked)
            try:
                act = fc.step(meas, sp)
            except ValueError as exc:
                act = None
                if _finite_measurement(meas):
                    # the measurement is fine, so the controller itself went non-finite: recover
                    # like any other loss of control and give the nominal design one sample
                    self._recover(meas, f"controller output not finite ({exc})"[:120])
                    try:
                        act = self.fc.step(meas, self.setpoint)
                    except ValueError:
                        act = None
                if act is None:
                    self._emergency_disarm(f"controller refused its input: {exc}")
                    self.sim.step(self._idle, 0.0, self.ts_s)
                    return
            else:
                self._watch_control(meas, act)
            self.w_ref = act.w_ref_rad_s
            self.alpha_cmd = act.alpha_rad
            self.thrust_cmd_n = act.thrust_n
            self.sim.step(act.w_ref_rad_s, act.alpha_rad, self.ts_s)
        else:
            self.w_ref = self._idle
            self.alpha_cmd = 0.0
            self.thrust_cmd_n = 0.0
            self.sim.step(self._idle, 0.0, self.ts_s)

    # -- loss of control -----------------------------------------------------------------------
    def _reach(self) -> tuple[float, float, float, float]:
        """What the airframe can make at most: total thrust [N] and |L|, |M|, |N| [N m] (the
        allocation's input box, autopilot/control/allocation.py)."""
        g = self.geometry
        fmax = g.max_thrust_n
        kq = g.km / g.kf
        l = g.arm_length_m
        b = l * math.sin(math.pi / 3.0)
        return 3.0 * fmax, b * fmax, (1.5 * l + kq) * fmax, (l + 3.0 * kq) * fmax

    def _watch_control(self, meas: Measurement, act) -> None:
        """Detect a diverging controller or a vehicle out of control, and recover.

        Commands: the collective or a moment beyond LOC_CMD_FACTOR times what the airframe can
        make (or non-finite) for LOC_CMD_CONFIRM_S (F-Hybrid stayed below 0.85 of it in every
        golden flight; a diverging ARST passes 1.5 a second before it tumbles). Attitude: roll
        or pitch beyond MPC_TILTMAX_AIR + LOC_TILT_MARGIN_DEG (no target may ask that) for
        LOC_ATT_CONFIRM_S. Both only from LOC_GRACE_S after arming or the last recovery. Time
        is counted in control samples (simulated time): one seed, the same detection tick."""
        if self.time_s - self._loc_since < LOC_GRACE_S:
            self._loc_cmd_s = self._loc_att_s = 0.0
            return
        reach = self._reach()
        k = LOC_CMD_FACTOR
        col = act.thrust_n
        tq = act.torque_nm
        wild = not (-k * reach[0] <= col <= k * reach[0])
        for i in range(3):
            if not abs(tq[i]) <= k * reach[i + 1]:  # also true for NaN
                wild = True
        self._loc_cmd_s = self._loc_cmd_s + self.ts_s if wild else 0.0
        e = meas.euler_rad
        tilt = max(abs(e[0]), abs(e[1]))
        bound = math.radians(self.store.values["MPC_TILTMAX_AIR"] + LOC_TILT_MARGIN_DEG)
        self._loc_att_s = self._loc_att_s + self.ts_s if tilt > bound else 0.0
        if wild or tilt > bound:
            self._watch_rotors()  # ESC telemetry, only while something is wrong (4 us)
        else:
            self._w_seen = None
            self._rotor_dead_s = [0.0, 0.0, 0.0]
        due = (
            self._loc_cmd_s >= LOC_CMD_CONFIRM_S - 1e-9
            or self._loc_att_s >= LOC_ATT_CONFIRM_S - 1e-9
        )
        if due and (self.failsafe.startswith("motor") or any(self._rotor_lost)):
            # A rotor far behind its command (ESC telemetry) is a lost actuator, not a lost
            # controller: a new controller cannot help, the motor failsafe (autopilot/
            # failsafe.py) reports it and lands. Wait for it instead of switching modes.
            return
        if self._loc_cmd_s >= LOC_CMD_CONFIRM_S - 1e-9:
            self._recover(
                meas,
                f"commands beyond reach (thrust {col:.3g} N, torque "
                f"{max(abs(float(x)) for x in tq):.3g} N m)",
            )
        elif self._loc_att_s >= LOC_ATT_CONFIRM_S - 1e-9:
            self._recover(meas, f"tilt {math.degrees(tilt):.0f} deg")

    def _watch_rotors(self) -> None:
        """While a loss of control is building up: is a rotor lost? (ESC telemetry.) A healthy
        motor commanded well above its speed speeds up; one that slows down instead for
        LOC_ROTOR_CONFIRM_S is lost, and stays so until it is seen speeding up toward its
        command again (the failsafe's own test, w < cmd / 2 for 0.3 s, takes a windmilling
        rotor a second or more)."""
        w = self.sim.truth().rotor_speed_rad_s
        prev = self._w_seen
        margin = 0.1 * self.p.max_rotor_speed_rad_s
        if prev is not None:
            for i in range(3):
                below = self.w_ref[i] - w[i] > margin
                if below and w[i] < prev[i]:
                    self._rotor_dead_s[i] += self.ts_s
                    if self._rotor_dead_s[i] >= LOC_ROTOR_CONFIRM_S - 1e-9:
                        self._rotor_lost[i] = True
                else:
                    self._rotor_dead_s[i] = 0.0
                    if below and w[i] > prev[i]:
                        self._rotor_lost[i] = False  # responding again
        self._w_seen = tuple(float(x) for x in w)

    def _recover(self, meas: Measurement, why: str) -> None:
        """Loss of control: say so (CRITICAL), replace the controller by its nominal design
        with adaptation off until disarmed, and hold level at the current height in ALTCTL
        (the sticks, if any, fly it from there; centred they hold level and height)."""
        self.loss_of_control_count += 1
        self._loc_since = self.time_s
        self._loc_cmd_s = self._loc_att_s = 0.0
        self._adapt_locked = True
        old = self.fc
        if not self.rebuild_controller():
            self.fc = old  # keep the running one (rebuild_controller already said why)
        h = float(meas.altitude_m)
        level = Setpoint((0.0, 0.0, float(meas.euler_rad[2])), h, None, None)
        self.fc.reset(meas, level)
        self.fc.freeze_adaptation(True)
        self.setpoint = level
        self.notify(
            CRITICAL,
            f"loss of control: {why}; {self.controller_name} reset to its nominal design, "
            "adaptation off, holding level in ALTCTL"[:200],
        )
        self.failsafe = "loss of control"
        if self.mode != md.ALTCTL:
            # not AUTO.LAND: its position hold asks up to MPC_TILTMAX_AIR at once to win back
            # the drift of the excursion, the opposite of calming a vehicle that just lost it
            self._enter_mode(md.ALTCTL)
        self._alt_sp = h

    def _mode_setpoint(self, est: Estimate) -> Setpoint:
        mode = self.mode
        if mode.name == "OFFBOARD" and self.offboard is not None:
            return self._offboard_setpoint(est)
        if self.navigator is not None and self.navigator.handles(mode):
            return self.navigator.setpoint(self)
        return self._manual_setpoint(
            est, hold_altitude=mode.name != "MANUAL" and mode.name != "STABILIZED"
        )

    def _manual_setpoint(self, est: Estimate, hold_altitude: bool) -> Setpoint:
        s = self.store.values
        m = self.manual
        fresh = m is not None and self.time_s - m.time_s <= s["COM_MANCTL_LOSS"]
        roll = pitch = yaw = 0.0
        throttle = 0.5
        if fresh:
            roll, pitch, yaw, throttle = m.roll, m.pitch, m.yaw, m.throttle
        tilt = math.radians(min(s["MPC_MAN_TILT"], s["MPC_TILTMAX_AIR"]))
        yaw_rate = yaw * math.radians(s["MPC_MAN_Y_MAX"])
        if hold_altitude:
            h = -est.position_ned_m[2]
            if self._alt_sp is None:
                self._alt_sp = h
            # throttle stick: centre holds, full deflection = MPC_Z_VEL_MAX (5 % dead band)
            stick = (throttle - 0.5) * 2.0
            if abs(stick) < 0.05:
                stick = 0.0
            # the target may lead the vehicle by at most 1 m: pushing down on the ground then
            # lowers the thrust (so the land detector sees it) without winding up
            self._alt_sp = min(
                max(self._alt_sp + stick * s["MPC_Z_VEL_MAX"] * self.ts_s, h - ALT_LEAD_M),
                h + ALT_LEAD_M,
            )
            if self.landed_state == ON_GROUND and stick <= 0.0:
                # landed with the stick not raised: stay down (low thrust) like PX4, instead
                # of hovering at zero height and confusing the land detector
                self._alt_sp = h - ALT_LEAD_M
            return Setpoint((roll * tilt, -pitch * tilt, 0.0), self._alt_sp, None, yaw_rate)
        self._alt_sp = None
        thrust = (throttle if fresh else 0.0) / s["MPC_THR_HOVER"] * self.hover_thrust_n
        return Setpoint(
            (roll * tilt, -pitch * tilt, 0.0), None, min(thrust, self.max_thrust_n), yaw_rate
        )

    def _offboard_setpoint(self, est: Estimate) -> Setpoint:
        s = self.store.values
        o = self.offboard
        lim = math.radians(s["MPC_TILTMAX_AIR"])
        yaw_max = math.radians(s["MPC_MAN_Y_MAX"])
        if o.attitude_given:
            phi, theta, psi = o.euler_rad
            yaw_rate = None
            # The yaw target moves at most MPC_MAN_Y_MAX (the short way), as PX4 limits yaw
            # rate (MC_YAWRATE_MAX): a heading step of tens of degrees (e.g. psi = 0 sent
            # while heading 54 deg) saturates the tail servo for a quarter second, and on the
            # paper preset that saturation tumbled the vehicle (roll -146 deg).
            prev = self._yaw_slew if self._yaw_slew is not None else float(est.euler_rad[2])
            step = yaw_max * self.ts_s
            d = math.remainder(float(psi) - prev, 2.0 * math.pi)
            psi = math.remainder(prev + min(max(d, -step), step), 2.0 * math.pi)
            self._yaw_slew = psi
        else:
            self._yaw_slew = None
            # rates only: integrate them into the attitude target (body ~ Euler rates near level)
            p, q, r = (0.0 if v is None else v for v in o.body_rates_rad_s)
            phi = self.setpoint.euler_rad[0] + p * self.ts_s
            theta = self.setpoint.euler_rad[1] + q * self.ts_s
            psi = 0.0
            yaw_rate = r
        if o.attitude_given and o.body_rates_rad_s[2] is not None:
            yaw_rate = o.body_rates_rad_s[2]
            self._yaw_slew = None
        if yaw_rate is not None:
            yaw_rate = min(max(yaw_rate, -yaw_max), yaw_max)
        phi = min(max(phi, -lim), lim)
        theta = min(max(theta, -lim), lim)
        if o.thrust is None:
            if self._alt_sp is None:
                self._alt_sp = -est.position_ned_m[2]
            return Setpoint((phi, theta, psi), self._alt_sp, None, yaw_rate)
        self._alt_sp = None
        thrust = o.thrust / s["MPC_THR_HOVER"] * self.hover_thrust_n
        return Setpoint((phi, theta, psi), None, min(thrust, self.max_thrust_n), yaw_rate)

    # -- slow logic (20 Hz) --------------------------------------------------------------------
    def slow_step(self, t_s: float) -> None:
        """Landed state, auto-disarm, offboard/manual loss, navigator tick."""
        self.time_s = t_s
        s = self.store.values
        est = self.est
        h = -est.position_ned_m[2]
        low = h < LANDED_ALT_M and abs(est.velocity_ned_m_s[2]) < LANDED_CLIMB_M_S
        pushing = self.armed and self.thrust_cmd_n > 0.9 * self.hover_thrust_n
        if low and not pushing:
            if self._ground_since is None:
                self._ground_since = t_s
        else:
            self._ground_since = None
        prev = self.landed_state
        if self._ground_since is not None:
            # low and idle: on the ground once that has lasted LANDED_CONFIRM_S
            if prev != ON_GROUND and (
                t_s - self._ground_since >= LANDED_CONFIRM_S or not self.armed
            ):
                self.landed_state = ON_GROUND
        elif prev == ON_GROUND:
            self.landed_state = TAKEOFF  # thrust up (or lifted): leaving the ground
        elif prev in (TAKEOFF, LANDED_UNDEFINED) and h >= 1.0:
            self.landed_state = IN_AIR
        if self.landed_state in (TAKEOFF, IN_AIR):
            self._took_off = True
        if prev != ON_GROUND and self.landed_state == ON_GROUND and self.armed:
            self.notify(INFO, "landed")
        if self.armed and self.landed_state == ON_GROUND:
            since = self._ground_since if self._ground_since is not None else t_s
            if self._took_off and s["COM_DISARM_LAND"] > 0 and t_s - since >= s["COM_DISARM_LAND"]:
                self._disarm("auto-disarmed after landing")
            elif (
                not self._took_off
                and s["COM_DISARM_PRFLT"] > 0
                and t_s - self._armed_at >= s["COM_DISARM_PRFLT"]
            ):
                self._disarm("auto-disarmed: no takeoff after arming")
        if est.position_valid != self._position_valid:
            self._position_valid = est.position_valid
            if est.position_valid:
                self.notify(INFO, "GPS position regained")
            else:
                self.notify(WARNING, "GPS position lost: horizontal estimate dead-reckons")
        if self.mode.name == "OFFBOARD" and self.armed:
            o = self.offboard
            if o is None or t_s - o.time_s > s["COM_OF_LOSS_T"]:
                self._offboard_lost()
        if self.navigator is not None:
            self.navigator.tick(self)

    def _offboard_lost(self) -> None:
        act = int(self.store["COM_OBL_ACT"])
        target = {1: md.AUTO_LOITER, 2: md.AUTO_LAND, 3: md.AUTO_RTL}.get(act, md.ALTCTL)
        if target.is_auto and (
            self.navigator is None
            or not self.navigator.handles(target)
            or self.navigator.can_enter(target, self) is not None
        ):
            target = md.ALTCTL
        self.failsafe = "offboard"
        self.notify(WARNING, f"failsafe: offboard setpoints lost, switching to {target.name}")
        self._enter_mode(target)

    # -- user requests -------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm now (empty = ready)."""
        s = self.store.values
        why: list[str] = []
        if self.fc is None:
            why.append(f"controller unavailable: {self.design_error or 'not designed'}")
        if not self.estimator.aligned:
            why.append("attitude estimate not ready")
        phi, theta, _ = self.est.euler_rad
        if max(abs(phi), abs(theta)) > math.radians(s["COM_ARM_TILT"]):
            why.append(f"tilt above COM_ARM_TILT {s['COM_ARM_TILT']:g} deg")
        remaining = self.battery_remaining()
        if remaining < s["BAT_ARM_MIN"]:
            why.append(f"battery {remaining * 100:.0f}% below BAT_ARM_MIN")
        needs_pos = self.mode.is_auto or self.mode.name == "POSCTL"
        if needs_pos and not self.est.position_valid:
            why.append(f"{self.mode.name} needs a GPS position")
        if self.mode.name == "OFFBOARD" and not self._offboard_fresh():
            why.append("no offboard setpoints")
        return why

    def battery_remaining(self) -> float:
        return float(self.sim.truth().battery_remaining)

    def arm(self, force: bool = False) -> Result:
        if self.armed:
            return Result(ACCEPTED)
        if self.fc is None:
            return Result(DENIED, f"arming refused: controller unavailable: {self.design_error}")
        if not force:
            why = self.prearm_failures()
            if why:
                return Result(DENIED, "arming refused: " + "; ".join(why))
            if self.landed_state != ON_GROUND:
                return Result(DENIED, "arming refused: not on the ground (force to override)")
        self.armed = True
        self._armed_at = self.time_s
        self._loc_since = self.time_s
        self._loc_cmd_s = self._loc_att_s = 0.0
        self._took_off = self.landed_state != ON_GROUND
        self._alt_sp = None
        e = self.est
        self.fc.reset(
            Measurement(
                e.euler_rad, e.omega_body_rad_s, -e.position_ned_m[2], -e.velocity_ned_m_s[2]
            )
        )
        self.notify(INFO, "armed" + (" (forced)" if force else ""))
        return Result(ACCEPTED)

    def disarm(self, force: bool = False) -> Result:
        if not self.armed:
            return Result(ACCEPTED)
        if self.landed_state != ON_GROUND and not force:
            return Result(DENIED, "disarm refused: in the air (force to override)")
        self._disarm("disarmed" + (" (forced)" if force else ""))
        return Result(ACCEPTED)

    def _disarm(self, text: str) -> None:
        self.armed = False
        self._rotor_lost = [False, False, False]
        self._took_off = False
        self._adapt_locked = False
        self.failsafe = ""
        self.notify(INFO, text)

    def _emergency_disarm(self, text: str) -> None:
        self.armed = False
        self._rotor_lost = [False, False, False]
        self._adapt_locked = False
        self.notify(CRITICAL, f"emergency disarm: {text}"[:200])

    def set_mode(self, mode: FlightMode) -> Result:
        """Request a mode change (from DO_SET_MODE, SET_MODE or a script)."""
        if mode == self.mode:
            return Result(ACCEPTED)
        if mode.name == "ACRO" or mode.name == "AUTO.READY":
            return Result(UNSUPPORTED, f"{mode.name} is not supported")
        nav = self.navigator
        if mode.is_auto or mode.name == "POSCTL":
            if nav is None or not nav.handles(mode):
                return Result(UNSUPPORTED, f"{mode.name} not available (no navigator)")
            why = nav.can_enter(mode, self)
            if why:
                return Result(DENIED, f"{mode.name} refused: {why}")
        if mode.name == "OFFBOARD" and not self._offboard_fresh():
            return Result(TEMPORARILY_REJECTED, "OFFBOARD refused: stream setpoints first")
        self.failsafe = ""  # the user took over
        self._enter_mode(mode)
        return Result(ACCEPTED)

    def _enter_mode(self, mode: FlightMode) -> None:
        self.mode = mode
        self._alt_sp = None
        self._yaw_slew = None
        if self.navigator is not None and self.navigator.handles(mode):
            self.navigator.enter(mode, self)
        self.notify(INFO, f"mode {mode.name}")

    def _offboard_fresh(self) -> bool:
        o = self.offboard
        return o is not None and self.time_s - o.time_s <= self.store["COM_OF_LOSS_T"]

    # -- inputs from the link ------------------------------------------------------------------
    def set_offboard_target(self, target: OffboardTarget) -> None:
        self.offboard = target

    def set_manual_input(self, m: ManualInput) -> None:
        self.manual = m


def _finite_measurement(m: Measurement) -> bool:
    vals = (*m.euler_rad, *m.omega_body_rad_s, m.altitude_m, m.climb_m_s)
    return all(math.isfinite(float(x)) for x in vals)


def _without_gps(s):
    """A copy of a sensor sample with the GPS reporting no fix (SIM_GPS_FAIL)."""
    from dataclasses import replace

    return replace(s, gps_fix=0, gps_satellites=0)
