"""The PX4-contract features (issue 14) wired into the runtime in one place: flight logs
(ULog) and their download, the IMU streams, and the commands of this package.

``install(runtime)`` is called once the vehicle, the router, the command service and the
telemetry exist; it returns a :class:`Px4Services` that the runtime schedules, tells about
every STATUSTEXT and closes at shutdown.
"""

from __future__ import annotations

import math
from pathlib import Path

from autopilot import geofence
from autopilot.core import FlightMode, LandedState, Severity
from autopilot.flight_log import LOG_PERIOD_S, FlightLogger, default_log_dir
from autopilot.mavlink.codec import M
from autopilot.mavlink.commands import ACCEPTED, DENIED, FAILED, UNSUPPORTED, Command, Result
from autopilot.mavlink.log_files import LogFileService

SEA_LEVEL_PA = 101325.0
GEOFENCE_PERIOD_S = 0.1
FENCE, RALLY = 1, 2


class GeoStore:
    """Fence and rally items for the mission protocol (its ``geo`` hook) and the fence the
    monitor checks."""

    def __init__(self, home) -> None:
        self.home = home
        self.items: dict[int, tuple] = {FENCE: (), RALLY: ()}
        self.fence = geofence.Fence()

    def validate_item(self, item, mtype: int) -> int:
        return geofence.validate_item(item, mtype)

    def accept(self, mtype: int, items) -> tuple[int, int, str]:
        if mtype == RALLY:
            return geofence.ACCEPTED, -1, ""
        fence, result, seq, why = geofence.build_fence(items, self.home)
        if fence is None:
            return result, seq, why
        reason = fence.breach(0.0, 0.0, 0.0)
        if reason:
            return geofence.DENIED, -1, f"home would be {reason}"
        return geofence.ACCEPTED, -1, ""

    def rally_ned(self) -> list[tuple[float, float]]:
        """The rally points, north/east metres from home (RTL picks the nearest)."""
        out = []
        for it in self.items[RALLY]:
            n, e, _ = self.home.geodetic_to_ned(it.x * 1e-7, it.y * 1e-7, self.home.alt_amsl_m)
            out.append((n, e))
        return out

    def store(self, mtype: int, items) -> None:
        self.items[mtype] = tuple(items)
        if mtype == FENCE:
            fence, _, _, _ = geofence.build_fence(items, self.home)
            self.fence = fence if fence is not None else geofence.Fence()


class Px4Services:
    def __init__(self, rt) -> None:
        self.rt = rt
        v = rt.vehicle
        cfg = rt.cfg
        directory = (
            Path(cfg.log_dir) if cfg.log_dir is not None else default_log_dir(cfg.params_path)
        )
        self.log_dir = directory
        self.logger = FlightLogger(v, rt.store, directory, rt.sim.truth, log=rt.log)
        self.log_files = LogFileService(rt.router, self.finished_logs, self._can_erase)
        rt.router.services.append(self.log_files)
        tel = rt.telemetry
        tel.add_stream(M.MAVLINK_MSG_ID_HIGHRES_IMU, lambda: [self.highres_imu()], "TEL_IMU_HZ")
        tel.add_stream(M.MAVLINK_MSG_ID_SCALED_IMU, lambda: [self.scaled_imu()], "TEL_IMU_HZ")
        # while orbiting (DO_ORBIT), as PX4 streams it
        tel.add_stream(M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS, self.orbit_status, default_hz=5.0)
        from autopilot.failure_injection import FailureInjector

        self.failures = FailureInjector(rt.sim, rt.store, seed=cfg.seed)
        self.failures.install()
        rt.commands.register(M.MAV_CMD_INJECT_FAILURE, self._cmd_inject_failure)
        rt.commands.register(M.MAV_CMD_PREFLIGHT_STORAGE, self._cmd_storage)
        rt.commands.register(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, self._cmd_reboot)
        # OFFBOARD by position / velocity / acceleration
        from autopilot.mavlink.offboard_position import PositionTargetService
        from autopilot.offboard_position import OffboardGuidance

        self.offboard_guidance = OffboardGuidance(rt.store.get)
        rt.store.on_change("MPC_", lambda n, val: self.offboard_guidance.params_changed())
        v.offboard_position = self.offboard_guidance
        self.position_targets = PositionTargetService(rt.router, v)
        rt.router.services.append(self.position_targets)
        # geofence and rally points through the mission protocol
        self.geo = GeoStore(v.home)
        for svc in rt.router.services:
            proto = getattr(svc, "protocol", None)
            if proto is not None and hasattr(proto, "geo"):
                proto.geo = self.geo
        self._breach = ""
        nav = getattr(getattr(rt, "navigator", None), "nav", None)
        if nav is not None:
            nav.rally_points = self.geo.rally_ned

    # -- runtime hooks -------------------------------------------------------------------------
    def schedule(self, scheduler) -> None:
        scheduler.every(LOG_PERIOD_S, self.logger.tick, "ulog")
        scheduler.every(GEOFENCE_PERIOD_S, self.geofence_tick, "geofence")

    # -- geofence ------------------------------------------------------------------------------
    def geofence_tick(self, t_s: float) -> None:
        """Breach detection on the estimate (what the vehicle knows), in the air only; the
        action (GF_ACTION) once per breach, again after the vehicle was back inside."""
        v = self.rt.vehicle
        s = self.rt.store.values
        if not v.armed or v.landed_state != LandedState.IN_AIR:
            self._breach = ""
            return
        n, e, d = (float(c) for c in v.est.position_ned_m)
        why = self.geo.fence.breach(n, e, -d, s["GF_MAX_HOR_DIST"], s["GF_MAX_VER_DIST"])
        if not why:
            self._breach = ""
            return
        if self._breach:
            return
        self._breach = why
        act = int(s["GF_ACTION"])
        if act == 0:
            return
        target = {2: FlightMode.AUTO_LOITER, 3: FlightMode.AUTO_RTL, 5: FlightMode.AUTO_LAND}
        name = {1: "warning only", 2: "holding", 3: "returning", 4: "terminating", 5: "landing"}
        self.rt.notify(Severity.CRITICAL, f"Geofence breached: {why}; {name[act]}")
        if act == 4:
            v.disarm(force=True)
        elif act in target and v.mode != target[act]:
            res = v.set_mode(target[act])
            if not res.ok:
                self.rt.notify(Severity.CRITICAL, f"geofence action refused: {res.text}")
                if act != 5:
                    v.set_mode(FlightMode.AUTO_LAND)

    def statustext(self, severity: int, text: str) -> None:
        self.logger.statustext(severity, text)

    def close(self) -> None:
        self.logger.close()

    # -- commands ------------------------------------------------------------------------------
    def _cmd_inject_failure(self, cmd: Command, peer) -> Result:
        vals = [cmd.p(i) for i in (1, 2, 3)]
        if not cmd.given(1) or not cmd.given(2):
            return Result(DENIED, text="INJECT_FAILURE: param1 (unit) and param2 (type) needed")
        inst = vals[2] if cmd.given(3) else 0.0
        if any(v != int(v) for v in (vals[0], vals[1], inst)):
            return Result(DENIED, text="INJECT_FAILURE: unit, type and instance are whole numbers")
        result, text = self.failures.inject(int(vals[0]), int(vals[1]), int(inst))
        if result == 0:
            self.rt.notify(Severity.WARNING, text)  # every client and the log see it
            return Result(result)
        return Result(result, text=text)

    def _cmd_reboot(self, cmd: Command, peer) -> Result:
        """PREFLIGHT_REBOOT_SHUTDOWN as PX4 answers it: p1 0 nothing for the autopilot
        (ACCEPTED), 1 reboot, 2 shutdown (the process exits, as PX4 SITL does), 3 reboot into
        the bootloader (UNSUPPORTED: none in SITL); 1-3 DENIED while armed; p2 1-3 asks an
        onboard computer, which this vehicle has not (UNSUPPORTED)."""
        p1 = cmd.whole(1, 0, 3) if cmd.given(1) else 0
        if p1 is None:
            return Result(DENIED, text=f"reboot/shutdown: param1 {cmd.p(1):g} is not 0..3")
        if p1 == 0:
            if cmd.given(2) and cmd.p(2) in (1.0, 2.0, 3.0):
                return Result(UNSUPPORTED, text="reboot/shutdown: no onboard computer")
            return Result(ACCEPTED)
        if p1 == 3:
            return Result(UNSUPPORTED, text="reboot to bootloader: no bootloader in SITL")
        if self.rt.vehicle.armed:
            what = "reboot" if p1 == 1 else "shutdown"
            return Result(DENIED, text=f"{what} refused: disarm first")
        if p1 == 1:
            self.rt.notify(Severity.WARNING, "Rebooting")
            self.rt.reboot()
        else:
            self.rt.notify(Severity.WARNING, "Shutting down")
            self.rt.stop()
        return Result(ACCEPTED)

    def _cmd_storage(self, cmd: Command, peer) -> Result:
        """PREFLIGHT_STORAGE p1: 0 read the --params file again, 1 write it now, 2 / 4 reset
        every parameter to its default (and write), 3 (sensor calibration) has nothing to
        reset here. p2 (mission storage) is ignored as PX4 does: missions are kept in memory."""
        store = self.rt.store
        if not cmd.given(1) or cmd.p(1) not in (0.0, 1.0, 2.0, 3.0, 4.0):
            return Result(
                DENIED,
                text="PREFLIGHT_STORAGE: param1 must be 0 (read), 1 (write), "
                "2 or 4 (reset to defaults)",
            )
        action = int(cmd.p(1))
        if action == 3:
            return Result(UNSUPPORTED, text="PREFLIGHT_STORAGE: no sensor calibration to reset")
        if action != 1 and self.rt.vehicle.armed:
            return Result(DENIED, text="parameters cannot be reloaded or reset while armed")
        path = store.path
        if action in (0, 1) and path is None:
            return Result(
                DENIED, text="PREFLIGHT_STORAGE: no --params FILE, parameters live in memory"
            )
        from autopilot.parameters import ParamsError, ParamStore

        if action == 1:
            try:
                store.save()
            except (OSError, ParamsError) as exc:
                return Result(FAILED, text=f"parameters not saved: {exc}"[:150])
            return Result(ACCEPTED, text=f"parameters written to {path}"[:150])
        if action == 0:
            fresh = ParamStore(defs=store.defs)
            try:
                warnings = fresh.load(path)
            except ParamsError as exc:
                return Result(FAILED, text=f"parameters not read: {exc}"[:150])
            target = fresh.values
            for w in warnings:
                self.rt.log(f"warning: {w}")
        else:
            target = {d.name: d.default for d in store.defs}
        refused = []
        changed = []
        for d in store.defs:
            new = target[d.name]
            if store.values[d.name] == new:
                continue
            reason = store.set(d.name, new)
            if reason is None:
                changed.append(d.name)
            else:
                refused.append(reason)
        try:
            if action != 0:
                store.save()
        except (OSError, ParamsError) as exc:
            return Result(FAILED, text=f"parameters not saved: {exc}"[:150])
        for name in changed:  # every client's cache follows (as after a PARAM_SET)
            i = store.index_of(name)
            self.rt.router.send(
                M.MAVLink_param_value_message(
                    name.encode(), store.values[name], M.MAV_PARAM_TYPE_REAL32, len(store), i
                )
            )
        what = ("read from " + str(path), "written to " + str(path), "reset to defaults")[
            min(action, 2)
        ]
        text = f"parameters {what}" + (f" ({len(changed)} changed)" if action != 1 else "")
        if refused:
            return Result(FAILED, text=f"{text}; refused: " + "; ".join(refused)[:100])
        return Result(ACCEPTED, text=text[:150])

    # -- logs ----------------------------------------------------------------------------------
    def finished_logs(self) -> list[Path]:
        """Every ULog in the log folder (this run's and earlier ones), oldest first; the one
        being written is left out."""
        if not self.log_dir.is_dir():
            return []
        cur = self.logger.current
        return sorted(p for p in self.log_dir.glob("*/*.ulg") if p != cur)

    def _can_erase(self) -> str | None:
        return "a flight log is being written (disarm first)" if self.logger.current else None

    # -- orbit ---------------------------------------------------------------------------------
    def orbit_status(self) -> list:
        """ORBIT_EXECUTION_STATUS of the circle being flown (nothing when not orbiting):
        signed radius, centre in degE7, altitude AMSL (frame GLOBAL)."""
        nav = getattr(getattr(self.rt, "navigator", None), "nav", None)
        o = nav.current_orbit if nav is not None else None
        if o is None:
            return []
        home = self.rt.vehicle.home
        lat, lon, alt = home.ned_to_geodetic(o.north_m, o.east_m, -o.alt_m)
        return [
            M.MAVLink_orbit_execution_status_message(
                self._boot_us(),
                o.radius_m,
                M.MAV_FRAME_GLOBAL,
                round(lat * 1e7),
                round(lon * 1e7),
                alt,
            )
        ]

    # -- IMU -----------------------------------------------------------------------------------
    def _boot_us(self) -> int:
        return int(self.rt.vehicle.time_s * 1e6)

    def highres_imu(self) -> M.MAVLink_highres_imu_message:
        """The simulated sensors as the estimator reads them (after any injected fault)."""
        s = self.rt.vehicle.sensors
        a, g, m = s.accel_m_s2, s.gyro_rad_s, s.mag_gauss
        return M.MAVLink_highres_imu_message(
            self._boot_us(),
            *(_f(x) for x in a),
            *(_f(x) for x in g),
            *(_f(x) for x in m),
            _f(s.baro_pressure_pa / 100.0),
            0.0,
            _f(s.baro_alt_m),
            25.0,
            0x1FFF & ~0x0400,  # every field but differential pressure
            0,
        )

    def scaled_imu(self) -> M.MAVLink_scaled_imu_message:
        s = self.rt.vehicle.sensors
        a, g, m = s.accel_m_s2, s.gyro_rad_s, s.mag_gauss
        mg = 1000.0 / 9.80665
        return M.MAVLink_scaled_imu_message(
            int(self.rt.vehicle.time_s * 1e3) & 0xFFFFFFFF,
            *(_i16(x * mg) for x in a),
            *(_i16(x * 1000.0) for x in g),
            *(_i16(x * 1000.0) for x in m),
            2500,  # 25.00 degC
        )


def _f(x: float) -> float:
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _i16(x: float) -> int:
    x = float(x)
    if not math.isfinite(x):
        return 0
    return max(-32767, min(32767, round(x)))


def install(rt) -> Px4Services:
    return Px4Services(rt)
