"""Assembly: config -> links, router, services, simulation, vehicle, scheduler; and shutdown.

Order of one tick (all on the scheduler's simulated clock; ``autopilot/loop.py``):
  1. input from every link is dispatched to the services (between ticks);
  2. control every Ts: the SITL bridge (``autopilot/sim_io.py``) reads sensors, ESC telemetry
     and battery, ``vehicle.control_step`` estimates and controls, the bridge applies its
     ``Actuation`` to the plant;
  3. services' ``tick`` at 100 Hz (parameter streaming, command bookkeeping, missions ...);
  4. ``vehicle.slow_step`` at 20 Hz (landed state, auto-disarm, setpoint-loss failsafes);
  5. telemetry streams whenever one is due.

Hooks for the missions package (issue 5), in :meth:`Runtime._build_services`: append a
``MissionService`` to ``self.router.services``, set ``self.vehicle.navigator``, register
commands with ``self.commands.register(MAV_CMD_..., handler)`` and streams with
``self.telemetry.add_stream(...)``.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from autopilot.config import CONTROLLERS, Config
from autopilot.core import FlightMode, Severity
from autopilot.mavlink.codec import M
from autopilot.mavlink.link import Link, LinkError, open_link
from autopilot.mavlink.modes import custom_mode
from autopilot.mavlink.router import Router
from autopilot.mavlink.vocabulary import MAV_SEVERITY
from autopilot.parameters import ParamsError, ParamStore

if TYPE_CHECKING:
    from autopilot.mavlink.params import ParamService
    from autopilot.mavlink.tlog import TlogSet

# The simulator, the controller and the services import numba and compile/load kernels; they
# are imported after the links are up and a MAV_STATE_BOOT heartbeat is out, so a ground
# station sees the vehicle at once (start to first heartbeat, benchmarks/bench_sitl.py).

REALTIME_PRIORITY = 20  # SCHED_FIFO, below the kernel's own threaded IRQs (50)
PREARM_PERIOD_S = 1.0
SEVERITY_NAMES = ("EMERG", "ALERT", "CRIT", "ERROR", "WARN", "NOTICE", "INFO", "DEBUG")
LOG_LEVELS = (
    *(logging.CRITICAL,) * 3,
    logging.ERROR,
    logging.WARNING,
    logging.INFO,
    logging.INFO,
    logging.DEBUG,
)
"""The console's logging level of each Severity (syslog order, EMERG .. DEBUG)."""

console = logging.getLogger("autopilot")
"""The emulator's console: events, warnings, the start line and the run summary. The command
line (:func:`main_loop`) shows it on stdout, ``--quiet`` only from WARNING up; a program that
builds a :class:`Runtime` itself configures ``logging`` as it likes."""


class StartupError(RuntimeError):
    """The emulator cannot start (bad params file, port in use ...); message is for the user."""


class Runtime:
    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.links: list[Link] = []
        self.tlog: TlogSet | None = None
        self.params: ParamService | None = None  # None again once closed
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # -- build ---------------------------------------------------------------------------------
    def _build(self) -> None:
        cfg = self.cfg
        self.store = ParamStore()
        # The navigator's parameters (RTL_*, NAV_*, MPC_* ...) exist before a params file or
        # the config's [params] are applied, so they persist like every other parameter.
        from autopilot.navigation.params import register_params

        register_params(self.store)
        from autopilot.px4_params import register_params as register_px4_params

        register_px4_params(self.store)
        for name, value in cfg.initial_params:
            reason = self.store.check(name, value)
            if reason is not None:
                raise StartupError(f"config [params]: {reason}")
            self.store.values[name] = float(value)
        if cfg.controller != "fhybrid":
            self.store.values["CTL_TYPE"] = float(CONTROLLERS.index(cfg.controller))
        if cfg.params_path is not None:
            try:
                for w in self.store.load(cfg.params_path):
                    console.warning("warning: %s", w)
            except ParamsError as exc:
                raise StartupError(str(exc)) from None
        for spec in cfg.links():
            try:
                self.links.append(open_link(spec))
            except LinkError as exc:
                raise StartupError(str(exc)) from None
        if not self.links:
            raise StartupError("no links: give at least one --out, --listen or --serial")
        sysid = cfg.effective_sysid
        self._wall_epoch = time.time() - time.perf_counter()
        hook = None
        if cfg.log_dir is not None:
            from autopilot.mavlink.tlog import TlogSet

            try:
                tlog = self.tlog = TlogSet(cfg.log_dir, sysid, self._clock_us, self.links)
            except OSError as exc:
                raise StartupError(str(exc)) from None
            hook = tlog.write
        self.router: Router = Router(
            self.links, sysid, 1, frame_hook=hook, peer_timeout_s=cfg.peer_timeout_s
        )
        self.router.on_error = self._handler_error
        from autopilot.mavlink.signing import SigningError, load_key, setup_signing

        try:
            key = None if cfg.signing_key is None else load_key(cfg.signing_key)
            # always built: SETUP_SIGNING over a serial link can set a key later
            self.signing = setup_signing(
                self.router, key, self._clock_us, cfg.signing_key, log=console.error
            )
        except SigningError as exc:
            raise StartupError(str(exc)) from None
        self._boot_heartbeat()
        self._build_vehicle()
        self._build_services()
        self._build_scheduler()

    def _boot_heartbeat(self) -> None:
        """One HEARTBEAT with MAV_STATE_BOOT while the rest starts (as PX4 does while booting)."""
        self.router.send(
            M.MAVLink_heartbeat_message(
                15,
                12,
                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                custom_mode(FlightMode.STABILIZED),
                M.MAV_STATE_BOOT,
                3,
            )
        )

    def _build_vehicle(self) -> None:
        from autopilot.sim_io import SimBridge, SimSetupError, load_airframe, simulation

        cfg = self.cfg
        ts = 1.0 / self.store["CTL_RATE_HZ"]
        try:
            p = load_airframe(cfg.preset, cfg.sim_params_path, ts)
        except SimSetupError as exc:
            raise StartupError(str(exc)) from None
        from autopilot.vehicle import Vehicle

        self.sim = simulation(p, cfg.seed, bool(self.store["SIM_NOISE"]))
        self.bridge = SimBridge(self.sim, self.store, self.notify)
        self.vehicle = Vehicle(
            self.bridge.airframe,
            self.store,
            cfg.home,
            self.bridge.first,
            notify=self.notify,
            ts_s=ts,
        )
        self.bridge.attach(self.vehicle)
        if self.vehicle.fc is None:
            console.warning("warning: controller unavailable: %s", self.vehicle.design_error)
        # The simulator and FlightControl load their compiled kernels when built; the
        # estimator's loads at its first update (~10 ms from numba's cache). Do that on a
        # copy now, so that the first tick is on time and a --speedup max run's figure is
        # the loop's own.
        import copy

        v = self.vehicle
        copy.deepcopy(v.estimator).update(v.sensors, v.ts_s, True)

    def _build_services(self) -> None:
        from autopilot.mavlink.commands import CommandService, install_vehicle_commands
        from autopilot.mavlink.housekeeping import HousekeepingService
        from autopilot.mavlink.offboard import OffboardService
        from autopilot.mavlink.params import ParamService
        from autopilot.mavlink.telemetry import TelemetryService

        r = self.router
        self.commands = CommandService(r)
        self.params = ParamService(r, self.store, on_error=console.error)
        self.offboard = OffboardService(r, self.vehicle)
        self.housekeeping = HousekeepingService(r, lambda: int(self.vehicle.time_s * 1e9))
        self.telemetry = TelemetryService(
            r,
            self.vehicle,
            self.store,
            self.commands,
            load=lambda: self.scheduler.load(),
            # only unpaced runs are capped: at --speedup X rates scale with X as in PX4 SITL
            wall=(lambda: self.scheduler.wall()) if self.cfg.speedup is None else None,
            on_error=console.error,  # a failing stream goes to the console, as params do
        )
        install_vehicle_commands(self.commands, self.vehicle)
        # Parameter metadata (COMPONENT_METADATA + MAVLink FTP, as PX4 / QGC): before
        # housekeeping, which NAKs every FTP request that is not for the metadata files.
        from autopilot.mavlink.component_metadata import (
            MSG_ID_COMPONENT_METADATA,
            ComponentMetadataService,
        )

        self.metadata = ComponentMetadataService(
            r, lambda: self.store.defs, lambda: int(self.vehicle.time_s * 1000.0)
        )
        self.telemetry.builders[MSG_ID_COMPONENT_METADATA] = self.metadata.component_metadata
        r.services.extend(
            [
                self.signing,
                self.metadata,
                self.housekeeping,
                self.commands,
                self.params,
                self.offboard,
            ]
        )
        # -- missions engineer (issue 5): MissionService, navigator, more commands go here --
        from autopilot.mavlink.nav_commands import install as install_missions

        # Mission protocol timeouts and GCS link loss run on the wall clock (the peers do).
        self.navigator = install_missions(self.vehicle, r, self.commands, time.perf_counter)
        self.vehicle.navigator = self.navigator
        self.store.on_change("CTL_RATE_HZ", self._rate_changed)
        # -- px4 engineer (issue 14): flight logs, log download, IMU, failures, storage ... --
        from autopilot.mavlink.px4_services import install as install_px4

        self.px4 = install_px4(self)

    def _build_scheduler(self) -> None:
        from autopilot.loop import schedule_flight
        from autopilot.scheduler import Scheduler

        r = self.router
        s = Scheduler(
            self.sim.physics_dt_s,
            self.cfg.speedup,
            poll=lambda: r.poll(self.scheduler.time_s),
            fds=r.fileno_list,
        )
        self.scheduler = s
        self.control_task = schedule_flight(s, self.bridge, self.vehicle, services=r.tick)
        s.every(PREARM_PERIOD_S, self._prearm_announce, "prearm")
        s.add_dynamic(lambda: self.telemetry._next_any, self.telemetry.tick, "telemetry")
        self.px4.schedule(s)
        self._prearm_last: tuple[str, ...] = ()

    # -- events --------------------------------------------------------------------------------
    def log(self, text: str) -> None:
        """One line on the console, for the services the runtime hands it to: at ERROR or
        WARNING when it says so (``error: ...``, ``warning: ...``), else INFO."""
        level = (
            logging.ERROR
            if text.startswith("error")
            else logging.WARNING
            if text.startswith("warning")
            else logging.INFO
        )
        console.log(level, "%s", text)

    def notify(self, severity: Severity, text: str) -> None:
        """Tell every client (STATUSTEXT) and the console."""
        t = self.vehicle.time_s if hasattr(self, "vehicle") else 0.0
        console.log(LOG_LEVELS[severity], "[%9.3f] %-6s %s", t, SEVERITY_NAMES[severity], text)
        router = getattr(self, "router", None)  # None while starting
        if router is not None:
            router.statustext(MAV_SEVERITY[severity], text)
        if getattr(self, "px4", None) is not None:
            self.px4.statustext(MAV_SEVERITY[severity], text)

    def _handler_error(self, text: str) -> None:
        console.exception("error: %s", text)

    def _prearm_announce(self, t_s: float) -> None:
        why = tuple(self.vehicle.prearm_failures()) if not self.vehicle.armed else ()
        if why != self._prearm_last and why:
            self.notify(Severity.WARNING, "prearm: " + "; ".join(why))
        self._prearm_last = why

    def _rate_changed(self, name: str, value: float) -> None:
        ts = 1.0 / value
        from autopilot.scheduler import divides

        if not divides(self.scheduler.base_dt_s, ts):
            self.notify(
                Severity.NOTICE,
                f"CTL_RATE_HZ {value:g} needs a finer physics step: applies after restart",
            )
            return
        self.scheduler.set_period(self.control_task, ts)
        self.vehicle.ts_s = ts
        if self.vehicle.rebuild_controller():
            self.notify(Severity.INFO, f"control rate now {value:g} Hz")

    def _clock_us(self) -> int:
        return int((self._wall_epoch + time.perf_counter()) * 1e6)

    # -- run -----------------------------------------------------------------------------------
    def _request_realtime(self) -> None:
        """SCHED_FIFO for a paced loop: it sleeps most of each tick, so it cannot hog a core;
        never for ``--speedup max``, which would."""
        if self.cfg.speedup is None:
            console.warning("warning: --realtime ignored with --speedup max (it would hog a core)")
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
            console.info("real-time priority: SCHED_FIFO %d", REALTIME_PRIORITY)
        except (AttributeError, PermissionError, OSError) as exc:
            console.warning("warning: no real-time priority (%s); ticks may be late", exc)

    def run(self) -> None:
        cfg = self.cfg
        if cfg.realtime:
            self._request_realtime()
        # Everything built so far (numba, scipy, pymavlink's dialect: ~130 k objects) lives for
        # the whole run; a full GC pass over it costs ~30 ms, longer than ten 400 Hz ticks.
        # Freezing moves it out of the collector's sight; per-tick garbage stays collectable.
        gc.collect()
        gc.freeze()
        speed = "max" if cfg.speedup is None else f"{cfg.speedup:g}x"
        console.info(
            f"trirotor-sitl sysid {cfg.effective_sysid}, {self.vehicle.controller_name} at "
            f"{1 / self.vehicle.ts_s:g} Hz, physics {1 / self.sim.physics_dt_s:g} Hz, "
            f"speed {speed}; links: " + ", ".join(lk.name for lk in self.links)
        )
        self.scheduler.run(until_s=cfg.duration_s)
        if console.isEnabledFor(logging.INFO):
            console.info(self.summary())

    def summary(self) -> str:
        """One line of run statistics: simulated vs wall time, tick lateness, link counters."""
        st = self.scheduler.stats
        sim_s = self.scheduler.time_s
        rtf = sim_s / st.wall_s if st.wall_s > 0 else 0.0
        text = (
            f"ran {sim_s:.2f} sim-s in {st.wall_s:.2f} wall-s (real-time factor {rtf:.1f}), "
            f"{st.iterations} ticks, load {self.scheduler.load():.2f}"
        )
        late = st.lateness()
        if len(late):
            p50, p99 = np.percentile(late, [50, 99]) * 1e3
            text += (
                f"; control tick lateness ms p50 {p50:.3f} p99 {p99:.3f} "
                f"max {late.max() * 1e3:.3f} over {len(late)} ticks, "
                f"{st.overruns} re-anchors"
            )
        rx = self.router.rx_counters()
        text += f"; frames in {rx.frames}, dropped {rx.dropped}, out {self.router.stats.tx_frames}"
        return text

    def stop(self) -> None:
        if hasattr(self, "scheduler"):
            self.scheduler.stop()

    #: Set by PREFLIGHT_REBOOT_SHUTDOWN (issue 14): main_loop builds the vehicle again.
    reboot_requested = False

    def reboot(self) -> None:
        """End this run after the current tick and start a fresh one (a reboot)."""
        self.reboot_requested = True
        self.stop()

    def close(self) -> None:
        """Flush parameters and the tlog, close links. Safe to call twice."""
        if self.params is not None:
            self.params.close()  # waits for pending parameter writes (their echoes go out)
            self.params = None
        if getattr(self, "px4", None) is not None:
            self.px4.close()
        if getattr(self, "signing", None) is not None:
            self.signing.close()  # the vehicle's signing timestamp on disk (spec: at shutdown)
        if self.tlog is not None:
            self.tlog.close()
        for lk in self.links:
            with contextlib.suppress(OSError):  # a link that is already gone is closed enough
                lk.close()
        self.links = []


def configure_console(quiet: bool) -> None:
    """The command line's console: :data:`console` on stdout, one line per record, from INFO
    (``--quiet``: from WARNING)."""
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(logging.Formatter("%(message)s"))
    for old in list(console.handlers):
        console.removeHandler(old)
    console.addHandler(handler)
    console.setLevel(logging.WARNING if quiet else logging.INFO)
    console.propagate = False


def main_loop(cfg: Config) -> int:
    """Build, run until stopped, close. Returns the process exit code."""
    import signal

    configure_console(cfg.quiet)
    current: list[Runtime] = []
    stopped = False

    def on_signal(signum, frame):
        nonlocal stopped
        stopped = True
        if current:
            current[0].stop()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    while True:
        # A reboot (PREFLIGHT_REBOOT_SHUTDOWN) closes everything and builds it again from the
        # same configuration: parameters re-read from --params, fresh state, time from 0.
        try:
            rt = Runtime(cfg)
        except StartupError as exc:
            print(f"trirotor-sitl: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return 130  # Ctrl-C while starting: nothing to flush yet
        current[:] = [rt]
        try:
            if not stopped:
                rt.run()
        finally:
            rt.close()
        if stopped or not rt.reboot_requested:
            return 0
        console.info("rebooting")


__all__ = ["Path", "Runtime", "StartupError", "main_loop"]
