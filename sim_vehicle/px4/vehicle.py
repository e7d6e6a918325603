"""The PX4 personality's loop and message dispatcher: events in simulated time -> compiled plant
(the same :class:`sim_vehicle.physics.Plant` as the ArduCopter personality) -> commander ->
each link's streams; incoming messages -> commander / parameters / streams.

Real time (or ``speedup`` times it); a message is applied at the simulated time it arrives.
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
from sim_vehicle.clock import RealTime
from sim_vehicle.params import default_table as arducopter_table
from sim_vehicle.physics import Plant, Sensors
from sim_vehicle.px4 import modes as MD
from sim_vehicle.px4 import offboard as OB
from sim_vehicle.px4 import params as PP
from sim_vehicle.px4.commander import ACCEPTED, DENIED, FAILED, FORCE_CODE, Commander
from sim_vehicle.px4.estimator import PX4_WARMUP_S, Startup
from sim_vehicle.px4.streams import NAME as MSG_NAME, Builder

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
        self.clock = RealTime(cfg.speedup)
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

    def send_due(self, t_us: int) -> None:
        for ln, st in self.links:
            for n in st.due(t_us):
                if not self.builder.available(n, t_us):
                    continue
                try:
                    msg = self.builder.build(n, t_us)
                except (ValueError, OverflowError, struct.error) as exc:
                    self.log_once("telemetry_error", f"{n} not sent: {exc}")
                    continue
                self._send(msg, ln)
        self._flush_texts()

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

    def _on_set_attitude_target(self, m, link, st, peer, t_us):
        self.commander.setpoint(OB.parse_attitude_target(m), t_us)

    def _on_set_position_target_local_ned(self, m, link, st, peer, t_us):
        yaw = wire.euler_ned_from_model(*self.plant.x[6:9])[2]
        self.commander.setpoint(OB.parse_position_target(m, yaw), t_us)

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

    def events(self, t_us: int) -> None:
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
        self.send_due(t_us)
        if self.truth is not None and t_us >= self.truth.next_us:
            self.truth.write(t_us, self)

    def run(self) -> int:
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
