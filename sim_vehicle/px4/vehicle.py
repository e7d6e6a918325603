"""The PX4 personality's loop and message dispatcher: events in simulated time -> compiled plant
(the same :class:`sim_vehicle.physics.Plant` as the ArduCopter personality) -> commander ->
each link's streams; incoming messages -> commander / parameters / streams.

Real time (or ``speedup`` times it); a message is applied at the simulated time it arrives.
Or lock-step (``lockstep``, docs/lockstep.md, its PX4 section): simulated time as fast as the
CPU allows, waiting after each frame with ATTITUDE on the lock-step peer's link for its answer;
PX4's rules (COM_OF_LOSS_T, the start-up, COM_SPOOLUP_TIME, the land detector) keep running in
simulated time, so a companion that stops answering meets them as on the real vehicle.
Each link is one PX4 MAVLink instance with its own stream set (``onboard`` or ``normal``);
COMMAND_ACK, PARAM_VALUE and requested messages answer on the link (to the peer) they came from;
STATUSTEXT (PX4's mavlink_log) goes to every link that heard a ground station's HEARTBEAT
(type MAV_TYPE_GCS) in the last 2.5 s, as PX4's STATUSTEXT stream (``is_gcs_connected()``): a
companion that says it is an onboard controller (MAVSDK in its default GCS role does not) gets
none; chunked as PX4 chunks one over 50 bytes. A DO_SET_MODE command is acknowledged twice, as
PX4 since 2025-04 (mavlink_receiver.cpp publishes it and ACKs ACCEPTED at once; Commander then
ACKs its own result): ACCEPTED, then ACCEPTED or TEMPORARILY_REJECTED.
"""

from __future__ import annotations

import math
import select
import struct
import sys
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from mavobs.model.disturbances import Wind
from mavobs.model.params import VehicleParams
from sim_vehicle import wire
from sim_vehicle.clock import Lockstep, RealTime
from sim_vehicle.params import default_table as arducopter_table
from sim_vehicle.physics import Plant, Sensors
from sim_vehicle.px4 import modes as MD
from sim_vehicle.px4 import offboard as OB
from sim_vehicle.px4 import params as PP
from sim_vehicle.px4.commander import ACCEPTED, DENIED, FAILED, FORCE_CODE, Commander
from sim_vehicle.px4.estimator import PX4_WARMUP_S, Startup
from sim_vehicle.px4.streams import NAME as MSG_NAME, Builder
# the lock-step constants are the ArduCopter personality's (docs/lockstep.md's rules 3a, 7, 9)
from sim_vehicle.simulator import (ARM_HOLD_S, COMMAND_HOLD_S, FREE_RUN_MAX_X, KEEP_FRAMES,
                                   LOCKSTEP_RESEND_S, MAX_REASONS, NOT_AN_ANSWER, PEER_HEARD_S)

M = mavlink
#: the commander's periodic update at least every 20 ms (it also runs at every stream event)
TICK_US = 20_000
#: a link is a ground station's for STATUSTEXT while its last GCS HEARTBEAT is this recent
#: (telemetry_status HEARTBEAT_TIMEOUT_US)
GCS_HEARTBEAT_TIMEOUT_US = 2_500_000
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED


@dataclass
class Px4Config:
    vehicle: VehicleParams
    sysid: int = 1
    home: tuple = (47.397742, 8.545594, 488.0)   # PX4 SITL's default origin (Zurich)
    heading_deg: float = 0.0
    physics_hz: int = 1000
    loop_hz: int = 400
    speedup: float = 1.0
    duration_s: float | None = None
    seed: int = 0
    noise: bool = True
    wind: Wind = field(default_factory=Wind)
    gusts: list = field(default_factory=list)
    input_dists: list = field(default_factory=list)
    warmup_s: float = PX4_WARMUP_S
    quiet: bool = False
    lockstep: bool = False
    lockstep_timeout_s: float = 1.0
    lockstep_start_wait_s: float = 0.0


class Px4Vehicle:
    def __init__(self, cfg: Px4Config, links=(), tlog=None, truth=None, out=None):
        self.cfg = cfg
        self.out = out if out is not None else sys.stdout
        self.sysid = cfg.sysid
        self.links = list(links)          # (UdpLink, LinkStreams)
        self.tlog = tlog
        self.truth = truth
        self.origin_lla = cfg.home
        self.plant = Plant(cfg.vehicle, cfg.physics_hz, cfg.loop_hz, cfg.wind, cfg.gusts, cfg.input_dists,
                           yaw_rad=wire.model_from_euler_ned(0.0, 0.0, math.radians(cfg.heading_deg))[2])
        # the inner loops' gains and the sensor noise levels: the ArduCopter personality's
        gains = arducopter_table(cfg.vehicle, sysid=cfg.sysid, noise=cfg.noise)
        self.sensors = Sensors(gains, seed=cfg.seed)
        hover = cfg.vehicle.hover_thrust_n / self.plant.max_thrust_n
        self.params = PP.default_table(hover, sysid=cfg.sysid, vehicle=cfg.vehicle)
        self.startup = Startup(cfg.warmup_s)
        self.commander = Commander(self.plant, self.params, gains, self.startup, self._status,
                                   say=lambda s: self.say(f"t={self.plant.t_us / 1e6:.3f}s {s}"))
        self.commander.origin_amsl_m = cfg.home[2]
        self.ap = self.commander          # what sim_vehicle.truth reads (mode, armed)
        self.builder = Builder(self)
        self.clock = Lockstep(cfg.lockstep_timeout_s) if cfg.lockstep else RealTime(cfg.speedup)
        self.stats: dict[str, int] = {"sent": 0, "received": 0, "bad": 0, "other_sysid": 0,
                                      "bad_setpoint": 0, "bad_command": 0, "unsupported": 0}
        self._logged: set[str] = set()
        self.pending_texts: list = []
        self._text_id = 0
        self._gcs_hb_us: dict[int, int] = {}      # id(link) -> last GCS HEARTBEAT heard on it
        self.stop = False
        self.next_tick_us = 0
        self.wall_unix0 = time.time()
        self._wall_mono0 = time.monotonic()
        # lock-step (docs/lockstep.md; _run_lockstep)
        self._frames: dict = {}              # (id(link), time_boot_ms) -> that frame's messages
        self._rx_serial: dict = {}           # (id(link), peer) -> messages received from it
        self._hold = None                    # command hold: (peer key, its serial, wall s)
        self._was_offboard = False
        self._last_rx_wall = None            # wall time of the last message from anyone
        self._pace0 = None                   # (wall, sim us) anchor of the free-run pacing
        self._deferred: list = []            # input read in a wait after its answer

    # --- helpers ---------------------------------------------------------------------------
    def say(self, s: str) -> None:
        if not self.cfg.quiet:
            print(f"sim-vehicle: {s}", file=self.out, flush=True)

    def _status(self, s: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.pending_texts.append((severity, s))
        self.say(f"t={self.plant.t_us / 1e6:.3f}s {s.rstrip()}")

    def log_once(self, key: str, s: str) -> None:
        self.stats[key] = self.stats.get(key, 0) + 1
        if key + s not in self._logged and len(self._logged) < 200:
            self._logged.add(key + s)
            self.say(s + " (logged once; further ones counted)")

    def unix_time_us(self, t_us: int) -> int:
        return int(self.wall_unix0 * 1e6) + t_us

    def fault_report(self) -> list[str]:
        return []

    # --- sending ---------------------------------------------------------------------------
    def _send(self, msg, link, peer=None) -> None:
        try:
            if peer is None:
                link.mav.send(msg)
            else:
                p = link.peers.get(peer)
                (p if p is not None else link.mav).send(msg)
        except struct.error as exc:
            self.log_once("telemetry_error", f"{msg.get_type()} not sent: {exc}")
            return
        if self.tlog is not None:
            self.tlog.record(msg.get_msgbuf(), self.unix_time_us(self.plant.t_us))
        self.stats["sent"] += 1

    def _flush_texts(self) -> None:
        while self.pending_texts:
            sev, s = self.pending_texts.pop(0)
            raw = s.encode()[:200]
            chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)] or [b""]
            self._text_id = (self._text_id + 1) & 0xFFFF or 1
            tid = self._text_id if len(chunks) > 1 else 0
            to = [ln for ln, _ in self.links if self.gcs_connected(ln)]
            for k, c in enumerate(chunks):
                for ln in to:
                    self._send(M.MAVLink_statustext_message(sev, c, tid, k), ln)

    def gcs_connected(self, link) -> bool:
        """PX4's is_gcs_connected(): a MAV_TYPE_GCS HEARTBEAT on this link within 2.5 s."""
        t = self._gcs_hb_us.get(id(link))
        return t is not None and self.plant.t_us - t <= GCS_HEARTBEAT_TIMEOUT_US

    def send_due(self, t_us: int) -> set:
        """Send what each link's streams have due; returns the ids of the links that sent an
        ATTITUDE (a frame: under lock-step the wait for its answer starts after it, the whole
        frame sent, its positions after the ATTITUDE in the stream order)."""
        att = set()
        for ln, st in self.links:
            sent = []
            for n in st.due(t_us):
                if not self.builder.available(n, t_us):
                    continue
                try:
                    msg = self.builder.build(n, t_us)
                except (ValueError, OverflowError, struct.error) as exc:
                    self.log_once("telemetry_error", f"{n} not sent: {exc}")
                    continue
                self._send(msg, ln)
                sent.append(msg)
                if n == "ATTITUDE":
                    att.add(id(ln))
            if self.clock.lockstep and id(ln) in att:
                self._frames[(id(ln), t_us // 1000)] = sent
                if len(self._frames) > KEEP_FRAMES * len(self.links):
                    del self._frames[next(iter(self._frames))]
        self._flush_texts()
        return att

    # --- receiving -------------------------------------------------------------------------
    def poll_links(self, timeout: float) -> bool:
        fds = [ln.fileno() for ln, _ in self.links]
        if not fds:
            time.sleep(max(0.0, min(timeout, 0.05)))
            return False
        try:
            r, _, _ = select.select(fds, [], [], max(0.0, timeout))
        except InterruptedError:
            r = []
        got = False
        for ln, st in self.links:
            if ln.fileno() in r:
                for m, peer in ln.read():
                    got = True
                    self.handle(m, ln, st, peer)
        return got

    def handle(self, m, link, st, peer) -> None:
        t_us = self.plant.t_us
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            self.log_once("bad", f"bad data on {link.name}: {getattr(m, 'reason', '?')}")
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
            self.log_once("other_sysid", f"{mtype} for system {tgt} ignored (this is system {self.sysid})")
            return
        comp = getattr(m, "target_component", None)
        if comp is not None and comp not in (0, 1) and mtype.startswith(("COMMAND", "PARAM")):
            return
        fn = getattr(self, "_on_" + mtype.lower(), None)
        if fn is None:
            return
        try:
            fn(m, link, st, peer, t_us)
        except OB.SetpointRejected as exc:
            self.log_once("bad_setpoint", str(exc))
        except (ValueError, TypeError, OverflowError) as exc:
            self.log_once("bad_command", f"{mtype} dropped: {exc}")
        except Exception as exc:  # a message must never stop the vehicle
            self.log_once("handler_error", f"{mtype} dropped after an internal error: {exc!r}")
        self._flush_texts()

    def _on_heartbeat(self, m, link, st, peer, t_us):
        if m.type == M.MAV_TYPE_GCS:
            self._gcs_hb_us[id(link)] = t_us

    # A setpoint paces lock-step even when it is refused (a bad field): the peer answers
    # frames either way (docs/lockstep.md rule 2).
    def _on_set_attitude_target(self, m, link, st, peer, t_us):
        try:
            self.commander.setpoint(OB.parse_attitude_target(m), t_us)
        finally:
            self._lockstep_setpoint(link, peer, m.time_boot_ms)

    def _on_set_position_target_local_ned(self, m, link, st, peer, t_us):
        try:
            yaw = wire.euler_ned_from_model(*self.plant.x[6:9])[2]
            self.commander.setpoint(OB.parse_position_target(m, yaw), t_us)
        finally:
            self._lockstep_setpoint(link, peer, m.time_boot_ms)

    def _on_timesync(self, m, link, st, peer, t_us):
        """MavlinkTimesync: a request (tc1 0) is answered with our time in ns, ts1 echoed."""
        if m.tc1 == 0:
            self._send(M.MAVLink_timesync_message(t_us * 1000, m.ts1), link, peer)

    def _on_mission_request_list(self, m, link, st, peer, t_us):
        """No mission on board: MISSION_COUNT 0 (of the type asked)."""
        self._send(M.MAVLink_mission_count_message(m.get_srcSystem(), m.get_srcComponent(), 0,
                                                   getattr(m, "mission_type", 0)), link, peer)

    def _ack(self, cmd: int, res: int, m, link, peer) -> None:
        self._send(M.MAVLink_command_ack_message(cmd, res, 0, 0, m.get_srcSystem(), m.get_srcComponent()),
                   link, peer)

    def _on_set_mode(self, m, link, st, peer, t_us):
        """SET_MODE: PX4 turns it into a DO_SET_MODE and acknowledges that command."""
        main, sub = MD.decode(m.custom_mode)
        res = self._do_set_mode(float(m.base_mode), float(main), float(sub), t_us, m.get_srcComponent() == 190)
        self._ack(M.MAV_CMD_DO_SET_MODE, res, m, link, peer)
        self._hold_for(link, peer)

    def _do_set_mode(self, base: float, main: float, sub: float, t_us: int, say_reject: bool = True) -> int:
        if not all(math.isfinite(v) for v in (base, main)):
            return DENIED
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        return self.commander.set_mode(MD.from_set_mode(main, sub), t_us, say_reject)

    def _on_command_long(self, m, link, st, peer, t_us):
        p = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
        self._command(int(m.command), p, m, link, st, peer, t_us)

    def _on_command_int(self, m, link, st, peer, t_us):
        p = [m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z]
        self._command(int(m.command), p, m, link, st, peer, t_us)

    def _command(self, cmd, p, m, link, st, peer, t_us) -> None:
        c = self.commander
        after = []
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                res = DENIED
            else:
                res = c.arm(p[0] == 1.0, int(p[1]) == FORCE_CODE if math.isfinite(p[1]) else False, t_us)
        elif cmd == M.MAV_CMD_NAV_TAKEOFF:
            res = c.takeoff(float(p[6]), t_us)
        elif cmd == M.MAV_CMD_NAV_LAND:
            res = c.land(t_us)
        elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            res = c.rtl(t_us)
        elif cmd == M.MAV_CMD_DO_SET_MODE:
            # the MAVLink receiver's own ACCEPTED first, then Commander's answer
            self._ack(cmd, ACCEPTED, m, link, peer)
            res = self._do_set_mode(p[0], p[1], p[2], t_us, m.get_srcComponent() == 190)
        elif cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            res = self._set_interval(st, p[0], p[1], t_us)
        elif cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            res, after = self._get_interval(st, p[0])
        elif cmd == M.MAV_CMD_REQUEST_MESSAGE:
            name = MSG_NAME.get(int(p[0])) if math.isfinite(p[0]) else None
            if name is None or not self.builder.available(name, t_us):
                res = FAILED
            else:
                res, after = ACCEPTED, [self.builder.build(name, t_us)]
        elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            res, after = ACCEPTED, [self.builder.build("AUTOPILOT_VERSION", t_us)]
        else:
            self.log_once("unsupported", f"command {cmd} not supported (ACK UNSUPPORTED)")
            res = UNSUPPORTED
        self._ack(cmd, res, m, link, peer)
        for msg in after:
            self._send(msg, link, peer)
        arm = cmd == M.MAV_CMD_COMPONENT_ARM_DISARM and p[0] == 1.0
        self._hold_for(link, peer, ARM_HOLD_S if arm else COMMAND_HOLD_S)

    def _set_interval(self, st, msgid: float, interval: float, t_us: int) -> int:
        if not (math.isfinite(msgid) and math.isfinite(interval)):
            return DENIED
        name = MSG_NAME.get(int(msgid))
        if name is None or name == "AUTOPILOT_VERSION":
            return FAILED
        st.set_interval(name, int(interval), t_us)
        return ACCEPTED

    def _get_interval(self, st, msgid: float):
        name = MSG_NAME.get(int(msgid)) if math.isfinite(msgid) else None
        if name is None:
            return FAILED, []
        return ACCEPTED, [M.MAVLink_message_interval_message(int(msgid), st.interval_of(name))]

    # --- parameters (PX4's MavlinkParametersManager, bytewise INT32) -----------------------------
    def _param_value(self, name: str):
        p = self.params.param(name)
        return M.MAVLink_param_value_message(name.encode(), PP.to_wire(p), p.ptype, len(self.params),
                                             self.params.index(name))

    def _on_param_request_list(self, m, link, st, peer, t_us):
        for n in self.params.names():
            self._send(self._param_value(n), link, peer)
        self._hold_for(link, peer)

    def _on_param_request_read(self, m, link, st, peer, t_us):
        name = m.param_id.rstrip("\x00") if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if m.param_index >= 0:
            if m.param_index >= len(self.params):
                return
            name = self.params.by_index(m.param_index).name
        if name not in self.params:
            self.log_once("bad_param", f"PARAM_REQUEST_READ of unknown parameter '{name}' ignored")
            return
        self._send(self._param_value(name), link, peer)
        self._hold_for(link, peer)

    def _on_param_set(self, m, link, st, peer, t_us):
        name = m.param_id.rstrip("\x00") if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if name not in self.params:
            self.log_once("bad_param", f"PARAM_SET of unknown parameter '{name}' ignored")
            return
        p = self.params.param(name)
        try:
            self.params.set(name, PP.from_wire(p, m.param_value, int(m.param_type)))
        except PP.ParamError as exc:
            self.log_once("bad_param", f"PARAM_SET refused: {exc}")
        self._send(self._param_value(name), link, peer)
        self._hold_for(link, peer)

    # --- the loop --------------------------------------------------------------------------
    def next_event_us(self, t_us: int) -> int:
        cands = [self.next_tick_us]
        for _, st in self.links:
            d = st.next_due_us()
            if d is not None:
                cands.append(d)
        for d in (self.commander.next_deadline_us(t_us), self.startup.next_event_us(t_us)):
            if d is not None:
                cands.append(d)
        if self.truth is not None:
            cands.append(self.truth.next_us)
        if self.cfg.duration_s is not None:
            cands.append(int(self.cfg.duration_s * 1e6))
        return max(min(cands), t_us + 1)

    def events(self, t_us: int) -> set:
        if t_us >= self.next_tick_us:
            self.next_tick_us = (t_us // TICK_US + 1) * TICK_US
        c = self.commander
        if not self.startup.announced and self.startup.position_ok(t_us):
            self.startup.announced = True
            if not c.armed:
                c.home_nwu = self.plant.x[0:3].copy()
            c.home_set = True
            c.home_set_us = t_us
        c.update(t_us)
        att = self.send_due(t_us)
        if self.truth is not None and t_us >= self.truth.next_us:
            self.truth.write(t_us, self)
        return att

    def run(self) -> int:
        if self.clock.lockstep:
            return self._run_lockstep()
        end_us = None if self.cfg.duration_s is None else int(self.cfg.duration_s * 1e6)
        clock = self.clock
        clock.start(self.plant.t_us)
        self.events(self.plant.t_us)
        while not self.stop:
            t = self.plant.t_us
            if end_us is not None and t >= end_us:
                break
            t_next = self.next_event_us(t)
            remaining = clock.wall_deadline(t_next) - time.monotonic()
            if remaining > 0:
                if self._wait_input(remaining):
                    now = min(clock.sim_now_us(), t_next - self.plant.dt_us)
                    if now > t:
                        self.plant.advance_to(now)
                    self.poll_links(0.0)
                    continue
            else:
                clock.check_behind(t_next)
            self.plant.advance_to(t_next)
            self.events(self.plant.t_us)
        self.close()
        return 0

    # --- lock-step (docs/lockstep.md, its PX4 section) --------------------------------------
    def _run_lockstep(self) -> int:
        """Simulated time as fast as the CPU allows. Free-running (no lock-step peer), input is
        serviced after every event; with a peer, only while waiting for its answer, and what
        it sent after that answer is applied at the next awaited frame (_poll_lockstep), so a
        command that follows a setpoint (DO_SET_MODE OFFBOARD after a second of them) takes
        effect at the same simulated time however late in wall time it arrives."""
        end_us = None if self.cfg.duration_s is None else int(self.cfg.duration_s * 1e6)
        clock = self.clock
        clock.start(self.plant.t_us)
        self.events(self.plant.t_us)
        if self.cfg.lockstep_start_wait_s > 0:
            # as the ArduCopter personality: hold at t = 0 until a lock-step peer's first
            # setpoint (commands serviced meanwhile), for a run deterministic from boot
            t_end = time.monotonic() + self.cfg.lockstep_start_wait_s
            while clock.peer is None and not self.stop and (rem := t_end - time.monotonic()) > 0:
                self._poll_lockstep(rem)
        while not self.stop:
            t = self.plant.t_us
            if end_us is not None and t >= end_us:
                break
            self.plant.advance_to(self.next_event_us(t))
            att = self.events(self.plant.t_us)
            if clock.peer is None:
                self._poll_lockstep(0.0)
            self._release_on_leaving_offboard()
            if self._hold is not None:
                self._command_hold()
            if clock.peer is None:
                self._pace_free_run()
                continue
            self._pace0 = None
            if clock.peer[0] in att and clock.frame_sent(self.plant.t_us // 1000):
                self._lockstep_wait()
        self.close()
        return 0

    def _poll_lockstep(self, timeout: float) -> bool:
        """poll_links for lock-step: input left over from a wait (after its answer) first;
        while waiting, the messages read after the answer are kept for the next wait."""
        got = False
        while self._deferred and not (self.clock.peer is not None and not self.clock.waiting):
            m, ln, st, peer = self._deferred.pop(0)
            self.handle(m, ln, st, peer)
            got = True
        if self._deferred:
            return got          # lock-stepped, not waiting: kept for the next wait
        fds = [ln.fileno() for ln, _ in self.links]
        if not fds:
            time.sleep(max(0.0, min(timeout, 0.05)))
            return got
        try:
            r, _, _ = select.select(fds, [], [], max(0.0, timeout))
        except InterruptedError:
            r = []
        waiting = self.clock.waiting
        for ln, st in self.links:
            if ln.fileno() not in r:
                continue
            for m, peer in ln.read():
                got = True
                if waiting and not self.clock.waiting and self.clock.peer is not None:
                    self._deferred.append((m, ln, st, peer))     # after the answer
                else:
                    self.handle(m, ln, st, peer)
        return got

    def _lockstep_setpoint(self, link, peer, tb_ms) -> None:
        clock = self.clock
        if not clock.lockstep:
            return
        key, tb = (id(link), peer), int(tb_ms)
        if key == clock.peer and not clock.waiting and clock.sp_ms and tb > clock.sp_ms[-1]:
            # a new answer to a frame the sim did not wait on: applied at whatever simulated
            # time the sim reached (only while free-running can that happen)
            self.stats["lockstep_unawaited"] = self.stats.get("lockstep_unawaited", 0) + 1
        clock.on_setpoint(key, tb)

    def _hold_for(self, link, peer, hold_s: float = COMMAND_HOLD_S) -> None:
        if self.clock.lockstep:
            key = (id(link), peer)
            self._hold = (key, self._rx_serial.get(key, 0), hold_s)

    def _command_hold(self) -> None:
        """docs/lockstep.md rule 7: free-running, simulated time waits after a command's ACK
        (or a parameter's answer) until the commander's next message (not a heartbeat) or
        COMMAND_HOLD_S of wall time (ARM_HOLD_S after an arm). PX4's flow (mode Hold, arm,
        NAV_TAKEOFF, the rate requests) then happens at one simulated time whatever the load:
        at 50x, 30 ms of companion latency between an arm and its take-off would be 1.5 s, and
        COM_DISARM_PRFLT or the spool-up meet another vehicle."""
        key, serial, hold_s = self._hold
        self._hold = None
        if self.clock.peer is not None:
            return                      # setpoint lock-step paces the run already
        t_end = time.monotonic() + hold_s
        while not self.stop and self._rx_serial.get(key, 0) == serial:
            rem = t_end - time.monotonic()
            if rem <= 0:
                return
            self._poll_lockstep(min(rem, 0.01))
            if self.clock.peer is not None:
                return
            if self._hold is not None:  # a command in the hold: hold for its answer instead
                key, serial, hold_s = self._hold
                self._hold = None
                t_end = time.monotonic() + hold_s

    def _pace_free_run(self) -> None:
        """docs/lockstep.md rule 9: free-running while a peer is heard (or in an open-ended
        run), at most FREE_RUN_MAX_X times the wall clock; a batch run (--duration, nobody
        heard) as fast as the CPU allows."""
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
            self._poll_lockstep(ahead)
        elif ahead < -0.5:
            self._pace0 = (now, self.plant.t_us)   # behind (a slow machine): no burst to catch up

    def _release_on_leaving_offboard(self) -> bool:
        """docs/lockstep.md rule 8, PX4's twin: a mode change out of OFFBOARD (the companion's
        AUTO.LAND, a pilot's mode, the offboard-loss fallback) ends lock-step with the peer at
        once: its setpoints are not flown any more, and waiting for one cost a whole timeout."""
        offboard = self.commander.nav == MD.OFFBOARD
        left = self._was_offboard and not offboard
        self._was_offboard = offboard
        if left and self.clock.peer is not None:
            self.clock.release()
            return True
        return False

    def _lockstep_wait(self) -> None:
        """Wait for the answer to the frame just sent (docs/lockstep.md rules 3, 3a, 3b, 4):
        the frame sent again every LOCKSTEP_RESEND_S, the peer dropped after the timeout
        (free-running: COM_OF_LOSS_T then runs out in simulated time)."""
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
                if clock.timeouts <= MAX_REASONS:
                    self.say(f"t={self.plant.t_us / 1e6:.3f}s lock-step peer silent for "
                             f"{clock.timeout_s:g} s after frame t={frame_ms / 1e3:.3f}s: dropped, "
                             "free-running" + (" (further ones only counted)"
                                               if clock.timeouts == MAX_REASONS else ""))
                self.stats["lockstep_timeouts"] = clock.timeouts
                return
            if now >= t_resend:
                t_resend = now + LOCKSTEP_RESEND_S
                self._resend_awaited_frame()
                repeats_at_resend = clock.repeats
            self._poll_lockstep(min(rem, max(t_resend - now, 0.0)))
            if self._release_on_leaving_offboard():
                return
            if clock.waiting and repeats_at_resend is not None and clock.repeats > repeats_at_resend:
                # rule 3b: the copy was answered with the peer's last setpoint again: alive,
                # not due at this frame; the wait moves to the next frame
                clock.step_to_next_frame()
                self.stats["lockstep_steps"] = self.stats.get("lockstep_steps", 0) + 1
                return

    def _resend_awaited_frame(self) -> None:
        clock = self.clock
        if clock.peer is None:
            return
        msgs = self._frames.get((clock.peer[0], clock.waiting_ms))
        link = next((ln for ln, _ in self.links if id(ln) == clock.peer[0]), None)
        if not msgs or link is None:
            return
        try:
            for msg in msgs:
                link.mav.send(msg)      # packed again: a new sequence number
        except struct.error:
            return
        self.stats["lockstep_resends"] = self.stats.get("lockstep_resends", 0) + 1

    def _wait_input(self, timeout: float) -> bool:
        fds = [ln.fileno() for ln, _ in self.links]
        if not fds:
            time.sleep(timeout)
            return False
        try:
            r, _, _ = select.select(fds, [], [], timeout)
        except InterruptedError:
            return False
        return bool(r)

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        if self.tlog is not None:
            self.tlog.close()
        if self.truth is not None:
            self.truth.close()
        for ln, _ in self.links:
            try:
                ln.close()
            except OSError:
                pass
