"""One companion session over a real link: connect, ask for telemetry, then either monitor
(observer only; sends nothing but HEARTBEAT and stream requests) or control (arm, take off,
fly the mission with SET_ATTITUDE_TARGET, land, disarm, put the parameters back) in the
autopilot's own way, its dialect (mavobs.companion.dialects, chosen from the HEARTBEAT's
autopilot field): ArduCopter's GUIDED / GUIDED_NOGPS, or PX4's OFFBOARD.

Faults: telemetry stale beyond ``stale_s`` (wall clock) while controlling -> say so (no
setpoint goes out without telemetry, so the autopilot's own timeout acts: ArduCopter's
GUID_TIMEOUT levels it, PX4 leaves OFFBOARD after COM_OF_LOSS_T); nothing at all
for ``link_timeout_s`` -> :class:`LinkError` (one line, exit code 3; flying, LAND is sent once
unacknowledged and the parameters left changed are named); observer faults are the loop's
(:mod:`.loop`); the vehicle farther than ``max_track_error_m`` from the reference -> control
lost, a flight fault; Ctrl-C (or SIGTERM / SIGHUP, :func:`terminate_as_interrupt`) while flying
lands and disarms before returning, done when a HEARTBEAT sent after the landing began says
disarmed (on the ground, ArduCopter's own LAND disarm is waited for first).

Someone else's decisions: an armed vehicle is refused before anything is written; while we fly,
a HEARTBEAT out of our mode (GUIDED/GUIDED_NOGPS; OFFBOARD, or on the way there HOLD and
TAKEOFF) or disarmed (after one showed it armed in our mode) is a take-over: setpoints stop at once, nothing is commanded, parameters are restored, exit
EXIT_TAKEN_OVER. An autopilot that signs while we have no key is named as such.
"""

from __future__ import annotations

import os

import numpy as np

from mavobs.companion.arming import Readiness
from mavobs.companion.clock import Clock
from mavobs.companion.dialects import Dialect, dialect_for
from mavobs.companion.flight import HELD_US, Flight
from mavobs.companion.gust import Gusts
from mavobs.companion.health import Health
from mavobs.companion.log import CsvLog
from mavobs.companion.loop import CompanionLoop, LoopConfig
from mavobs.companion.mission import MissionRunner, parse_mission
from mavobs.companion.monitor import monitor
from mavobs.companion.options import SessionOptions, SessionResult
from mavobs.companion.pairing import PairWait
from mavobs.companion.params import Parameters
from mavobs.companion.publish import EstimatePublisher, SetpointStream
from mavobs.companion.report import Console, RateMeter, status_text
# re-exported: the CLI commands import these from here
from mavobs.companion.signals import TakenOver, Terminated, terminate_as_interrupt  # noqa: F401
from mavobs.companion.streams import SETUP_HZ, TelemetryStreams
from mavobs.companion.watch import AutopilotWatch
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq
from mavobs.mavlink.link import Link, LinkError, open_link_retrying
from mavobs.mavlink.measurement import MeasurementBuilder
from mavobs.mavlink.setpoint import SetpointLimits
from mavobs.model.mixing import ARDUCOPTER_THST_EXPO

#: exit code of a flight that ended in a fault (ground contact while airborne, control given up)
EXIT_FLIGHT_FAULT = 4
#: exit code when someone else took the vehicle over mid-flight (a pilot's or GCS's mode
#: change out of our mode, an autopilot's failsafe leaving it, or a disarm): control stopped, the vehicle left as it is
EXIT_TAKEN_OVER = 5


class Session:
    """One session with an autopilot, composed of its parts (mavobs.companion: streams,
    health, watch, params, gust, publish, pairing, flight, monitor), given what each needs;
    it keeps the receive pump (:meth:`pump_once`, :meth:`pump_until`) that every wait is a
    condition on, and is the facade the dialects and arming drive. ``clock``: the wall clock
    every part reads (time.monotonic unless given)."""

    def __init__(self, opts: SessionOptions, console: Console | None = None, link: Link | None = None,
                 clock: Clock | None = None):
        from mavobs.controllers import make_controller
        from mavobs.model.params import load_vehicle
        from mavobs.observers import make_observer

        self.opts = opts
        #: the wall clock every part reads (time.monotonic unless given)
        self.clock = clock or Clock()
        self.console = console or Console(quiet=opts.quiet)
        self.signing_key = None
        if opts.require_signed and not opts.signing_key:
            raise UserError("--require-signed needs --signing-key FILE")
        if opts.signing_key:
            from mavobs.mavlink.signing import load_key
            self.signing_key = load_key(opts.signing_key)   # bad file: one line, before anything
        self.vehicle = load_vehicle(opts.vehicle)
        from mavobs.controllers import flight_gains
        from mavobs.observers import flight_config

        # a flight uses the <name>_flight configs where the paper's gains cannot reject an
        # unmodelled force (configs/controllers/smc_flight.toml, configs/observers/*_flight.toml)
        self.observer_config = (opts.observer_config if opts.observer_config is not None
                                else flight_config(opts.observer))
        self.gains = opts.gains if opts.gains is not None else flight_gains(opts.controller)
        self.observer = make_observer(opts.observer, self.vehicle, mask=opts.mask,
                                      config=self.observer_config)
        self.controller = make_controller(opts.controller, self.vehicle, self.gains) if opts.control else None
        self.phases = parse_mission(opts.mission) if opts.control else []
        try:
            self.loop_cfg = LoopConfig(rate_hz=opts.rate_hz, inputs=opts.inputs,
                                       thrust_expo=(ARDUCOPTER_THST_EXPO if opts.thrust_expo is None
                                                    else opts.thrust_expo),
                                       limits=SetpointLimits(), rate_ff=opts.rate_ff,
                                       max_track_error_m=opts.max_track_error_m)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        tel = opts.telemetry_hz or max(100.0, 2.0 * opts.rate_hz)
        self.telemetry_hz = tel
        self.link = link
        self.result = SessionResult()
        self._t_wall0 = self.clock.now_s()
        self.meas_rate = RateMeter()
        self.sp_rate = RateMeter()
        self.phase_name = "connecting"
        self.gusts = Gusts(opts.gust_n, opts.gust_windows, opts.gust_lead_s, self.event)
        self.publisher = EstimatePublisher(opts.publish)
        self.streams = TelemetryStreams(tel, opts.control, self.event, self._signing_hint)
        self.health = Health(self.clock, self.streams, self.event, opts.stale_s, opts.link_timeout_s,
                             monitor=not opts.control)
        self.params = Parameters(self.dispatch, self.event)
        #: the autopilot's family (ArduCopter GUIDED, PX4 OFFBOARD): from its first HEARTBEAT
        self.dialect: Dialect | None = None
        #: the setpoints sent, counted since control started
        self.setpoints = SetpointStream(self.clock)
        self.log: CsvLog | None = None
        self.loop: CompanionLoop | None = None
        #: the autopilot's state from its HEARTBEATs, and the take-over watch while we fly
        self.watch = AutopilotWatch()
        #: what the autopilot says of its readiness to arm (SYS_STATUS, EKF_STATUS_REPORT,
        #: PreArm texts)
        self.readiness = Readiness(position=not opts.nogps)
        #: the ATTITUDE the builder holds for its position
        self.pairing = PairWait()
        self.taken_over: str | None = None
        self.interrupted = False
        self.terminated = False
        #: for a peer we started ourselves (mavobs demo's emulator): a callable that says
        #: whether it still runs, asked once the link has been quiet for PEER_CHECK_S, so a
        #: dead emulator is named at once instead of after link_timeout_s
        self.peer_alive = None
        self.term_signal = 15          # the signal that terminated us (SIGTERM or SIGHUP)
        self.flight_faults: list[str] = []
        #: the flight phases of control mode
        self.flight = Flight(self)

    # -- events ---------------------------------------------------------------------------
    def event(self, text: str) -> None:
        self.result.events.append(text)
        if os.environ.get("MAVOBS_DEBUG_TIMES"):
            m = self.loop.last_meas if self.loop is not None else None
            text = f"[wall {self.clock.now_s() - self._t_wall0:6.2f} s, ap " \
                   f"{m.t_us * 1e-6 if m is not None else float('nan'):7.2f} s] {text}"
        self.console.event(text)

    def on_phase(self, phase) -> None:
        if phase is None:
            return
        t = self.loop.last_meas.t_us * 1e-6 if self.loop.last_meas else float("nan")
        self.result.phases.append((phase.kind, t))
        self.phase_name = phase.kind
        self.event(f"mission phase {phase.kind} ({phase.spec}) at t={t:.2f} s")
        want = bool(phase.gust)
        if want != self.gusts.on:
            self.gusts.set(self.link, want)

    @property
    def _gust_window(self):
        """The scheduled gust window the mission was aligned to, (start_s, duration_s), or None."""
        return self.gusts.window

    # -- message pump ---------------------------------------------------------------------
    def dispatch(self, msg) -> None:
        w = self.clock.now_s()
        self.health.on_message(w)
        t = msg.get_type()
        if t in ("SYS_STATUS", "EKF_STATUS_REPORT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "STATUSTEXT") \
                and msg.get_srcSystem() == self.link.target_system:
            self.readiness.feed(msg)
        if t == "HEARTBEAT" and self.link.is_autopilot(msg) and msg.get_srcSystem() == self.link.target_system:
            self._on_autopilot_heartbeat(msg)
        elif t == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "ignore")
            self.event(f"autopilot says: {text.strip()}")
            if (self.watch.state == "armed" and self.dialect is not None and self.dialect.is_disarm_text(text)
                    and msg.get_srcSystem() == self.link.target_system):
                self.watch.on_disarm_text(self.loop)
        loop = self.loop
        n_before = loop.stats.measurements
        paired = loop.builder.stats.paired
        self._after_feed(loop.feed(msg), n_before)
        self.pairing.update(loop.builder.pending_t_us,
                            loop.builder.stats.paired != paired
                            and t in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"), w)

    def _after_feed(self, sp, n_before: int) -> None:
        """What follows a message the loop took (``sp``: its answer, if any): a new
        measurement is counted, watched and published, the setpoint sent."""
        loop = self.loop
        if loop.stats.measurements != n_before:
            self.health.on_measurement()
            self.streams.on_segment(self.link, loop.last_meas.segment, loop.last_meas.t_us)
            self.meas_rate.add(loop.last_meas.t_us * 1e-6)
            self.streams.rate_watchdog(self.link, loop.last_meas, loop.controlling)
            self.publisher.publish(self.link, loop)
        if sp is not None:
            self._check_stream_gap()
            self.setpoints.send(self.link, sp)
            self.sp_rate.add(sp.time_boot_ms * 1e-3)

    def _check_stream_gap(self) -> None:
        """In our control mode, a setpoint after a silence longer than the dialect's
        stream_loss_s is not sent (:meth:`AutopilotWatch.stream_lost`)."""
        d = self.dialect
        limit = None if d is None else d.stream_loss_s
        if limit is None or self.watch.state != "armed" or self.ap_mode not in d.control_modes:
            return
        silent = self.setpoints.silent_s()
        if silent is not None and silent > limit:
            self.watch.stream_lost(self.loop, silent, d)

    def streamed_n(self) -> int:
        """Setpoints sent since control started."""
        return self.setpoints.n

    def streamed_s(self) -> float:
        """How long setpoints have streamed since control started (SetpointStream.streamed_s)."""
        return self.setpoints.streamed_s()

    def _on_autopilot_heartbeat(self, msg) -> None:
        self.watch.on_heartbeat(msg, self.loop, self.dialect, self.setpoints.silent_s())

    @property
    def ap_armed(self) -> bool:
        """The autopilot's armed flag, from its last HEARTBEAT."""
        return self.watch.armed

    @property
    def ap_mode(self):
        """The autopilot's mode name, from its last HEARTBEAT."""
        return self.watch.mode

    @property
    def _hb_count(self) -> int:
        """The autopilot's HEARTBEATs seen so far."""
        return self.watch.hb_count

    @property
    def ap_signs(self) -> bool:
        """A HEARTBEAT signed by the autopilot was seen."""
        return self.watch.signs

    def _armed_since(self, hb_count: int, wait_s: float) -> bool:
        """A HEARTBEAT sent after ``hb_count`` of them reports the vehicle armed, waiting up to
        ``wait_s`` wall seconds for one (they come at 1 Hz)."""
        try:
            self.pump_until(lambda: self._hb_count > hb_count and self.ap_armed, wait_s,
                            "an armed HEARTBEAT")
        except UserError:
            return False
        return True

    def _disarmed_since(self, hb_count: int) -> bool:
        """A HEARTBEAT sent after ``hb_count`` of them reports the vehicle disarmed."""
        return self.watch.disarmed_since(hb_count)

    def _signing_hint(self) -> str | None:
        if self.ap_signs and not self.link.signed:
            return ("the autopilot signs its messages and ignores unsigned requests: give "
                    "--signing-key FILE (its key)")
        return None

    def pump_once(self, timeout_s: float = 0.05) -> None:
        link = self.link
        link.tick()
        try:
            msg = link.recv(timeout_s=timeout_s)
            if msg is not None:
                self.dispatch(msg)
                # drain what is already there without waiting; an ATTITUDE held for the
                # position of its instant (ArduCopter 4.x sends it after) waits PAIR_WAIT_S
                for _ in range(200):
                    msg = link.recv(self.pairing.remaining_s(self.clock))
                    if msg is None:
                        break
                    self.dispatch(msg)
                if self.loop.builder.pending:      # its position was lost: answer without it
                    n_before = self.loop.stats.measurements
                    self._after_feed(self.loop.flush(), n_before)
                    self.pairing.held = None
        except LinkError:
            # the port itself died (a serial device unplugged, its pty closed): as after a
            # silent link, nothing we ask can be answered (LAND is sent once, blind)
            self.health.link_lost = True
            raise
        self.health.check(self.link, self.loop.controlling,
                          self.dialect.hold_text if self.dialect is not None else "?", self.peer_alive)
        if self.log is not None:
            self.log.tick()
        if self.flight.mission_held and self.loop.controlling and self.loop.paused_until_us != HELD_US:
            self.loop.paused_until_us = HELD_US      # a link pause meanwhile ended it early
        self.console.status(lambda: status_text(self.loop, self.meas_rate, self.sp_rate, self.phase_name))

    def pump_until(self, cond, wall_timeout_s: float, what: str) -> None:
        deadline = self.clock.now_s() + wall_timeout_s
        while not cond():
            if self.clock.now_s() > deadline:
                raise UserError(f"timed out after {wall_timeout_s:g} s waiting for {what}")
            self.pump_once()

    # -- the session --------------------------------------------------------------------
    def run(self) -> SessionResult:
        opts = self.opts
        own_link = self.link is None
        try:
            if own_link:
                # a companion often boots before its autopilot: a refused TCP connection or
                # an absent serial device is tried again until --heartbeat-timeout
                self.link = open_link_retrying(opts.url, opts.heartbeat_timeout_s, say=self.event,
                                               baud=opts.baud, source_system=opts.source_system,
                                               source_component=opts.source_component)
            if self.signing_key is not None and not self.link.signed:
                from mavobs.mavlink.signing import TimestampStore
                self.link.enable_signing(self.signing_key, TimestampStore(opts.signing_key),
                                         require_signed=opts.require_signed)
                self.event("MAVLink 2 signing on: everything sent is signed"
                           + ("; unsigned telemetry is dropped" if opts.require_signed else ""))
            if opts.tlog:
                self.link.start_tlog(opts.tlog)
            self.prepare()
            if self.log is not None:
                self.log.link = self.link
            self.phase_name = "waiting"
            hb = self.link.wait_heartbeat(timeout_s=opts.heartbeat_timeout_s)
            self.loop.builder = MeasurementBuilder(sysid=self.link.target_system,
                                                   compid=self.link.target_component,
                                                   gap_s=max(0.25, 20.0 / self.telemetry_hz),
                                                   hold="auto")
            self.event(f"autopilot {self.link.target_system}/{self.link.target_component} on "
                       f"{opts.url} (type {hb.type}, autopilot {hb.autopilot}, mode "
                       f"{rq.mode_name(hb)}, {'armed' if rq.is_armed(hb) else 'disarmed'})")
            self._on_autopilot_heartbeat(hb)
            self.dialect = dialect_for(hb, nogps=opts.nogps)
            if rq.is_px4(hb):
                # no EKF_STATUS_REPORT from PX4: its SYS_STATUS pre-arm bit and texts say it all
                self.readiness.position = False
            if opts.control:
                self.dialect.refuse(opts)
                self._refuse_if_armed()
                self.params.check_signing(self.link, self.dialect.probe_param, self._signing_hint())
            self.streams.request(self.link, SETUP_HZ if opts.control else None, on_other=self.dispatch)
            self._wait_position()
            self._servo_frame()
            if opts.control:
                self.flight.control()
            else:
                self._monitor()
            self.result.exit_code = (128 + self.term_signal if self.terminated else
                                     130 if self.interrupted else
                                     EXIT_TAKEN_OVER if self.taken_over else
                                     EXIT_FLIGHT_FAULT if self.flight_faults else 0)
        finally:
            self._finish(own_link)
        return self.result

    def _refuse_if_armed(self) -> None:
        """Control mode takes off from the ground: an armed vehicle (flying, or armed by
        someone else) is refused before anything is written or commanded."""
        if self.ap_armed:
            raise UserError(f"the vehicle is already armed (mode {self.ap_mode}): mavobs --arm "
                            "takes off from the ground and sends nothing to an armed vehicle; "
                            "land and disarm it first")

    def prepare(self) -> None:
        """Build the loop and compile the observer and controller kernels (idempotent); call it
        before starting a lock-stepped autopilot so nothing waits on a compiler."""
        if self.loop is None:
            self._build_loop()
            self.loop.warm_up()

    def _build_loop(self) -> None:
        opts = self.opts
        if opts.log:
            self.log = CsvLog(opts.log, self.observer.mask, self.link)
        self.loop = CompanionLoop(self.observer, self.vehicle, controller=self.controller,
                                  mission=MissionRunner(self.phases) if opts.control else None,
                                  config=self.loop_cfg, log=self.log, on_event=self.event,
                                  on_phase=self.on_phase)

    def _wait_position(self) -> None:
        """Wait for every measured channel (a real ArduCopter sends no position until its
        EKF has an origin, which can take a minute)."""
        said = False
        deadline = self.clock.now_s() + max(self.opts.heartbeat_timeout_s, 120.0)
        mask = self.observer.mask
        while True:
            m = self.loop.last_meas
            if m is not None and np.all(m.have[mask]):
                return
            if not said and m is not None and self.clock.now_s() > deadline - 115.0:
                self.event("waiting for position telemetry (LOCAL_POSITION_NED or "
                           "GLOBAL_POSITION_INT): the autopilot's EKF may still be getting its origin")
                said = True
            if self.clock.now_s() > deadline:
                hint = self._signing_hint()
                raise LinkError(f"no position telemetry from {self.opts.url}: the observer needs "
                                "LOCAL_POSITION_NED or GLOBAL_POSITION_INT"
                                + (f" ({hint})" if hint else ""))
            self.pump_once()

    # -- monitor --------------------------------------------------------------------------
    def _monitor(self) -> None:
        self.phase_name = "monitor"
        exc = monitor(self.pump_once, self.clock, self.streams, self.health, self.loop, self.event,
                      self.opts.observer, self.opts.duration_s)
        if exc is not None:
            self.terminated = isinstance(exc, Terminated)
            self.interrupted = not self.terminated      # exit 130, as README's exit codes say
            if self.terminated:
                self.term_signal = exc.signum
            self.event(f"terminated ({exc.name}): monitor stopped" if self.terminated
                       else "interrupted: monitor stopped")

    # -- control ---------------------------------------------------------------------------
    def _param(self, name: str) -> float | None:
        return self.params.read(self.link, name)

    def _servo_frame(self) -> None:
        """SERVO_OUTPUT_RAW's rotor layout, said once: from FRAME_CLASS/FRAME_TYPE (``frame``
        "auto", the default in control mode), the given layout, or the vehicle file's (the
        default in monitor mode: a parameter read is a message the monitor would not send)."""
        frame = self.opts.frame or ("auto" if self.opts.control else None)
        if frame is None:
            self.event(f"rotor layout '{self.vehicle.frame}' of vehicle {self.vehicle.name} for the "
                       "servo inputs (--frame auto reads FRAME_CLASS/FRAME_TYPE, --frame x sets it)")
            return
        if frame != "auto":
            self.loop.vehicle = self.vehicle.replace(frame=frame)
            self.event(f"rotor layout '{frame}' (--frame) for the servo inputs")
            return
        self.event(self.dialect.servo_frame(self))

    def _probe_gust_param(self) -> None:
        """The vehicle's runtime gust parameter, when the mission has gust phases (Gusts.probe)."""
        self.gusts.probe(self.link, self.phases, on_other=self.dispatch)

    def new_guard(self) -> rq.ParamGuard:
        """The parameter guard of the flight: what it sets is put back on exit."""
        return self.params.new_guard(self.link)

    # -- the end ----------------------------------------------------------------------------
    def _finish(self, own_link: bool) -> None:
        self.console.done()
        if self.dialect is not None and self.link is not None and not self.health.link_lost:
            try:
                self.dialect.finish(self)
            except OSError:
                pass
        self.params.restore(self.link, self.health.link_lost)
        if self.log is not None:
            self.log.close()
        if self.loop is not None:
            self.result.loop = self.loop
            if self.loop.hover is not None:
                self.result.hover_final = self.loop.hover.hover   # the learnt hover throttle
        if own_link and self.link is not None:
            self.link.close()

    # -- summary -----------------------------------------------------------------------------
    def summary(self) -> str:
        """The run summary table (mavobs.companion.summary.run_table)."""
        from mavobs.companion import summary
        return summary.run_table(self)
