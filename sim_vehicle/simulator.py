"""The emulator's loop: events in simulated time -> compiled plant -> autopilot -> telemetry ->
links; incoming bytes -> links -> dispatcher -> autopilot / parameters / telemetry, never the
plant directly.

Event times (integer microseconds): the next telemetry message due, the autopilot's slow tick
(10 Hz) and its exact GUID_TIMEOUT deadline, the truth-CSV sample, the end of --duration.
Between two events the kernel runs the 1 kHz physics and 400 Hz inner loop without Python.
"""

from __future__ import annotations

import math
import os
import select
import struct
import sys
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.disturbances import Wind
from mavobs.model.params import VehicleParams
from sim_vehicle import autopilot as AP
from sim_vehicle import defaults as DEFAULTS
from sim_vehicle import wire
from sim_vehicle.clock import Lockstep, RealTime
from sim_vehicle.ekf import Estimator
from sim_vehicle.ftp import FtpServer
from sim_vehicle.params import ParamError, check_simulable, default_table, vehicle_from_params, VEHICLE_PARAMS
from sim_vehicle.physics import Plant, Sensors
from sim_vehicle import kernel as K
from sim_vehicle.telemetry import ID as MSG_ID, NAME as MSG_NAME, ONE_SHOT, SERVO_FROM_ROTOR, STREAMABLE, Telemetry

SLOW_TICK_US = 100_000
CMD = mavlink
#: wall seconds a lock-step wait lasts before the awaited frame is sent again (the frame or
#: its answer lost: a full UDP receive buffer on a loaded machine, or --loss)
LOCKSTEP_RESEND_S = 0.2
#: frames with ATTITUDE kept for re-sending (a delayed frame may be the one awaited)
KEEP_FRAMES = 32
#: wall seconds simulated time stands still after a command is acknowledged, free-running in
#: lock-step, until the commander's next message (docs/lockstep.md rule 7)
COMMAND_HOLD_S = 0.3
#: after an arm's ACK: longer than a commander's 0.5 s retry (MAVSDK's and mavobs's), so a lost
#: ACK is asked again within the hold instead of after 10-25 s of free-running, past
#: DISARM_DELAY (the vehicle disarmed itself before its take-off). Only the arm: after other
#: commands the commander often waits for telemetry next, which a hold stops, so every hold
#: costs its whole length in wall time (0.6 s after the rate requests at control start was a
#: 0.6 s stall)
ARM_HOLD_S = 0.6
#: during a hold, packets the output faults delay by up to this much simulated time are
#: delivered at once (simulated time stands still meanwhile)
HOLD_DELIVER_US = 2_000_000
#: free-running in lock-step with someone there (a message from a peer in the last
#: PEER_HEARD_S of wall time, or no --duration: an open-ended session someone will join),
#: simulated time runs at most this many times the wall clock (docs/lockstep.md rule 9); a
#: batch run (--duration, nobody heard) runs as fast as the CPU allows
FREE_RUN_MAX_X = 50.0
PEER_HEARD_S = 2.0
#: messages that do not end a command hold (sent on the wall clock, not in answer to anything)
NOT_AN_ANSWER = frozenset({"HEARTBEAT", "RADIO_STATUS", "BAD_DATA"})
#: distinct refusal reasons printed per counter (each once); later ones are only counted
MAX_REASONS = 20


def env_msg_order() -> str:
    """SIM_VEHICLE_MSG_ORDER, else the default of sim_vehicle.defaults."""
    return os.environ.get("SIM_VEHICLE_MSG_ORDER", "") or DEFAULTS.DEFAULT_MSG_ORDER


def env_cycle_jitter_ms() -> float:
    """SIM_VEHICLE_CYCLE_JITTER_MS, else the default of sim_vehicle.defaults."""
    return float(os.environ.get("SIM_VEHICLE_CYCLE_JITTER_MS", "") or DEFAULTS.DEFAULT_CYCLE_JITTER_MS)


@dataclass
class SimConfig:
    vehicle: VehicleParams
    sysid: int = 1
    home: tuple[float, float, float] = (-35.363261, 149.165230, 584.0)
    heading_deg: float = 0.0        # initial heading, compass degrees (SITL --home's 4th field)
    physics_hz: int = 1000
    loop_hz: int = 400
    lockstep: bool = False
    lockstep_timeout_s: float = 1.0
    lockstep_start_wait_s: float = 0.0
    speedup: float = 1.0
    duration_s: float | None = None
    seed: int = 0
    noise: bool = True
    wind: Wind = field(default_factory=Wind)
    gusts: list = field(default_factory=list)
    input_dists: list = field(default_factory=list)
    stream_hz: float = 4.0
    quiet: bool = False
    #: order of a frame's messages (sim_vehicle.telemetry.ORDERS): ArduCopter 4.x's ATTITUDE
    #: first, or sim_vehicle's old position-first (--msg-order; SIM_VEHICLE_MSG_ORDER in the
    #: environment, else sim_vehicle.defaults)
    msg_order: str = field(default_factory=lambda: env_msg_order())
    #: stamp jitter within a frame, ms (telemetry.Telemetry; --cycle-jitter-ms,
    #: SIM_VEHICLE_CYCLE_JITTER_MS)
    cycle_jitter_ms: float = field(default_factory=lambda: env_cycle_jitter_ms())
    #: the EKF's warm-up, simulated s (4.7 SITL's measured timeline scaled by S / 42), and its
    #: tilt alignment (None: the timeline's 5.6 s scaled alike); sim_vehicle.ekf
    ekf_warmup_s: float = DEFAULTS.DEFAULT_EKF_WARMUP_S
    ekf_align_s: float | None = None
    #: estimator resets (sim_vehicle.ekf.Reset)
    ekf_resets: list = field(default_factory=list)
    #: pre-arm checks that never pass: the text after "PreArm: " (--prearm-fail)
    prearm_fail: list = field(default_factory=list)
    #: simulated s at which motor 1 fails (--crash; None: never), and ArduCopter's crash check
    #: (FS_CRASH_CHECK: on by default as in ArduCopter, --no-crash-check turns it off)
    crash_s: float | None = None
    crash_check: bool = DEFAULTS.DEFAULT_CRASH_CHECK


class Simulator:
    def __init__(self, cfg: SimConfig, links=(), tlog=None, truth=None, out=None, signing=None):
        self.cfg = cfg
        self.signing = signing          # sim_vehicle.signed.SignedLinks or None
        self.out = out if out is not None else sys.stdout      # at call time, not import time
        self.sysid = cfg.sysid
        self.home = cfg.home
        self.links = list(links)
        self.tlog = tlog
        self.truth = truth
        w = cfg.wind
        self.params = default_table(cfg.vehicle, sysid=cfg.sysid, noise=cfg.noise,
                                    wind_speed=w.speed_m_s, wind_dir=w.from_dir_deg, wind_turb=w.turbulence_m_s)
        self.plant = Plant(cfg.vehicle, cfg.physics_hz, cfg.loop_hz, cfg.wind, cfg.gusts, cfg.input_dists,
                           yaw_rad=wire.model_from_euler_ned(0.0, 0.0, math.radians(cfg.heading_deg))[2])
        self.sensors = Sensors(self.params, seed=cfg.seed)
        self.ekf = Estimator(cfg.ekf_warmup_s, cfg.ekf_align_s, cfg.ekf_resets, elevation_m=cfg.home[2])
        self.ap = AP.Autopilot(self.plant, self.params, log=self._status, ekf=self.ekf,
                               prearm_fail=cfg.prearm_fail,
                               crash_check=cfg.crash_check)
        self.crash_us = None if cfg.crash_s is None else int(round(cfg.crash_s * 1e6))
        self.telem = Telemetry(self, default_hz=cfg.stream_hz, order=cfg.msg_order,
                               cycle_jitter_ms=cfg.cycle_jitter_ms, seed=cfg.seed)
        self.faults_out = any(getattr(ln, "faults_out", None) is not None for ln in self.links)
        self.clock = (Lockstep(cfg.lockstep_timeout_s, lossy=self.faults_out) if cfg.lockstep
                      else RealTime(cfg.speedup))
        self.params.on_change(self._on_param)
        self.ftp = FtpServer(self.params)      # MAVFTP: @PARAM/param.pck
        self.stats: dict[str, int] = {"sent": 0, "received": 0, "bad": 0, "other_sysid": 0,
                                      "bad_setpoint": 0, "bad_command": 0, "unsupported": 0}
        self._logged: set[str] = set()
        self._reasons: dict[str, set[str]] = {}   # counter -> refusal reasons already printed
        self.wall_unix0 = time.time()
        self.next_slow_us = 0
        self.pending_texts: list = []        # (severity, text) for the next frame
        self._after_ack: list = []
        self.stop = False
        self._wall_mono0 = time.monotonic()
        self._next_sign_refresh = 0.0
        self._frames: dict[int, list] = {}   # time_boot_ms -> the messages of that frame
        self._rx_serial: dict = {}           # (id(link), peer) -> messages received from it
        self._hold = None                    # (peer key, its serial at the ack) or None
        self._was_guided = False
        self._last_rx_wall = None            # wall time of the last message from any peer
        self._pace0 = None                   # (wall, sim us) anchor of the free-run pacing
        self.faulty = self.faults_out or any(getattr(ln, "faults_in", None) is not None for ln in self.links)
        for ln in self.links:
            ln.now_us = self.link_now_us
            ln.track_attitude = cfg.lockstep and self.faults_out

    # --- helpers ----------------------------------------------------------------------------
    def say(self, s: str) -> None:
        if not self.cfg.quiet:
            print(f"sim-vehicle: {s}", file=self.out, flush=True)

    def _status(self, s: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """An autopilot message: sent as STATUSTEXT with the next frame and printed."""
        self.pending_texts.append((severity, s))
        self.say(f"t={self.plant.t_us / 1e6:.3f}s {s}")

    def log_once(self, key: str, s: str) -> None:
        if key not in self._logged:
            self._logged.add(key)
            self.say(s + " (logged once; further ones counted)")

    def link_now_us(self) -> int:
        """The time link faults run on: simulated under lock-step, wall since start otherwise."""
        if self.cfg.lockstep:
            return self.plant.t_us
        return int((time.monotonic() - self._wall_mono0) * 1e6)

    def pump_links(self) -> None:
        """Deliver delayed packets now due (fault injection)."""
        if self.faults_out:
            t = self.link_now_us()
            for ln in self.links:
                ln.pump(t)

    def _next_link_due_us(self) -> int | None:
        ts = [t for t in (ln.next_due_us() for ln in self.links if hasattr(ln, "next_due_us"))
              if t is not None]
        return min(ts) if ts else None

    def unix_time_us(self, t_us: int) -> int:
        return int(self.wall_unix0 * 1e6) + t_us

    def _on_param(self, name: str, value: float) -> None:
        if name in VEHICLE_PARAMS:
            try:
                v = vehicle_from_params(self.cfg.vehicle, self.params)
                check_simulable(v, self.plant.dt_us * 1e-6)
            except ValueError as exc:
                raise ParamError(str(exc)) from None
            self.plant.set_vehicle(v)
        elif name.startswith("SIM_WIND"):
            P = self.params
            self.plant.set_wind(Wind(P["SIM_WIND_SPD"], P["SIM_WIND_DIR"], P["SIM_WIND_TURB"],
                                     P["SIM_WIND_T"], self.cfg.seed))
        elif name.startswith("SIM_GUST_"):
            P = self.params
            self.plant.set_live_force(wire.nwu_from_ned((P["SIM_GUST_FN"], P["SIM_GUST_FE"], P["SIM_GUST_FD"])))
        elif name == "SYSID_THISMAV":
            pass  # takes effect on restart, as in ArduPilot

    # --- sending ----------------------------------------------------------------------------
    def send(self, msg, link=None) -> None:
        """Pack and send ``msg`` on ``link`` (or all links); the tlog records it once."""
        targets = [link] if link is not None else self.links
        buf = None
        for ln in targets:
            try:
                ln.mav.send(msg)
            except struct.error as exc:      # a field out of its wire range: drop, count, go on
                self._drop("telemetry_error", f"{msg.get_type()} not sent: {exc}", msg.get_type())
                return
            buf = msg.get_msgbuf()
        if buf is None and self.tlog is not None:
            buf = msg.pack(self._tlog_mav)
        if self.tlog is not None and buf is not None:
            self.tlog.record(buf, self.unix_time_us(self.plant.t_us))
        self.stats["sent"] += 1

    @property
    def _tlog_mav(self):
        m = getattr(self, "_tm", None)
        if m is None:
            m = self._tm = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        return m

    def send_frame(self, names, t_us: int) -> None:
        """Send a frame's messages in the order given (telemetry.due: ArduCopter 4.x's or the
        position-first one), the whole frame at once: under lock-step the wait for an answer
        starts after its last message, so a companion that pairs an ATTITUDE with the
        positions after it has them all (docs/lockstep.md rule 3)."""
        sent = []
        names = [n for n in names if self.telem.available(n, t_us)]
        offs = self.telem.stamp_offsets_ms(len(names)) if self.telem.cycle_jitter_ms else None
        for k, n in enumerate(names):
            try:
                msg = self.telem.build(n, t_us)
                if offs is not None and offs[k] and hasattr(msg, "time_boot_ms"):
                    msg.time_boot_ms = t_us // 1000 + offs[k]   # stamped when sent (ArduPilot's millis())
            except (ValueError, OverflowError, struct.error) as exc:
                # defence in depth: a value no field can hold must not stop the vehicle
                self._drop("telemetry_error", f"{n} not sent: {exc}", n)
                continue
            self.send(msg)
            sent.append(msg)
        if self.clock.lockstep and "ATTITUDE" in names:
            frame_ms = t_us // 1000
            self._frames[frame_ms] = sent
            if len(self._frames) > KEEP_FRAMES:
                del self._frames[next(iter(self._frames))]
        while self.pending_texts:
            sev, s = self.pending_texts.pop(0)
            self.send(mavlink.MAVLink_statustext_message(sev, s.encode()[:50]))

    # --- receiving --------------------------------------------------------------------------
    def poll_links(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for input on any link, then process everything waiting.
        Returns True if any message was processed."""
        if not self.links:
            if timeout > 0:
                time.sleep(min(timeout, 0.05))
            return False
        fds = [ln.fileno() for ln in self.links]
        try:
            r, _, _ = select.select(fds, [], [], max(0.0, timeout))
        except InterruptedError:
            r = []
        got = False
        self.pump_links()
        for ln in self.links:
            if hasattr(ln, "flush"):
                ln.flush()
            if ln.fileno() in r or getattr(ln, "faults_in", None) is not None:
                for m, peer in ln.read():
                    got = True
                    self.handle(m, ln, peer)
        return got

    def _drop(self, key: str, s: str, reason: str | None = None) -> None:
        """Count a refusal under ``key`` and print it the first time its reason (``reason``,
        or the message itself) is seen, up to MAX_REASONS distinct reasons per counter (a
        stream of varying garbage must not flood the log)."""
        self.stats[key] = self.stats.get(key, 0) + 1
        seen = self._reasons.setdefault(key, set())
        r = s if reason is None else reason
        if r in seen:
            return
        if len(seen) >= MAX_REASONS:
            self.log_once(key + ":more", f"{key}: more refusal reasons, not shown (counted)")
            return
        seen.add(r)
        self.log_once(key + ":" + r, s)

    def handle(self, m, link, peer) -> None:
        t_us = self.plant.t_us
        mtype = m.get_type()
        if mtype == "BAD_DATA" and self.signing is not None:
            refused = self.signing.classify(str(getattr(m, "reason", "")), m.data)
            if refused is not None:
                self._drop(refused[0], f"{refused[1]} on {link.name} rejected", link.name)
                return
        if mtype == "BAD_DATA":
            self._drop("bad", f"bad data on {link.name}: {getattr(m, 'reason', '?')}", link.name)
            return
        self.stats["received"] += 1
        self._last_rx_wall = time.monotonic()
        if mtype not in NOT_AN_ANSWER:
            key = (id(link), peer)
            self._rx_serial[key] = self._rx_serial.get(key, 0) + 1
        if self.tlog is not None:
            self.tlog.record(m.get_msgbuf(), self.unix_time_us(t_us))
        tgt = getattr(m, "target_system", None)
        if tgt is not None and tgt not in (0, self.sysid):
            self._drop("other_sysid", f"{mtype} for system {tgt} ignored (this is system {self.sysid})", "")
            return
        if m.get_srcSystem() == self.sysid and mtype == "HEARTBEAT":
            return
        fn = getattr(self, "_on_" + mtype.lower(), None)
        if fn is None:
            return
        try:
            fn(m, link, peer, t_us)
        except AP.SetpointRejected as exc:
            self._drop("bad_setpoint", str(exc))
        except (ValueError, TypeError, OverflowError) as exc:
            self._drop("bad_command", f"{mtype} dropped: {exc}", mtype)
        except Exception as exc:  # last resort: a message must never stop the vehicle
            self._drop("handler_error", f"{mtype} dropped after an internal error: {exc!r}", mtype)

    # message handlers -----------------------------------------------------------------------
    def _on_heartbeat(self, m, link, peer, t_us):
        if m.type == mavlink.MAV_TYPE_GCS:
            self.ap.last_gcs_hb_us = t_us

    # A setpoint paces lock-step even when the autopilot refuses it (wrong mode, bad field):
    # the peer is answering frames either way (docs/lockstep.md rule 2).
    def _on_set_attitude_target(self, m, link, peer, t_us):
        try:
            self.ap.set_attitude_target(m, t_us)
        finally:
            self._lockstep_setpoint(link, peer, m.time_boot_ms)

    def _on_set_position_target_local_ned(self, m, link, peer, t_us):
        try:
            self.ap.set_position_target_local_ned(m, t_us)
        finally:
            self._lockstep_setpoint(link, peer, m.time_boot_ms)

    def _lockstep_setpoint(self, link, peer, tb_ms):
        clock = self.clock
        if clock.lockstep:
            key, tb = (id(link), peer), int(tb_ms)
            if (key == clock.peer and not clock.waiting and clock.sp_ms and tb > clock.sp_ms[-1]
                    and (link, peer, tb) not in self._just_delivered(link)):
                # a new answer to a frame the sim did not wait on (not one just delivered, whose
                # wait was about to begin): applied at whatever simulated time the sim reached
                # meanwhile, which depends on the wall clock; counted, the worst lag kept
                st = self.stats
                st["lockstep_unawaited"] = st.get("lockstep_unawaited", 0) + 1
                lag = self.plant.t_us // 1000 - tb
                st["lockstep_unawaited_lag_ms"] = max(st.get("lockstep_unawaited_lag_ms", 0), lag)
            clock.on_setpoint(key, tb)

    @staticmethod
    def _just_delivered(link) -> set:
        return {(link, dest, tb) for dest, tb in getattr(link, "delivered_attitude", ())}

    def _on_set_mode(self, m, link, peer, t_us):
        res = self._set_mode_common(int(m.base_mode), int(m.custom_mode), t_us)
        self.send(mavlink.MAVLink_command_ack_message(mavlink.MAVLINK_MSG_ID_SET_MODE, res), link)
        self._hold_for(link, peer)

    def _set_mode_common(self, base_mode: int, custom_mode: int, t_us: int) -> int:
        """GCS_MAVLINK::_set_mode_common, shared by SET_MODE and MAV_CMD_DO_SET_MODE: only
        custom modes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in base_mode); without the flag the
        request is DENIED (ArduPilot's other case, the safety switch, does not exist here)."""
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return AP.DENIED
        return self.ap.set_mode(custom_mode, t_us)

    def _on_command_long(self, m, link, peer, t_us):
        self._command_and_ack(m, [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7],
                              link, t_us)
        arm = m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and m.param1 == 1
        self._hold_for(link, peer, ARM_HOLD_S if arm else COMMAND_HOLD_S)

    def _on_command_int(self, m, link, peer, t_us):
        self._command_and_ack(m, [m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z], link, t_us)
        self._hold_for(link, peer)

    def _hold_for(self, link, peer, hold_s: float = COMMAND_HOLD_S) -> None:
        if self.cfg.lockstep:
            key = (id(link), peer)
            self._hold = (key, self._rx_serial.get(key, 0), hold_s)

    def _command_and_ack(self, m, p, link, t_us: int) -> None:
        """Run COMMAND_LONG / COMMAND_INT ``m`` with params ``p`` (7), ACK it to its sender."""
        self._after_ack = []
        frame = int(m.frame) if m.get_type() == "COMMAND_INT" else None
        res = self.command(int(m.command), p, link, t_us, frame)
        self.send(mavlink.MAVLink_command_ack_message(m.command, res, 0, 0,
                                                      m.get_srcSystem(), m.get_srcComponent()), link)
        for msg in self._after_ack:        # replies follow the ACK, as ArduPilot queues them
            self.send(msg, link)
        self._after_ack = []

    def command(self, cmd: int, p, link, t_us: int, frame: int | None = None) -> int:
        """MAV_CMD_* -> MAV_RESULT; unknown commands are UNSUPPORTED. ``frame``: a
        COMMAND_INT's frame (None for COMMAND_LONG)."""
        C = CMD
        if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            if not all(math.isfinite(v) for v in p[:2]):
                return AP.DENIED
            # GCS_MAVLINK::handle_command_component_arm_disarm (GCS_Common.cpp): param1 exactly
            # 1 arms, exactly 0 disarms, anything else is UNSUPPORTED; param2 21196
            # (magic_force_arm_disarm_value) forces either, 2989 (magic_force_arm_value) forces
            # an arm only (GCS.h), so a forced disarm needs 21196
            if p[0] not in (0.0, 1.0):
                return AP.UNSUPPORTED
            arm = p[0] == 1.0
            force = p[1] == AP.FORCE_CODE or (arm and p[1] == AP.FORCE_ARM_CODE)
            was = self.ap.armed
            res = self.ap.arm(arm, force, t_us)
            if arm and not was and self.ap.armed and self.ekf.warmup:
                # ArduCopter-like (with an EKF warm-up): arming moves home, and AP_AHRS::set_home
                # announces it before the ACK (4.7 SITL log: GPS_GLOBAL_ORIGIN, HOME_POSITION)
                self._announce_home(t_us)
            return res
        if cmd == C.MAV_CMD_DO_SET_MODE:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return AP.DENIED
            return self._set_mode_common(int(p[0]), int(p[1]), t_us)
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            # GCS_MAVLINK_Copter::handle_MAV_CMD_NAV_TAKEOFF: a COMMAND_INT in another frame
            # than GLOBAL_RELATIVE_ALT is DENIED (COMMAND_LONG is taken as that frame,
            # mav_frame_for_command_long); then Mode::do_user_takeoff decides
            if frame is not None and frame != mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT:
                return AP.DENIED
            return self.ap.takeoff(float(p[6]), t_us)
        if cmd == C.MAV_CMD_NAV_LAND:
            return self.ap.set_mode(AP.LAND, t_us)
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.ap.set_mode(AP.RTL, t_us)
        if cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self.telem.handle_set_message_interval(p[0], p[1], t_us)
        if cmd == C.MAV_CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]):
                return AP.DENIED
            # GCS_MAVLINK::handle_command_get_message_interval: an id the reply cannot carry
            # (>= 2^16) or one without a stream: MESSAGE_INTERVAL 0 (not available), FAILED
            msgid = int(p[0]) & 0xFFFFFFFF
            iv = self.telem.interval_of(msgid) if msgid < 1 << 16 else 0
            self._after_ack.append(mavlink.MAVLink_message_interval_message(msgid & 0xFFFF, iv))
            return AP.ACCEPTED if iv != 0 else AP.FAILED
        if cmd == C.MAV_CMD_GET_HOME_POSITION:
            # GCS_MAVLINK::handle_command_get_home_position: HOME_POSITION and GPS_GLOBAL_ORIGIN;
            # FAILED while home is not set (no EKF origin yet)
            if not self.ekf.has_origin(t_us):
                return AP.FAILED
            self._after_ack.append(self.telem.build("HOME_POSITION", t_us))
            self._after_ack.append(self.telem.build("GPS_GLOBAL_ORIGIN", t_us))
            return AP.ACCEPTED
        if cmd == C.MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]):
                return AP.DENIED
            return self.request_message(int(p[0]), link, t_us)
        if cmd == C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            # GCS_Common.cpp handle_command_request_autopilot_capabilities: param1 must be
            # exactly 1 ("request autopilot capabilities"), anything else FAILED, nothing sent
            if p[0] != 1.0:
                return AP.FAILED
            return self.request_message(MSG_ID["AUTOPILOT_VERSION"], link, t_us)
        self.stats["unsupported"] += 1
        self.log_once(f"cmd{cmd}", f"command {cmd} unsupported (COMMAND_ACK UNSUPPORTED)")
        return AP.UNSUPPORTED

    def request_message(self, msgid: int, link, t_us: int) -> int:
        """GCS_MAVLINK::handle_command_request_message (GCS_Common.cpp): an id that maps to no
        ap_message (mavlink_id_to_ap_message_id gives MSG_LAST) is FAILED, not UNSUPPORTED (the
        command itself is supported); here every id this vehicle cannot send is such an id."""
        name = MSG_NAME.get(msgid)
        if name is None or (name not in STREAMABLE and name not in ONE_SHOT):
            return AP.FAILED
        if self.telem.available(name, t_us):      # else accepted, nothing sent (EKF warm-up)
            self._after_ack.append(self.telem.build(name, t_us))
        return AP.ACCEPTED

    def _on_request_data_stream(self, m, link, peer, t_us):
        self.telem.handle_request_data_stream(int(m.req_stream_id), int(m.req_message_rate),
                                              int(m.start_stop), t_us)

    def _on_timesync(self, m, link, peer, t_us):
        if m.tc1 == 0:
            self.send(mavlink.MAVLink_timesync_message(t_us * 1000, m.ts1), link)

    def _on_rc_channels_override(self, m, link, peer, t_us):
        chans = {i + 1: getattr(m, f"chan{i + 1}_raw") for i in range(8)}
        self.ap.set_rc_override(chans, t_us)

    def _on_mission_request_list(self, m, link, peer, t_us):
        self.send(mavlink.MAVLink_mission_count_message(m.get_srcSystem(), m.get_srcComponent(), 0,
                                                        getattr(m, "mission_type", 0)), link)

    def _on_file_transfer_protocol(self, m, link, peer, t_us):
        """MAVFTP as ArduCopter's GCS_FTP (sim_vehicle.ftp): ground stations fetch the
        parameters as @PARAM/param.pck first; every reply goes back to the requester."""
        src_sys, src_comp = m.get_srcSystem(), m.get_srcComponent()
        replies = self.ftp.handle(src_sys, src_comp, m.payload)
        self.stats["ftp"] = self.stats.get("ftp", 0) + 1
        if self.ftp.problem is not None:
            reason, text = self.ftp.problem
            self._drop("bad_ftp", f"FTP on {link.name}: {text}", reason)
        for p in replies:
            self.send(mavlink.MAVLink_file_transfer_protocol_message(0, src_sys, src_comp, list(p)), link)
        if replies:
            self._hold_for(link, peer)     # as a parameter list: the reader takes it first

    # parameters ---------------------------------------------------------------------------
    def _param_value(self, name: str):
        p = self.params.param(name)
        return mavlink.MAVLink_param_value_message(name.encode(), float(p.value), p.ptype,
                                                   len(self.params), self.params.index(name))

    def _on_param_request_list(self, m, link, peer, t_us):
        for n in self.params.names():
            self.send(self._param_value(n), link)
        # the whole list is queued at once: free-running at ~450x, the telemetry that followed
        # it overflowed a slow reader's socket and the list was lost (QA: 0/66 and 58/66
        # received under --lockstep); the hold (rule 7) lets the reader take it first
        self._hold_for(link, peer)

    def _on_param_request_read(self, m, link, peer, t_us):
        name = m.param_id.rstrip("\x00") if isinstance(m.param_id, str) else m.param_id
        if m.param_index >= 0:
            if m.param_index >= len(self.params):
                raise ValueError(f"param index {m.param_index} out of range")
            name = self.params.by_index(m.param_index).name
        if name not in self.params:
            self._drop("bad_param", f"PARAM_REQUEST_READ of unknown '{name}'", "read unknown")
            return
        self.send(self._param_value(name), link)
        self._hold_for(link, peer)

    def _on_param_set(self, m, link, peer, t_us):
        name = m.param_id
        if name not in self.params:
            self._drop("bad_param", f"PARAM_SET of unknown '{name}' ignored", "set unknown")
            return
        try:
            self.params.set(name, m.param_value)
        except ParamError as exc:
            self._drop("bad_param", f"PARAM_SET refused: {exc}", f"set {name} refused")
        # ArduPilot answers with the (possibly unchanged) value
        self.send(self._param_value(name), link)
        self._hold_for(link, peer)

    # --- the loop --------------------------------------------------------------------------
    def next_event_us(self, t_us: int) -> int:
        cands = [self.next_slow_us]
        d = self.telem.next_due_us()
        if d is not None:
            cands.append(d)
        d = self.ap.next_deadline_us(t_us)
        if d is not None:
            cands.append(d)
        d = self.ekf.next_event_us(t_us)
        if d is not None:
            cands.append(d)
        if self.crash_us is not None and self.crash_us > t_us:
            cands.append(self.crash_us)
        if self.truth is not None:
            cands.append(self.truth.next_us)
        if self.cfg.duration_s is not None:
            cands.append(int(self.cfg.duration_s * 1e6))
        if self.cfg.lockstep and self.faults_out:
            d = self._next_link_due_us()     # a delayed packet is delivered at its own time
            if d is not None:
                cands.append(d)
        return max(min(cands), t_us + 1)

    def events(self, t_us: int) -> bool:
        """Run what is due at ``t_us``; returns True if a frame with ATTITUDE was sent."""
        if t_us >= self.next_slow_us:
            self.next_slow_us = (t_us // SLOW_TICK_US + 1) * SLOW_TICK_US
            if self.signing is not None and time.monotonic() >= self._next_sign_refresh:
                self._next_sign_refresh = time.monotonic() + 1.0
                self.signing.refresh()
        for s in self.ekf.update(t_us):
            self.ap.text(s)
        if self.crash_us is not None and t_us >= self.crash_us and not self.plant.cfg[K.C_FAIL_ROTOR]:
            # --crash: motor 1 (SERVO1) stops; the vehicle flips and falls (no STATUSTEXT: a
            # real motor failure says nothing; ArduCopter's crash check speaks once it lies)
            self.plant.cfg[K.C_FAIL_ROTOR] = SERVO_FROM_ROTOR[0] + 1
            self.say(f"t={t_us / 1e6:.3f}s motor 1 failed (--crash)")
        if not self.ekf.origin_announced and self.ekf.has_origin(t_us):
            # Copter::update_home_from_EKF: home set at the vehicle once the EKF has its origin;
            # AP_AHRS::set_home announces it (GPS_GLOBAL_ORIGIN, then HOME_POSITION, as logged)
            self.ekf.origin_announced = True
            if not self.ap.armed:
                self.ap.home_nwu = self.plant.x[0:3].copy()
                self.ap.home_offset_ned = tuple(self.ekf.offset_ned)
            self._announce_home(t_us)
        self.ap.update(t_us)
        due = self.telem.due(t_us)
        if due or self.pending_texts:
            self.send_frame(due, t_us)
        if self.truth is not None and t_us >= self.truth.next_us:
            self.truth.write(t_us, self)
        return "ATTITUDE" in due

    def _announce_home(self, t_us: int) -> None:
        for name in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION"):
            self.send(self.telem.build(name, t_us))

    def run(self) -> int:
        """Run until --duration or stopped; returns 0."""
        end_us = None if self.cfg.duration_s is None else int(self.cfg.duration_s * 1e6)
        clock = self.clock
        clock.start(self.plant.t_us)
        self.events(self.plant.t_us)
        if clock.lockstep and self.cfg.lockstep_start_wait_s > 0:
            # extension of docs/lockstep.md: hold at t = 0 until a lock-step peer's first setpoint
            # (commands are serviced meanwhile), so a closed-loop run is deterministic from boot
            t_end = time.monotonic() + self.cfg.lockstep_start_wait_s
            while clock.peer is None and not self.stop and (rem := t_end - time.monotonic()) > 0:
                # as in a command hold: simulated time stands still, so what the output faults
                # delay (the set-up's ACKs) is delivered now, or never before the first setpoint
                if self.faults_out:
                    for ln in self.links:
                        ln.pump(self.plant.t_us + HOLD_DELIVER_US)
                self.poll_links(min(rem, 0.01) if self.faults_out else rem)
                if self.pending_texts:
                    self.send_frame([], self.plant.t_us)
        while not self.stop:
            t = self.plant.t_us
            if end_us is not None and t >= end_us:
                break
            t_next = self.next_event_us(t)
            if not clock.lockstep:
                # real time: wait for the wall clock; input arriving meanwhile is applied at
                # the simulated time it arrives
                event_deadline = deadline = clock.wall_deadline(t_next)
                if self.faulty:
                    d = self._next_link_due_us()   # a delayed packet may come due first
                    if d is not None:
                        deadline = min(deadline, self._wall_mono0 + d * 1e-6)
                remaining = deadline - time.monotonic()
                if remaining > 0:
                    if self._wait_input(remaining):
                        # stop short of the event so it still runs at its own time
                        now = min(clock.sim_now_us(), t_next - self.plant.dt_us)
                        if now > t:
                            self.plant.advance_to(now)
                        self.poll_links(0.0)
                        continue
                if self.faulty and event_deadline > time.monotonic():
                    self.poll_links(0.0)
                    continue
                if remaining <= 0:
                    clock.check_behind(t_next)
            self.plant.advance_to(t_next)
            att = self.events(self.plant.t_us)
            if clock.lockstep:
                self.poll_links(0.0)
                self._release_on_leaving_guided()
                if self._hold is not None:
                    self._command_hold()
                if clock.peer is None:
                    self._pace_free_run()
                else:
                    self._pace0 = None
                if self.faults_out:
                    att_ms = self._delivered_attitude_ms()
                    if att_ms is not None and clock.frame_sent(att_ms):
                        self._lockstep_wait()
                elif att and clock.frame_sent(self.plant.t_us // 1000):
                    self._lockstep_wait()
            elif self.faulty:
                self.poll_links(0.0)
        self.close()
        return 0

    def _delivered_attitude_ms(self) -> int | None:
        """With faults on the output, lock-step waits after an intact ATTITUDE frame has
        reached the lock-step peer (a lost or delayed frame cannot be answered yet)."""
        peer = self.clock.peer
        best = None
        for ln in self.links:
            got, ln.delivered_attitude = ln.delivered_attitude, []
            for dest, tb in got:
                if peer == (id(ln), dest) and (best is None or tb > best):
                    best = tb
        return best

    def fault_report(self) -> list[str]:
        lines = []
        for ln in self.links:
            for direction, c in ln.fault_counters().items():
                lines.append(f"faults {direction} {ln.name}: " + " ".join(f"{k}={v}" for k, v in c.items()))
        return lines

    def _wait_input(self, timeout: float) -> bool:
        if not self.links:
            time.sleep(timeout)
            return False
        try:
            r, _, _ = select.select([ln.fileno() for ln in self.links], [], [], timeout)
        except InterruptedError:
            return False
        return bool(r)

    def _lockstep_wait(self) -> None:
        """Wait for the answer to the frame just sent (docs/lockstep.md rules 3, 3a). Every
        LOCKSTEP_RESEND_S without it, the frame is sent again, freshly packed (and signed):
        on loopback UDP a frame is lost when the peer's receive buffer overflows (a loaded
        machine), and a lost frame or answer otherwise stalled the run for the whole timeout
        and dropped the peer from lock-step. A peer that had the frame drops the copy
        as a duplicate and re-sends its answer if that was the one lost."""
        clock = self.clock
        now = time.monotonic()
        t_end = now + clock.timeout_s
        t_resend = now + min(LOCKSTEP_RESEND_S, clock.timeout_s / 2)
        repeats_at_resend = None
        while clock.waiting and not self.stop:
            now = time.monotonic()
            rem = t_end - now
            if rem <= 0:
                frame_ms = clock.waiting_ms
                clock.drop()
                # each with its time (a timeout mid-flight and one at the landing differ), up to
                # MAX_REASONS; the total is in the stats line
                if clock.timeouts <= MAX_REASONS:
                    self.say(f"t={self.plant.t_us / 1e6:.3f}s lock-step peer silent for "
                             f"{clock.timeout_s:g} s after frame t={frame_ms / 1e3:.3f}s: dropped, "
                             "free-running" + (" (further ones only counted)"
                                               if clock.timeouts == MAX_REASONS else ""))
                return
            if now >= t_resend:
                t_resend = now + LOCKSTEP_RESEND_S
                self._resend_awaited_frame()
                repeats_at_resend = clock.repeats
            self.poll_links(min(rem, max(t_resend - now, 0.0)))
            if self._release_on_leaving_guided():
                return
            if clock.waiting and repeats_at_resend is not None and clock.repeats > repeats_at_resend:
                # rule 3b: the copy was answered with the peer's last setpoint again: alive,
                # not due at this frame; the wait moves to the next frame
                clock.step_to_next_frame()
                self.stats["lockstep_steps"] = self.stats.get("lockstep_steps", 0) + 1
                return
            # a command may have produced output (acks) or status texts
            if self.pending_texts:
                self.send_frame([], self.plant.t_us)

    def _release_on_leaving_guided(self) -> bool:
        """docs/lockstep.md rule 8: a mode change out of GUIDED / GUIDED_NOGPS (LAND at the end
        of a mission) ends lock-step with the peer at once; it sends no more setpoints, and the
        wait for one cost a whole --lockstep-timeout of wall time at every landing."""
        guided = self.ap.in_guided()
        left = self._was_guided and not guided
        self._was_guided = guided
        if left and self.clock.peer is not None:
            self.clock.release()
            return True
        return False

    def _pace_free_run(self) -> None:
        """docs/lockstep.md rule 9: free-running at ~450x, the default streams are ~30,000
        messages a second: a ground station or a script reading a parameter list fell behind,
        its socket overflowed and the list was lost (QA: 0 of 66 parameters with pymavlink).
        While a peer is heard, free-running is capped at FREE_RUN_MAX_X."""
        now = time.monotonic()
        heard = self._last_rx_wall is not None and now - self._last_rx_wall <= PEER_HEARD_S
        if not heard and self.cfg.duration_s is not None:
            self._pace0 = None
            return
        if self._pace0 is None:
            self._pace0 = (now, self.plant.t_us)
            return
        w0, t0 = self._pace0
        ahead = (self.plant.t_us - t0) * 1e-6 / FREE_RUN_MAX_X - (now - w0)
        if ahead > 0.001:
            self.poll_links(ahead)
        elif ahead < -0.5:
            self._pace0 = (now, self.plant.t_us)   # behind (a slow machine): no burst to catch up

    def _command_hold(self) -> None:
        """docs/lockstep.md rule 7: free-running, simulated time waits after a command's ACK
        until the commander's next message (not a heartbeat) or COMMAND_HOLD_S of wall time.
        Without it a sim at ~450x ran 10 s (ArduCopter's DISARM_DELAY) between a companion's
        arm and its take-off whenever the companion took 22 ms to answer the ACK (a loaded
        machine): the vehicle disarmed itself and the take-off was refused."""
        key, serial, hold_s = self._hold
        self._hold = None
        if self.clock.peer is not None:
            return                      # setpoint lock-step paces the run already
        t_end = time.monotonic() + hold_s
        while not self.stop and self._rx_serial.get(key, 0) == serial:
            rem = t_end - time.monotonic()
            if rem <= 0:
                return
            # what the faults delay (--delay/--jitter, in simulated time, which stands still
            # here) is delivered now: the ACK itself was queued behind its delay, and a
            # commander retrying before the hold ends renewed the hold with its ACK stuck
            # behind it again (an arm refused as 'no answer' at 20 % loss + 50 ms jitter)
            if self.faults_out:
                for ln in self.links:
                    ln.pump(self.plant.t_us + HOLD_DELIVER_US)
            self.poll_links(min(rem, 0.01))
            if self.pending_texts:
                self.send_frame([], self.plant.t_us)
            if self._hold is not None:  # a command in the hold: hold for its answer instead
                key, serial, hold_s = self._hold
                self._hold = None
                t_end = time.monotonic() + hold_s

    def _resend_awaited_frame(self) -> None:
        clock = self.clock
        msgs = self._frames.get(clock.waiting_ms)
        link = next((ln for ln in self.links if clock.peer is not None and id(ln) == clock.peer[0]), None)
        if not msgs or link is None:
            return
        # with output faults the awaited frame is one they delivered (rule 3 waits for an
        # intact, delivered frame): the copy is not put through them again, and simulated time,
        # which a --delay runs on, stands still while waiting
        link.bypass_faults = True
        try:
            for msg in msgs:
                link.mav.send(msg)      # packed again: a new sequence number and signature
        except struct.error:
            return
        finally:
            link.bypass_faults = False
        self.stats["lockstep_resends"] = self.stats.get("lockstep_resends", 0) + 1

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        if self.signing is not None:
            self.signing.refresh()
            self.stats.update(self.signing.counts())
        if self.tlog is not None:
            self.tlog.close()
        if self.truth is not None:
            self.truth.close()
        for ln in self.links:
            try:
                ln.close()
            except OSError:
                pass
